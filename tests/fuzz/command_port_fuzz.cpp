// Stateful: the joint controller's command port on the system bus (firmware/joint
// command_port.hpp), fed by a script from the fuzzer's bytes: commands a supervisor sends
// correctly (any controlword, mode, start counter and set-point id), PP set-points and CSP
// knots with fuzzer-chosen fields, supervisor heartbeats, arbitrary frames, SDO requests to
// the controller's server (reads and writes of its objects, any value, in any NMT state), the
// controller's own EMCY and heartbeat frames for its slot (when the fuzzer turns that on), and
// SYNCs with a
// joint situation the fuzzer picks (drive ready or not, a fault, at rest, positions including
// NaN), with the counter advancing by 1..3.
//
// Twin B receives, before every PDO frame twin A receives, a copy with one data byte changed
// (the CRC-8 always sees a changed byte): it is counted and never acted on, so both twins
// decide the same intents and report the same statusword at every SYNC.
//
// Invariants at every SYNC:
//  - the intent's numbers are finite (a target, a duration, a knot, a deceleration) whenever
//    the field is used; a stop has a deceleration and a jerk > 0;
//  - a move only in PP (mode display 1) and Operation enabled, a segment only in CSP (8) and
//    Operation enabled; never a move or a segment in the SYNC that begins a stop;
//  - the loop is closed only in Operation enabled or Quick stop active with the drive ready;
//  - the statusword's state bits are the pattern of the state;
//  - counters never decrease; the controller's events sent and dropped never exceed those
//    queued, and none is sent unless the configuration turns them on;
//  - after an SDO request, the configuration in force is what the dictionary holds (a
//    written profile velocity, deceleration, jerk or window, read back in its units) and every
//    rate the stops use stays > 0.
#include <cmath>
#include <cstdint>

#include "dservo/joint/command_port.hpp"
#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/sdo.hpp"
#include "fuzz_support.hpp"

