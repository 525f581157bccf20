// The cyclic PDOs through their receive paths (id, E2E, unpack), fed one stream of frames (most
// with a valid CRC, so the sequence logic is reached):
// - as the drive bus carries them: TPDO1 feedback and RPDO1 command bound to their SYNC cycle
//   (receive_*_bound, e2e_check_bound: what the joint and the drive use), under a SYNC counter
//   the input advances (overflow 15..240 in steps of 15, or no counter at all), with and
//   without an explicit e2e_open_cycle;
// - TPDO2 drive status and the unbound TPDO1/RPDO1 checks (tools and tests), each with its own
//   checker.
// Invariants: only a deliverable E2E status delivers, and what is delivered re-encodes to the
// same frame (bound: encode_*_bound with the cycle's SYNC counter); a frame with a wrong CRC or
// length never delivers; every check is counted exactly once and no counter ever goes down.
// Bound streams, against a model of the rule of e2e.hpp ("The cycle binding"): a CRC-good frame
// of the right length is kOk when its counter is a_k = s_k mod 15 and nothing of cycle k was
// accepted yet, kRepeated when something was, kLate 1..7 cycles behind, kWrongSequence
// otherwise (and always without a SYNC counter); at most one delivery per cycle.
#include "dservo/protocol/cyclic.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;

