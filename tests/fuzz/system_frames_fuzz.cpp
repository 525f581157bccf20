// The system bus's frames between the supervisor and a joint controller through their receive
// path (id, E2E, unpack): RPDO1 command, RPDO2 set-point, RPDO3/RPDO4 knot parts (supervisor ->
// joint), TPDO1 status and TPDO2 position report (joint -> supervisor), each with its own
// checker, fed one stream of frames (most with a valid CRC and the right id and length, so the
// field checks and the sequence logic are reached). Invariants: only a deliverable E2E status
// delivers, and what is delivered has every field in its documented range and re-encodes to
// the same frame; a frame with a wrong CRC or length never delivers; every check of a frame
// with the stream's id is counted exactly once, one of another id never; counters never go
// down. (The knots' pairing and binding to the SYNC are fuzz_stream's.)
#include "dservo/protocol/system.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;

namespace {

using dservo::fuzz::check_e2e_monotonic;
using dservo::fuzz::e2e_total;

enum Kind : uint8_t { kCommand, kSetpoint, kKnotA, kKnotB, kStatus, kPosition, kKinds };

struct Stream {
  uint32_t base;
  dp::E2ECheckerConfig cfg;
  dp::E2ECheckerState st;
};

// Receives `f` on stream `k`; on delivery checks the ranges and the round trip.
dp::ReceiveResult receive(Kind k, uint8_t node, Stream& s, const dp::Frame& f) {
  dp::ReceiveResult r{};
  dp::Frame g;
  dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
  switch (k) {
    case kCommand: {
      sys::Command c;
      r = sys::receive_command(node, s.cfg, s.st, f, c);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(c.mode == 0 || c.mode == 1 || c.mode == 8, "mode %d", c.mode);
      FUZZ_CHECK(c.start_sync <= 240 && c.setpoint_id <= 15, "start %u id %u", c.start_sync, c.setpoint_id);
      FUZZ_CHECK(sys::encode_command(node, c, tx, g) == dp::CodecStatus::kOk && g == f, "command round trip");
      break;
    }
    case kSetpoint: {
      sys::Setpoint p;
      r = sys::receive_setpoint(node, s.cfg, s.st, f, p);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(p.setpoint_id <= 15 && p.target_position != INT32_MIN, "set-point fields");
      FUZZ_CHECK(sys::encode_setpoint(node, p, tx, g) == dp::CodecStatus::kOk && g == f, "set-point round trip");
      break;
    }
    case kKnotA: {
      sys::KnotPosition a;
      r = sys::receive_knot_position(node, s.cfg, s.st, f, a);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(a.tag_low <= 15 && a.position != INT32_MIN && a.torque_offset != INT16_MIN, "knot A fields");
      FUZZ_CHECK(sys::encode_knot_position(node, a, tx, g) == dp::CodecStatus::kOk && g == f, "knot A round trip");
      break;
    }
    case kKnotB: {
      sys::KnotVelocity b;
      r = sys::receive_knot_velocity(node, s.cfg, s.st, f, b);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(b.tag_high <= 15 && b.velocity != INT32_MIN && b.acceleration != INT16_MIN, "knot B fields");
      FUZZ_CHECK(sys::encode_knot_velocity(node, b, tx, g) == dp::CodecStatus::kOk && g == f, "knot B round trip");
      break;
    }
    case kStatus: {
      sys::Status st;
      r = sys::receive_status(node, s.cfg, s.st, f, st);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(st.gap_counter <= 15 && (st.error_register & 0x40u) == 0 && st.following_error != INT16_MIN,
                 "status fields");
      FUZZ_CHECK(sys::encode_status(node, st, tx, g) == dp::CodecStatus::kOk && g == f, "status round trip");
      break;
    }
    default: {
      sys::PositionReport p;
      r = sys::receive_position(node, s.cfg, s.st, f, p);
      if (r.status != dp::CodecStatus::kOk) break;
      FUZZ_CHECK(p.accepted_setpoint_id <= 15, "position report set-point id %u", p.accepted_setpoint_id);
      FUZZ_CHECK(sys::encode_position(node, p, tx, g) == dp::CodecStatus::kOk && g == f, "position round trip");
      break;
    }
  }
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  const uint8_t node = static_cast<uint8_t>(1 + in.u8() % 127);
  Stream s[kKinds] = {{sys::kCobCommand, sys::command_checker_config(node), {}},
                      {sys::kCobSetpoint, sys::setpoint_checker_config(node), {}},
                      {sys::kCobKnotPosition, sys::knot_position_checker_config(node), {}},
                      {sys::kCobKnotVelocity, sys::knot_velocity_checker_config(node), {}},
                      {sys::kCobStatus, sys::status_checker_config(node, in.u8()), {}},
                      {sys::kCobPosition, sys::position_checker_config(node), {}}};
  if (in.u8() & 1) {
    for (Stream& x : s) sys::e2e_expect_counter_zero(x.st);  // after NMT Start
  }
  while (!in.empty()) {
    const uint8_t how = in.u8();
    const Kind k = static_cast<Kind>(how % kKinds);
    Stream& x = s[k];
    dp::Frame f = in.frame();
    if (how & 0x08) f.id = sys::system_cob_id(x.base, node);
    if (how & 0x10) f.len = x.cfg.frame_len;
    if ((how & 0x20) && f.len >= 2 && f.len <= 8) f.data[0] = dp::e2e_crc(dp::e2e_data_id(f.id), f);
    const dp::E2ECounters before = x.st.counters;
    const bool crc_ok = f.len >= 2 && f.len <= 8 && f.data[0] == dp::e2e_crc(x.cfg.data_id, f);
    const bool len_ok = f.len == x.cfg.frame_len;
    const dp::ReceiveResult r = receive(k, node, x, f);
    check_e2e_monotonic(before, x.st.counters);
    if (f.id != sys::system_cob_id(x.base, node)) {
      FUZZ_CHECK(r.status == dp::CodecStatus::kWrongId && e2e_total(x.st.counters) == e2e_total(before), "foreign id counted");
      continue;
    }
    FUZZ_CHECK(e2e_total(x.st.counters) == e2e_total(before) + 1 || e2e_total(before) >= UINT32_MAX,
               "check not counted exactly once");
    if (r.status == dp::CodecStatus::kOk) {
      FUZZ_CHECK(dp::e2e_deliverable(r.e2e) && crc_ok && len_ok, "delivered without a good E2E check");
    }
    if (!crc_ok || !len_ok) FUZZ_CHECK(!dp::e2e_deliverable(r.e2e), "bad CRC or length deliverable");
    FUZZ_CHECK(x.st.last_counter <= 14, "reference counter %d", x.st.last_counter);
  }
  return 0;
}