namespace {

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;
namespace dj = dservo::joint;
using dservo::fuzz::Bytes;

constexpr uint8_t kNode = 0x42;

struct Supervisor {
  dp::E2ESender cmd{}, sp{}, ka{}, kb{};
};

bool finite_or_unused(bool used, double v) { return !used || std::isfinite(v); }

void check_intent(const dj::CommandIntent& in, const dj::CommandPort& p, bool drive_ready) {
  namespace c = dp::cia402;
  const bool oe = p.state() == c::State::kOperationEnabled;
  FUZZ_CHECK(!in.move || (oe && p.mode() == 1), "move outside PP/Operation enabled (state %d mode %d)",
             static_cast<int>(p.state()), p.mode());
  FUZZ_CHECK(!in.segment || (oe && p.mode() == 8), "segment outside CSP/Operation enabled (state %d mode %d)",
             static_cast<int>(p.state()), p.mode());
  FUZZ_CHECK(in.stop == dj::StopReason::kNone || (!in.move && !in.segment), "a stop and a move in one SYNC");
  FUZZ_CHECK(in.stop == dj::StopReason::kNone ||
                 (in.stop_deceleration_rad_s2 > 0 && in.stop_jerk_rad_s3 > 0 &&
                  std::isfinite(in.stop_deceleration_rad_s2) && std::isfinite(in.stop_jerk_rad_s3)),
             "a stop without its limits");
  FUZZ_CHECK(finite_or_unused(in.move, in.target_rad) && finite_or_unused(in.move, in.duration_s) &&
                 (!in.move || !in.quintic || in.duration_s > 0),
             "move with target %g duration %g", in.target_rad, in.duration_s);
  FUZZ_CHECK(finite_or_unused(in.segment, in.knot_q_rad) && finite_or_unused(in.segment, in.knot_qd_rad_s) &&
                 finite_or_unused(in.segment, in.knot_qdd_rad_s2) &&
                 finite_or_unused(in.segment, in.knot_torque_Nm) && (!in.segment || in.knot_in_cycles > 0),
             "segment with a non-finite knot or no lead");
  FUZZ_CHECK(!in.close_loop || (c::power_stage_enabled(p.state()) && drive_ready), "loop closed in state %d",
             static_cast<int>(p.state()));
  const c::StatusPattern pat = c::status_pattern(p.state());
  FUZZ_CHECK((p.statusword() & pat.mask) == pat.value, "statusword 0x%04x not the pattern of state %d",
             p.statusword(), static_cast<int>(p.state()));
}

bool same(const dj::CommandIntent& a, const dj::CommandIntent& b) {
  return a.close_loop == b.close_loop && a.open_loop == b.open_loop && a.fault_reset == b.fault_reset &&
         a.stop == b.stop && a.move == b.move && a.segment == b.segment && a.knot_in_cycles == b.knot_in_cycles &&
         (!a.move || (a.target_rad == b.target_rad && a.duration_s == b.duration_s)) &&
         (!a.segment || (a.knot_q_rad == b.knot_q_rad && a.knot_torque_Nm == b.knot_torque_Nm));
}

void check_counters(const dj::CommandPortCounters& a, const dj::CommandPortCounters& b) {
  FUZZ_CHECK(b.frames_rejected >= a.frames_rejected && b.setpoints_accepted >= a.setpoints_accepted &&
                 b.setpoints_refused >= a.setpoints_refused && b.link_stops >= a.link_stops &&
                 b.supervisor_timeouts >= a.supervisor_timeouts && b.stream_gaps >= a.stream_gaps &&
                 b.segments >= a.segments && b.events_sent >= a.events_sent &&
                 b.events_dropped >= a.events_dropped,
             "a counter decreased");
}

// The configuration in force against the dictionary it was written through.
void check_objects(const dj::CommandPort& p) {
  namespace cod = dp::controller_od;
  namespace ix = dp::controller_od::index;
  const dj::CommandPortConfig& c = p.config();
  const auto v = [&p](uint16_t index, uint8_t sub) {
    return static_cast<double>(cod::value_or(p.objects(), index, sub, -1));
  };
  FUZZ_CHECK(c.profile_velocity_rad_s == v(ix::kProfileVelocity, 0) / 1e6, "0x6081 %g vs %g",
             c.profile_velocity_rad_s, v(ix::kProfileVelocity, 0));
  FUZZ_CHECK(c.profile_deceleration_rad_s2 == v(ix::kProfileDeceleration, 0) / 1e3, "0x6084");
  FUZZ_CHECK(c.quick_stop_deceleration_rad_s2 == v(ix::kQuickStopDeceleration, 0) / 1e3, "0x6085");
  FUZZ_CHECK(c.stop_jerk_rad_s3 == v(ix::kStopJerk, 0) / 1e3, "0x210A");
  FUZZ_CHECK(c.knot_period == v(ix::kInterpolationTimePeriod, 1), "0x60C2");
  FUZZ_CHECK(c.gap_limit == v(ix::kStreamGapLimit, 0), "0x2103");
  FUZZ_CHECK(c.overflow == 240 && v(ix::kSyncCounterOverflow, 0) == 240, "0x1019 changed at run time");
  FUZZ_CHECK(c.profile_deceleration_rad_s2 > 0 && c.quick_stop_deceleration_rad_s2 > 0 && c.stop_jerk_rad_s3 > 0,
             "a stop rate <= 0");
}

// The objects a request names: mostly the port's own, sometimes any index.
constexpr uint16_t kIndices[] = {0x1000, 0x1016, 0x1019, 0x1029, 0x1800, 0x2103, 0x2104, 0x210A, 0x6040,
                                 0x6041, 0x6060, 0x6064, 0x6065, 0x6067, 0x6081, 0x6083, 0x6084, 0x6085,
                                 0x6086, 0x60C2, 0x60F4};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  dj::CommandPortConfig cfg;
  cfg.node_id = kNode;
  cfg.slot_start = kNode;
  const uint8_t periods[] = {1, 2, 4, 8};
  cfg.knot_period = periods[in.u8() & 3];
  cfg.gap_limit = static_cast<uint8_t>(1 + in.u8() % 12);
  const uint8_t pt = in.u8();
  cfg.profile_type = (pt & 1) ? -1 : 0;
  cfg.events_on_system_bus = (pt & 2) != 0;
  cfg.supervisor_heartbeat = dp::nmt::consumer_entry(sys::kSupervisorNodeId, static_cast<uint16_t>(in.u8()));
  dj::CommandPort a, b;
  a.configure(cfg);
  b.configure(cfg);
  Supervisor sup;
  uint8_t sync = 0;
  uint32_t cycle = 0;
  dj::PortOutputs oa, ob;
  uint32_t events_queued = 0;
  while (!in.empty() && cycle < 4000) {
    const uint8_t op = in.u8();
    dp::Frame f;
    bool pdo = true;
    switch (op % 8) {
      case 0: {
        sys::Command c{in.u16(), static_cast<int8_t>(in.u8()), in.u8(), static_cast<uint8_t>(in.u8() & 0xF)};
        if (sys::encode_command(kNode, c, sup.cmd, f) != dp::CodecStatus::kOk) continue;
        break;
      }
      case 1: {
        sys::Setpoint p{static_cast<uint8_t>(in.u8() & 0xF), static_cast<int32_t>(in.u32()), in.u16()};
        if (sys::encode_setpoint(kNode, p, sup.sp, f) != dp::CodecStatus::kOk) continue;
        break;
      }
      case 2: {
        const uint8_t tag = in.u8();
        sys::KnotPosition k{static_cast<uint8_t>(tag & 0xF), static_cast<int32_t>(in.u32()),
                            static_cast<int16_t>(in.u16())};
        if (sys::encode_knot_position(kNode, k, sup.ka, f) != dp::CodecStatus::kOk) continue;
        a.receive(f);
        b.receive(f);
        sys::KnotVelocity v{static_cast<uint8_t>(tag >> 4), static_cast<int32_t>(in.u32()),
                            static_cast<int16_t>(in.u16())};
        if (sys::encode_knot_velocity(kNode, v, sup.kb, f) != dp::CodecStatus::kOk) continue;
        break;
      }
      case 3:
        dp::nmt::encode_heartbeat(sys::kSupervisorNodeId, dp::nmt::NodeState::kOperational, f);
        pdo = false;
        break;
      case 4: {
        f = in.frame();
        pdo = false;  // arbitrary: both twins see the same frame
        // The controller's own EMCY or heartbeat (what the joint hands the port) for its slot.
        dp::nmt::Heartbeat h;
        uint8_t node = 0;
        dp::emcy::Emergency e;
        if (dp::nmt::decode_heartbeat(f, h) || dp::emcy::decode_emcy(f, node, e)) {
          a.queue_event(f);
          b.queue_event(f);
          ++events_queued;
        }
        break;
      }
      case 5: {  // an SDO request, the same to both twins
        dp::sdo::Message m;
        const uint8_t how = in.u8();
        m.kind = (how & 1) ? dp::sdo::Kind::kDownloadRequest : dp::sdo::Kind::kUploadRequest;
        m.index = (how & 2) ? in.u16() : kIndices[in.u8() % (sizeof kIndices / sizeof kIndices[0])];
        m.subindex = static_cast<uint8_t>((how & 4) ? in.u8() : in.u8() % 7);
        m.size = m.kind == dp::sdo::Kind::kDownloadRequest ? static_cast<uint8_t>(in.u8() % 5) : 0;
        m.data = in.u32();
        if (!dp::sdo::encode_request(kNode, m, f)) continue;
        if (how & 8) f = in.frame();  // or any frame on the request's id
        f.id = dp::cob_id(dp::FunctionCode::kSdoRx, kNode);
        const dp::nmt::NodeState states[] = {dp::nmt::NodeState::kPreOperational, dp::nmt::NodeState::kOperational};
        const dp::nmt::NodeState st = states[(how >> 4) & 1];
        a.receive_sdo(f, st);
        b.receive_sdo(f, st);
        check_objects(a);
        continue;
      }
      default: {
        const dj::CommandPortCounters ca = a.counters();
        sync = sys::sync_add(sync, 1u + in.u8() % 3u, 240);
        cycle += 1;
        dj::JointSituation js;
        const uint8_t s = in.u8();
        js.drive_ready = (s & 1) != 0;
        js.fault = (s & 2) != 0;
        js.at_rest = (s & 4) != 0;
        js.internal_limit = (s & 8) != 0;
        js.q_rad = (s & 16) ? in.raw_double() : static_cast<double>(static_cast<int16_t>(in.u16())) * 1e-3;
        js.q_d_rad = (s & 32) ? in.raw_double() : js.q_rad;
        const dj::CommandIntent ia = a.at_sync(cycle, sync, js, oa);
        const dj::CommandIntent ib = b.at_sync(cycle, sync, js, ob);
        check_intent(ia, a, js.drive_ready);
        FUZZ_CHECK(same(ia, ib), "the twin with corrupted copies decided otherwise at cycle %u", cycle);
        FUZZ_CHECK(a.statusword() == b.statusword(), "statusword 0x%04x vs the twin's 0x%04x", a.statusword(),
                   b.statusword());
        FUZZ_CHECK(oa.count <= dj::kMaxPortFrames, "too many frames");
        check_counters(ca, a.counters());
        FUZZ_CHECK(a.counters().events_sent + a.counters().events_dropped <= events_queued,
                   "%u events sent and %u dropped of %u queued", a.counters().events_sent,
                   a.counters().events_dropped, events_queued);
        FUZZ_CHECK(cfg.events_on_system_bus || a.counters().events_sent == 0, "an event sent with events off");
        continue;
      }
    }
    if (pdo) {
      dp::Frame bad = f;
      const uint8_t len = bad.len > 8 ? 8 : bad.len;
      if (len > 0) {
        const uint8_t i = static_cast<uint8_t>(in.u8() % len);
        bad.data[i] = static_cast<uint8_t>(bad.data[i] ^ (1u + in.u8() % 255u));
        b.receive(bad);
      }
    }
    a.receive(f);
    b.receive(f);
  }
  return 0;
}