namespace {

using dservo::fuzz::check_e2e_monotonic;
using dservo::fuzz::e2e_total;

struct Stream {
  dp::FunctionCode fc;
  bool bound;
  dp::E2ECheckerConfig cfg;
  dp::E2ECheckerState st;
  // The model of a bound stream's open cycle.
  uint8_t model_open = 0;
  bool model_accepted = false;
};

// What e2e_check_bound must return for an intact frame (CRC and length good).
dp::E2EStatus expected_bound(const Stream& k, uint8_t counter, uint8_t sync) {
  if (sync == 0 || counter >= 15) return dp::E2EStatus::kWrongSequence;
  const int behind = ((sync % 15) - counter + 15) % 15;
  if (behind == 0) return k.model_accepted ? dp::E2EStatus::kRepeated : dp::E2EStatus::kOk;
  return behind <= 7 ? dp::E2EStatus::kLate : dp::E2EStatus::kWrongSequence;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  const uint8_t node = static_cast<uint8_t>(1 + in.u8() % 127);
  const uint8_t delta = in.u8();  // any value: the checker clamps it to 1..14
  const uint8_t ov = in.u8();     // 0: SYNCs without a counter; else overflow 15 * (1 + ov % 16)
  const uint8_t overflow = ov == 0 ? 0 : static_cast<uint8_t>(15 * (1 + ov % 16));
  uint8_t sync = overflow == 0 ? 0 : 1;
  Stream s[5] = {{dp::FunctionCode::kTpdo1, true, dp::feedback_checker_config(node), {}},
                 {dp::FunctionCode::kRpdo1, true, dp::command_checker_config(node), {}},
                 {dp::FunctionCode::kTpdo2, false, dp::drive_status_checker_config(node, delta), {}},
                 {dp::FunctionCode::kTpdo1, false, dp::feedback_checker_config(node, delta), {}},
                 {dp::FunctionCode::kRpdo1, false, dp::command_checker_config(node, delta), {}}};
  while (!in.empty()) {
    const uint8_t how = in.u8();
    if ((how & 0xE0) == 0xE0) {  // the next SYNC: every bound stream's cycle k+1
      if (overflow != 0) sync = static_cast<uint8_t>(sync % overflow + 1);
      for (Stream& b : s) {
        if (!b.bound) continue;
        if (how & 1) {
          dp::e2e_open_cycle(b.st, sync);
          b.model_open = sync;
          b.model_accepted = false;
        }
      }
      continue;
    }
    Stream& k = s[how % 5];
    dp::Frame f = in.frame();
    if (how & 8) f.id = dp::cob_id(k.fc, node);
    if (how & 16) f.len = k.cfg.frame_len;
    if (k.bound && (how & 64) && f.len >= 2 && f.len <= 8) {
      // Mostly the cycle's counter or one a few cycles behind, so every outcome is reached.
      f.data[1] = static_cast<uint8_t>((f.data[1] & 0xF0) | ((sync % 15 + 15 - (f.data[2] % 9)) % 15));
    }
    if ((how & 32) && f.len >= 2 && f.len <= 8) f.data[0] = dp::e2e_crc(dp::e2e_data_id(f.id), f);
    const dp::E2ECounters before = k.st.counters;
    if (!k.bound && (how & 0xC0) == 0xC0) {
      dp::e2e_check_no_data(k.st);
      FUZZ_CHECK(e2e_total(k.st.counters) == e2e_total(before) + 1 || e2e_total(before) >= UINT32_MAX, "no-data not counted");
      continue;
    }
    const bool crc_ok = f.len >= 2 && f.len <= 8 && f.data[0] == dp::e2e_crc(k.cfg.data_id, f);
    const bool len_ok = f.len == k.cfg.frame_len;
    const bool own_id = f.id == dp::cob_id(k.fc, node);
    dp::E2EStatus expect = dp::E2EStatus::kNoNewData;
    if (k.bound && own_id) {
      if (sync != k.model_open) {  // e2e_check_bound opens the cycle by itself
        k.model_open = sync;
        k.model_accepted = false;
      }
      if (crc_ok && len_ok) expect = expected_bound(k, static_cast<uint8_t>(f.data[1] & 0x0F), sync);
    }
    dp::ReceiveResult r{};
    dp::Frame g;
    if (k.fc == dp::FunctionCode::kTpdo1) {
      dp::Feedback out{};
      r = k.bound ? dp::receive_feedback_bound(node, k.cfg, k.st, f, sync, out)
                  : dp::receive_feedback(node, k.cfg, k.st, f, out);
      if (r.status == dp::CodecStatus::kOk) {
        FUZZ_CHECK(out.velocity_raw != -32768, "reserved velocity delivered");
        dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
        const dp::CodecStatus c = k.bound ? dp::encode_feedback_bound(node, out, sync, g) : dp::encode_feedback(node, out, tx, g);
        FUZZ_CHECK(c == dp::CodecStatus::kOk && g == f, "feedback round trip (bound %d)", k.bound);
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
      r = k.bound ? dp::receive_command_bound(node, k.cfg, k.st, f, sync, out)
                  : dp::receive_command(node, k.cfg, k.st, f, out);
      if (r.status == dp::CodecStatus::kOk) {
        FUZZ_CHECK(out.kind == dp::SetpointKind::kVoltage || out.kind == dp::SetpointKind::kTorque, "kind");
        FUZZ_CHECK(out.setpoint_raw != -32768, "reserved setpoint delivered");
        dp::E2ESender tx{static_cast<uint8_t>(f.data[1] & 0x0F)};
        const dp::CodecStatus c = k.bound ? dp::encode_command_bound(node, out, sync, g) : dp::encode_command(node, out, tx, g);
        FUZZ_CHECK(c == dp::CodecStatus::kOk && g == f, "command round trip (bound %d)", k.bound);
      }
    }
    check_e2e_monotonic(before, k.st.counters);
    if (!own_id) {
      FUZZ_CHECK(r.status == dp::CodecStatus::kWrongId && e2e_total(k.st.counters) == e2e_total(before), "foreign id counted");
      continue;
    }
    FUZZ_CHECK(e2e_total(k.st.counters) == e2e_total(before) + 1 || e2e_total(before) >= UINT32_MAX, "check not counted exactly once");
    if (r.status == dp::CodecStatus::kOk) {
      FUZZ_CHECK(dp::e2e_deliverable(r.e2e) && crc_ok && len_ok, "delivered without a good E2E check");
    }
    if (!crc_ok || !len_ok) FUZZ_CHECK(!dp::e2e_deliverable(r.e2e), "bad CRC or length deliverable");
    if (k.bound) {
      if (crc_ok && len_ok) {
        FUZZ_CHECK(r.e2e == expect, "bound status %d, the rule gives %d (sync %u, counter %u)", static_cast<int>(r.e2e),
                   static_cast<int>(expect), sync, f.data[1] & 0x0Fu);
      }
      if (r.status == dp::CodecStatus::kOk) {
        FUZZ_CHECK(!k.model_accepted, "a second delivery in one cycle");
      }
      // The checker judges one frame per cycle: an intact frame of the cycle's counter uses the
      // cycle up even when a reserved field value then keeps it from being delivered.
      if (r.e2e == dp::E2EStatus::kOk) k.model_accepted = true;
    } else {
      FUZZ_CHECK(k.st.last_counter <= 14, "reference counter %d", k.st.last_counter);
    }
  }
  return 0;
}
