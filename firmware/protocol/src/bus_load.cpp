#include "dservo/protocol/bus_load.hpp"

#include "dservo/protocol/system.hpp"

namespace dservo::protocol::bus {
namespace {

constexpr uint32_t kIntermission = 3;

uint64_t ceil_div(uint64_t a, uint64_t b) {
  return (a + b - 1u) / b;
}

uint64_t bits_to_ns(uint32_t bits, uint32_t bps) {
  if (bps == 0) return UINT64_MAX;
  return ceil_div(static_cast<uint64_t>(bits) * 1'000'000'000ull, bps);
}

}  // namespace

uint32_t classic_frame_bits(uint8_t n, IdFormat format) {
  const uint32_t bytes = n > 8 ? 8u : n;
  // Bits from SOF to the end of the CRC sequence, the region subject to stuffing.
  const uint32_t g = format == IdFormat::kBase11 ? 34u : 54u;
  const uint32_t stuffable = g + 8u * bytes;
  const uint32_t stuff = (stuffable - 1u) / 4u;
  // + CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7, intermission 3.
  return stuffable + stuff + 10u + kIntermission;
}

uint8_t fd_payload_len(uint8_t n) {
  constexpr uint8_t kSizes[] = {12, 16, 20, 24, 32, 48, 64};
  if (n <= 8) return n;
  for (uint8_t s : kSizes) {
    if (n <= s) return s;
  }
  return 64;
}

FdBits fd_frame_bits(uint8_t n, IdFormat format) {
  const uint32_t bytes = fd_payload_len(n);
  // Arbitration phase header: SOF, id (11, or 11 + SRR + IDE + 18), RRS, IDE (base only),
  // FDF, res, BRS.
  const uint32_t arb_header = format == IdFormat::kBase11 ? 17u : 36u;
  const uint32_t data_header = 5u;  // ESI, DLC
  const uint32_t stuff_region = arb_header + data_header + 8u * bytes;
  const uint32_t dyn_stuff = (stuff_region - 1u) / 4u;
  const uint32_t arb_stuff_max = (arb_header - 1u) / 4u;
  const uint32_t arb_stuff = dyn_stuff < arb_stuff_max ? dyn_stuff : arb_stuff_max;
  const uint32_t crc_len = bytes <= 16u ? 17u : 21u;
  const uint32_t stuff_count = 4u;
  const uint32_t fixed_stuff = (stuff_count + crc_len + 3u) / 4u;
  // CRC delimiter, ACK slot, ACK delimiter, EOF 7, intermission 3.
  const uint32_t tail = 1u + 1u + 1u + 7u + kIntermission;
  FdBits b;
  b.nominal_bits = arb_header + arb_stuff + tail;
  b.data_bits =
      data_header + 8u * bytes + (dyn_stuff - arb_stuff) + stuff_count + crc_len + fixed_stuff;
  return b;
}

uint64_t classic_frame_time_ns(uint8_t n, uint32_t bitrate_bps, IdFormat f) {
  return bits_to_ns(classic_frame_bits(n, f), bitrate_bps);
}

uint64_t fd_frame_time_ns(uint8_t n, uint32_t nominal_bps, uint32_t data_bps, IdFormat f) {
  const FdBits b = fd_frame_bits(n, f);
  const uint64_t a = bits_to_ns(b.nominal_bits, nominal_bps);
  const uint64_t d = bits_to_ns(b.data_bits, data_bps);
  return (a == UINT64_MAX || d == UINT64_MAX) ? UINT64_MAX : a + d;
}

CycleLoad cycle_load(const CycleTraffic& t, const BusConfig& bus, uint32_t cycle_ns) {
  CycleLoad r{};
  const uint8_t lens[3] = {t.sync_len, t.command_len, t.feedback_len};
  const uint32_t counts[3] = {1u, t.joints, t.joints};
  for (int i = 0; i < 3; ++i) {
    if (bus.kind == BusKind::kClassic) {
      r.nominal_bits += counts[i] * classic_frame_bits(lens[i]);
    } else {
      const FdBits b = fd_frame_bits(lens[i]);
      r.nominal_bits += counts[i] * b.nominal_bits;
      r.data_bits += counts[i] * b.data_bits;
    }
    r.frames += counts[i];
  }
  if (bus.kind == BusKind::kClassic) {
    r.busy_ns = bits_to_ns(r.nominal_bits, bus.nominal_bps);
  } else {
    const uint64_t a = bits_to_ns(r.nominal_bits, bus.nominal_bps);
    const uint64_t d = bits_to_ns(r.data_bits, bus.data_bps);
    r.busy_ns = (a == UINT64_MAX || d == UINT64_MAX) ? UINT64_MAX : a + d;
  }
  if (cycle_ns == 0 || r.busy_ns == UINT64_MAX) {
    r.load_permyriad = UINT32_MAX;
    r.fits = false;
    return r;
  }
  const uint64_t pm = ceil_div(r.busy_ns * 10'000ull, cycle_ns);
  r.load_permyriad = pm > UINT32_MAX ? UINT32_MAX : static_cast<uint32_t>(pm);
  r.fits = r.busy_ns <= cycle_ns;
  return r;
}

uint8_t max_joints(const CycleTraffic& per_joint_layout, const BusConfig& bus, uint32_t cycle_ns) {
  CycleTraffic t = per_joint_layout;
  uint8_t best = 0;
  for (uint32_t j = 0; j <= 255u; ++j) {
    t.joints = static_cast<uint8_t>(j);
    if (!cycle_load(t, bus, cycle_ns).fits) break;
    best = static_cast<uint8_t>(j);
  }
  return best;
}

uint32_t event_frame_margin(const CycleTraffic& t, const BusConfig& bus, uint32_t cycle_ns) {
  const CycleLoad l = cycle_load(t, bus, cycle_ns);
  if (!l.fits) return 0;
  const uint64_t frame_ns = bus.kind == BusKind::kClassic
                                ? classic_frame_time_ns(8, bus.nominal_bps)
                                : fd_frame_time_ns(8, bus.nominal_bps, bus.data_bps);
  if (frame_ns == 0 || frame_ns == UINT64_MAX) return 0;
  return static_cast<uint32_t>((cycle_ns - l.busy_ns) / frame_ns);
}

// --- Scheduled traffic --------------------------------------------------------------------------
namespace {
constexpr uint32_t kHorizon = 240;  // every period divides the SYNC counter overflow 240

struct Bits {
  uint32_t nominal = 0, data = 0, frames = 0;
};
void add_frame(Bits& b, uint8_t len, uint32_t count, const BusConfig& bus) {
  if (bus.kind == BusKind::kClassic) {
    b.nominal += count * classic_frame_bits(len);
  } else {
    const FdBits f = fd_frame_bits(len);
    b.nominal += count * f.nominal_bits;
    b.data += count * f.data_bits;
  }
  b.frames += count;
}
uint64_t busy(const Bits& b, const BusConfig& bus) {
  if (bus.kind == BusKind::kClassic) return bits_to_ns(b.nominal, bus.nominal_bps);
  const uint64_t a = bits_to_ns(b.nominal, bus.nominal_bps);
  const uint64_t d = bits_to_ns(b.data, bus.data_bps);
  return (a == UINT64_MAX || d == UINT64_MAX) ? UINT64_MAX : a + d;
}
}  // namespace

bool Schedule::add(const PeriodicFrame& f) {
  if (count >= frames.size() || f.period == 0 || kHorizon % f.period != 0) return false;
  frames[count++] = f;
  return true;
}
bool Schedule::add_allowance(uint8_t len) {
  if (allowance_count >= allowance.size()) return false;
  allowance[allowance_count++] = len;
  return true;
}

ScheduleLoad schedule_load(const Schedule& s, const BusConfig& bus, uint32_t cycle_ns) {
  ScheduleLoad worst{};
  uint64_t worst_busy = 0;
  bool any = false;
  // The shiftable frames move together by 0..239 cycles against the fixed ones.
  bool has_shiftable = false;
  for (uint8_t i = 0; i < s.count; ++i) has_shiftable = has_shiftable || s.frames[i].shiftable;
  const uint32_t shifts = has_shiftable ? kHorizon : 1u;
  for (uint32_t shift = 0; shift < shifts; ++shift) {
    for (uint32_t c = 0; c < kHorizon; ++c) {
      Bits b;
      for (uint8_t i = 0; i < s.count; ++i) {
        const PeriodicFrame& f = s.frames[i];
        const uint32_t cc = f.shiftable ? (c + shift) % kHorizon : c;
        if (cc % f.period == f.phase % f.period) add_frame(b, f.len, f.count, bus);
      }
      for (uint8_t i = 0; i < s.allowance_count; ++i) add_frame(b, s.allowance[i], 1u, bus);
      const uint64_t t = busy(b, bus);
      if (!any || t > worst_busy) {
        any = true;
        worst_busy = t;
        worst.frames = b.frames;
        worst.nominal_bits = b.nominal;
        worst.data_bits = b.data;
        worst.worst_cycle = static_cast<uint8_t>(c);
      }
    }
  }
  worst.busy_ns = worst_busy;
  if (cycle_ns == 0 || worst_busy == UINT64_MAX) {
    worst.load_permyriad = UINT32_MAX;
    return worst;
  }
  const uint64_t pm = ceil_div(worst_busy * 10'000ull, cycle_ns);
  worst.load_permyriad = pm > UINT32_MAX ? UINT32_MAX : static_cast<uint32_t>(pm);
  worst.fits = worst_busy <= cycle_ns;
  worst.within_85 = worst.load_permyriad <= 8500u;
  return worst;
}

Schedule system_bus_schedule(const SystemBusPlan& p) {
  Schedule s;
  const uint8_t n = p.joints;
  for (uint8_t k = 0; k < n; ++k) {
    for (bool part_b : {false, true}) {
      PeriodicFrame f;
      f.len = system::kKnotLen;
      f.period = p.knot_period;
      f.phase = system::knot_frame_offset(k, part_b, n, p.knot_period);
      f.shiftable = true;
      s.add(f);
    }
    PeriodicFrame own;  // TPDO1 + the second frame of the own slot
    own.len = 8;
    own.period = p.slot_period;
    // Both arms uint8_t: with the int literal 0 as one arm, GCC 12 under -fsanitize=undefined
    // (which instruments the %) no longer sees that the int result fits and -Wconversion fires.
    own.phase = p.slot_period == 0
                    ? uint8_t{0}
                    : static_cast<uint8_t>(controller_node_id(static_cast<uint8_t>(k + 1)) % p.slot_period);
    own.count = 2;
    s.add(own);
  }
  s.add_allowance(8);  // the supervisor's one other frame
  return s;
}

Schedule drive_bus_schedule(const DriveBusPlan& p) {
  Schedule s;
  s.add(PeriodicFrame{1, 1, 0, 1, false});  // SYNC with counter
  for (uint8_t k = 0; k < p.joints; ++k) {
    s.add(PeriodicFrame{kCommandLen, 1, 0, 1, false});   // RPDO1
    s.add(PeriodicFrame{kFeedbackLen, 1, 0, 1, false});  // TPDO1
    if (p.slotted_events) {
      s.add(PeriodicFrame{8, p.joints, k, 2, false});  // one drive + one controller event
    } else {
      s.add_allowance(kDriveStatusLen);  // TPDO2 on change
      s.add_allowance(8);                // EMCY
      s.add_allowance(1);                // drive heartbeat
      s.add_allowance(1);                // controller heartbeat
    }
  }
  return s;
}

Schedule shared_bus_schedule(const DriveBusPlan& d, const SystemBusPlan& sp) {
  Schedule s = drive_bus_schedule(d);
  const Schedule sys = system_bus_schedule(sp);
  for (uint8_t i = 0; i < sys.count; ++i) s.add(sys.frames[i]);
  for (uint8_t i = 0; i < sys.allowance_count; ++i) s.add_allowance(sys.allowance[i]);
  return s;
}

}  // namespace dservo::protocol::bus
