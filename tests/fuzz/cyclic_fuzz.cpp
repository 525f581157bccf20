// The cyclic PDOs through their receive path (id, E2E, unpack): TPDO1 feedback, TPDO2 drive
// status and RPDO1 command, each with its own checker, fed one stream of frames (most with a
// valid CRC, so the sequence logic is reached). Invariants: only a deliverable E2E status
// delivers, and what is delivered re-encodes to the same frame; a frame with a wrong CRC or
// length never delivers; every check is counted exactly once and no counter ever goes down.
#include "dservo/protocol/cyclic.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;

namespace {

using dservo::fuzz::check_e2e_monotonic;
using dservo::fuzz::e2e_total;

struct Stream {
  dp::FunctionCode fc;
  dp::E2ECheckerConfig cfg;
  dp::E2ECheckerState st;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  const uint8_t node = static_cast<uint8_t>(1 + in.u8() % 127);
  const uint8_t delta = in.u8();  // any value: the checker clamps it to 1..14
  Stream s[3] = {{dp::FunctionCode::kTpdo1, dp::feedback_checker_config(node, delta), {}},
                 {dp::FunctionCode::kTpdo2, dp::drive_status_checker_config(node, delta), {}},
                 {dp::FunctionCode::kRpdo1, dp::command_checker_config(node, delta), {}}};
  while (!in.empty()) {
    const uint8_t how = in.u8();
    Stream& k = s[how % 3];
    dp::Frame f = in.frame();
    if (how & 4) f.id = dp::cob_id(k.fc, node);
    if (how & 8) f.len = k.cfg.frame_len;
    if ((how & 16) && f.len >= 2 && f.len <= 8) f.data[0] = dp::e2e_crc(dp::e2e_data_id(f.id), f);
    const dp::E2ECounters before = k.st.counters;
    if (how & 32 && how & 64) {
      dp::e2e_check_no_data(k.st);
      FUZZ_CHECK(e2e_total(k.st.counters) == e2e_total(before) + 1 || e2e_total(before) >= UINT32_MAX, "no-data not counted");
      continue;
    }
    const bool crc_ok = f.len >= 2 && f.len <= 8 && f.data[0] == dp::e2e_crc(k.cfg.data_id, f);
    const bool len_ok = f.len == k.cfg.frame_len;
    dp::ReceiveResult r{};
    dp::Frame g;
    if (k.fc == dp::FunctionCode::kTpdo1) {
      dp::Feedback out{};
      r = dp::receive_feedback(node, k.cfg, k.st, f, out);
      if (r.status == dp::CodecStatus::kOk) {
        dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
        FUZZ_CHECK(out.velocity_raw != -32768, "reserved velocity delivered");
        FUZZ_CHECK(dp::encode_feedback(node, out, tx, g) == dp::CodecStatus::kOk && g == f, "feedback round trip");
      }
    } else if (k.fc == dp::FunctionCode::kTpdo2) {
      dp::DriveStatus out{};
      r = dp::receive_drive_status(node, k.cfg, k.st, f, out);
      if (r.status == dp::CodecStatus::kOk) {
        dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
        FUZZ_CHECK(dp::encode_drive_status(node, out, tx, g) == dp::CodecStatus::kOk && g == f, "status round trip");
      }
    } else {
      dp::Command out{};
      r = dp::receive_command(node, k.cfg, k.st, f, out);
      if (r.status == dp::CodecStatus::kOk) {
        FUZZ_CHECK(out.kind == dp::SetpointKind::kVoltage || out.kind == dp::SetpointKind::kTorque, "kind");
        FUZZ_CHECK(out.setpoint_raw != -32768, "reserved setpoint delivered");
        dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
        FUZZ_CHECK(dp::encode_command(node, out, tx, g) == dp::CodecStatus::kOk && g == f, "command round trip");
      }
    }
    check_e2e_monotonic(before, k.st.counters);
    if (f.id != dp::cob_id(k.fc, node)) {
      FUZZ_CHECK(r.status == dp::CodecStatus::kWrongId && e2e_total(k.st.counters) == e2e_total(before), "foreign id counted");
      continue;
    }
    FUZZ_CHECK(e2e_total(k.st.counters) == e2e_total(before) + 1, "check not counted exactly once");
    if (r.status == dp::CodecStatus::kOk) {
      FUZZ_CHECK(dp::e2e_deliverable(r.e2e) && crc_ok && len_ok, "delivered without a good E2E check");
    }
    if (!crc_ok || !len_ok) FUZZ_CHECK(!dp::e2e_deliverable(r.e2e), "bad CRC or length deliverable");
    FUZZ_CHECK(k.st.last_counter <= 14, "reference counter %d", k.st.last_counter);
  }
  return 0;
}
