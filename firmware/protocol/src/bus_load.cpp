#include "dservo/protocol/bus_load.hpp"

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

}  // namespace dservo::protocol::bus
