#include "dservo/protocol/cyclic.hpp"

namespace dservo::protocol {
namespace {

// Symmetric int16 range: -32768 is never produced, so negating a raw value cannot overflow.
constexpr int32_t kI16Max = 32767;

template <typename F>
constexpr bool is_nan(F v) {
  return v != v;  // no <cmath> in the freestanding subset
}

// Round half away from zero and clamp to [-32767, 32767]. "Saturated" means the rounded value
// would lie outside the range. Single precision on purpose: this runs in the 1 kHz loop of a
// Cortex-M4F, whose FPU has no double; every bound used here (32767.5) is exact in float.
Scaled<int16_t> to_i16(float v) {
  if (is_nan(v)) return {0, ScaleStatus::kNotANumber};
  constexpr float kLimit = static_cast<float>(kI16Max);
  if (v >= kLimit + 0.5f) return {static_cast<int16_t>(kI16Max), ScaleStatus::kSaturated};
  if (v <= -(kLimit + 0.5f)) return {static_cast<int16_t>(-kI16Max), ScaleStatus::kSaturated};
  const float r = v >= 0.0f ? v + 0.5f : v - 0.5f;
  // |r| < 32768, so the truncating conversion is in range; the clamp catches the edge.
  int32_t i = static_cast<int32_t>(r);
  if (i > kI16Max) i = kI16Max;
  if (i < -kI16Max) i = -kI16Max;
  return {static_cast<int16_t>(i), ScaleStatus::kOk};
}

bool id_ok(uint8_t node_id, FunctionCode fc, const Frame& f) {
  return is_valid_node_id(node_id) && f.id == cob_id(fc, node_id);
}

Frame blank(uint32_t id, uint8_t len) {
  Frame f;
  f.id = id;
  f.len = len;
  return f;
}

}  // namespace

Scaled<int16_t> velocity_to_raw(float velocity_counts_s) {
  return to_i16(velocity_counts_s * (1.0f / kVelocityLsb_counts_s));  // 1/15.625 = 0.064
}

Scaled<int16_t> voltage_to_raw(float voltage_V, uint32_t lsb_uV) {
  if (!voltage_lsb_valid(lsb_uV)) return {0, ScaleStatus::kNotANumber};
  // 1e6 / lsb in float: exact 1000 for the default, so the 1 mV path is unchanged.
  return to_i16(voltage_V * (1.0e6f / static_cast<float>(lsb_uV)));
}

Scaled<int16_t> torque_to_raw(float torque_Nm, float rated_torque_Nm) {
  if (is_nan(rated_torque_Nm) || !(rated_torque_Nm > 0.0f) || rated_torque_Nm > 3.0e38f) {
    return {0, ScaleStatus::kNotANumber};
  }
  return to_i16(torque_Nm / rated_torque_Nm * 1000.0f);
}

Scaled<int32_t> position_to_raw(double position_counts) {
  if (is_nan(position_counts)) return {0, ScaleStatus::kNotANumber};
  // The full int32 range: 0x6064 is INTEGER32 and has no sign-symmetry concern here.
  if (position_counts >= 2147483647.5) return {INT32_MAX, ScaleStatus::kSaturated};
  if (position_counts <= -2147483648.5) return {INT32_MIN, ScaleStatus::kSaturated};
  const double r = position_counts >= 0.0 ? position_counts + 0.5 : position_counts - 0.5;
  if (r >= 2147483647.0) return {INT32_MAX, ScaleStatus::kOk};
  if (r <= -2147483648.0) return {INT32_MIN, ScaleStatus::kOk};
  return {static_cast<int32_t>(r), ScaleStatus::kOk};
}

bool warning_or_limit_from_statusword(uint16_t statusword) {
  return (statusword & (cia402::sw::kWarning | cia402::sw::kInternalLimitActive)) != 0;
}

// --- TPDO1 ----------------------------------------------------------------------------------
namespace {
Frame feedback_frame(uint8_t node_id, const Feedback& fb) {
  Frame f = blank(cob_id(FunctionCode::kTpdo1, node_id), kFeedbackLen);
  const uint8_t state_code = static_cast<uint8_t>(static_cast<uint8_t>(fb.state) & 0x07u);
  f.data[1] = static_cast<uint8_t>((static_cast<unsigned>(state_code) << 4u) |
                                   (fb.warning_or_limit ? 0x80u : 0x00u));
  bytes::put_u32(f.data, 2, bytes::from_i32(fb.position_counts));
  // Symmetric range as for every scaled int16 field: -32768 saturates to -32767.
  const int16_t v = fb.velocity_raw < -32767 ? static_cast<int16_t>(-32767) : fb.velocity_raw;
  bytes::put_u16(f.data, 6, bytes::from_i16(v));
  return f;
}
}  // namespace

CodecStatus encode_feedback(uint8_t node_id, const Feedback& fb, E2ESender& sender, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  Frame f = feedback_frame(node_id, fb);
  e2e_protect(sender, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_feedback_bound(uint8_t node_id, const Feedback& fb, uint8_t sync_counter,
                                  Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (sync_counter == 0u) return CodecStatus::kInvalidField;  // no SYNC counter: no binding
  Frame f = feedback_frame(node_id, fb);
  e2e_protect_counter(f, bound_counter(sync_counter));
  out = f;
  return CodecStatus::kOk;
}

CodecStatus unpack_feedback(uint8_t node_id, const Frame& f, Feedback& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!id_ok(node_id, FunctionCode::kTpdo1, f)) return CodecStatus::kWrongId;
  if (f.len != kFeedbackLen) return CodecStatus::kWrongLength;
  Feedback fb;
  fb.state = static_cast<cia402::State>((f.data[1] >> 4) & 0x07u);  // all 8 codes are states
  fb.warning_or_limit = (f.data[1] & 0x80u) != 0;
  fb.position_counts = bytes::to_i32(bytes::get_u32(f.data, 2));
  fb.velocity_raw = bytes::to_i16(bytes::get_u16(f.data, 6));
  // The velocity range is symmetric: 0x8000 is never sent, so a received one is refused (as the
  // command's setpoint), never wrapped or clamped into a value the drive did not send.
  if (fb.velocity_raw == -32768) return CodecStatus::kInvalidField;
  out = fb;
  return CodecStatus::kOk;
}

// --- TPDO2 ----------------------------------------------------------------------------------
CodecStatus encode_drive_status(uint8_t node_id, const DriveStatus& st, E2ESender& sender,
                                Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  Frame f = blank(cob_id(FunctionCode::kTpdo2, node_id), kDriveStatusLen);
  bytes::put_u16(f.data, 2, st.statusword);
  f.data[4] = bytes::from_i8(st.mode_display);
  bytes::put_u16(f.data, 5, st.error_code);
  e2e_protect(sender, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus unpack_drive_status(uint8_t node_id, const Frame& f, DriveStatus& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!id_ok(node_id, FunctionCode::kTpdo2, f)) return CodecStatus::kWrongId;
  if (f.len != kDriveStatusLen) return CodecStatus::kWrongLength;
  if ((f.data[1] & 0xF0u) != 0) return CodecStatus::kInvalidField;  // reserved bits
  DriveStatus st;
  st.statusword = bytes::get_u16(f.data, 2);
  st.mode_display = bytes::to_i8(f.data[4]);
  st.error_code = bytes::get_u16(f.data, 5);
  out = st;
  return CodecStatus::kOk;
}

// --- RPDO1 ----------------------------------------------------------------------------------
namespace {
Frame command_frame(uint8_t node_id, const Command& cmd) {
  Frame f = blank(cob_id(FunctionCode::kRpdo1, node_id), kCommandLen);
  f.data[1] = static_cast<uint8_t>(static_cast<uint8_t>(cmd.kind) << 4);
  bytes::put_u16(f.data, 2, cmd.controlword);
  // -32768 is outside the symmetric setpoint range: saturate, never wrap.
  const int16_t sp = cmd.setpoint_raw < -32767 ? static_cast<int16_t>(-32767) : cmd.setpoint_raw;
  bytes::put_u16(f.data, 4, bytes::from_i16(sp));
  return f;
}
bool kind_valid(SetpointKind k) {
  return k == SetpointKind::kVoltage || k == SetpointKind::kTorque;
}
}  // namespace

CodecStatus encode_command(uint8_t node_id, const Command& cmd, E2ESender& sender, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!kind_valid(cmd.kind)) return CodecStatus::kInvalidField;
  Frame f = command_frame(node_id, cmd);
  e2e_protect(sender, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_command_bound(uint8_t node_id, const Command& cmd, uint8_t sync_counter,
                                 Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!kind_valid(cmd.kind) || sync_counter == 0u) return CodecStatus::kInvalidField;
  Frame f = command_frame(node_id, cmd);
  e2e_protect_counter(f, bound_counter(sync_counter));
  out = f;
  return CodecStatus::kOk;
}

CodecStatus unpack_command(uint8_t node_id, const Frame& f, Command& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!id_ok(node_id, FunctionCode::kRpdo1, f)) return CodecStatus::kWrongId;
  if (f.len != kCommandLen) return CodecStatus::kWrongLength;
  const uint8_t kind = static_cast<uint8_t>(f.data[1] >> 4);
  if (kind > static_cast<uint8_t>(SetpointKind::kTorque)) return CodecStatus::kInvalidField;
  const int16_t sp = bytes::to_i16(bytes::get_u16(f.data, 4));
  if (sp == -32768) return CodecStatus::kInvalidField;
  Command c;
  c.kind = static_cast<SetpointKind>(kind);
  c.controlword = bytes::get_u16(f.data, 2);
  c.setpoint_raw = sp;
  out = c;
  return CodecStatus::kOk;
}

// --- E2E receive path -----------------------------------------------------------------------
E2ECheckerConfig feedback_checker_config(uint8_t node_id, uint8_t max_delta) {
  return {e2e_data_id(cob_id(FunctionCode::kTpdo1, node_id)), kFeedbackLen, max_delta};
}
E2ECheckerConfig drive_status_checker_config(uint8_t node_id, uint8_t max_delta) {
  return {e2e_data_id(cob_id(FunctionCode::kTpdo2, node_id)), kDriveStatusLen, max_delta};
}
E2ECheckerConfig command_checker_config(uint8_t node_id, uint8_t max_delta) {
  return {e2e_data_id(cob_id(FunctionCode::kRpdo1, node_id)), kCommandLen, max_delta};
}

namespace {
// id check, then `check` (the E2E check of the stream), then unpack.
template <typename T, typename Check, typename Unpack>
ReceiveResult receive(uint8_t node_id, FunctionCode fc, const Frame& f, T& out, Check check,
                      Unpack unpack) {
  if (!is_valid_node_id(node_id)) return {CodecStatus::kInvalidNodeId, E2EStatus::kNoNewData};
  if (f.id != cob_id(fc, node_id)) return {CodecStatus::kWrongId, E2EStatus::kNoNewData};
  const E2EStatus e = check();
  if (!e2e_deliverable(e)) return {CodecStatus::kE2E, e};
  T value;
  const CodecStatus c = unpack(node_id, f, value);
  if (c != CodecStatus::kOk) return {c, e};
  out = value;
  return {CodecStatus::kOk, e};
}
}  // namespace

ReceiveResult receive_feedback(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, Feedback& out) {
  return receive(
      node_id, FunctionCode::kTpdo1, f, out, [&] { return e2e_check(cfg, st, f); },
      unpack_feedback);
}
ReceiveResult receive_drive_status(uint8_t node_id, const E2ECheckerConfig& cfg,
                                   E2ECheckerState& st, const Frame& f, DriveStatus& out) {
  return receive(
      node_id, FunctionCode::kTpdo2, f, out, [&] { return e2e_check(cfg, st, f); },
      unpack_drive_status);
}
ReceiveResult receive_command(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                              const Frame& f, Command& out) {
  return receive(
      node_id, FunctionCode::kRpdo1, f, out, [&] { return e2e_check(cfg, st, f); }, unpack_command);
}
ReceiveResult receive_feedback_bound(uint8_t node_id, const E2ECheckerConfig& cfg,
                                     E2ECheckerState& st, const Frame& f, uint8_t sync_counter,
                                     Feedback& out) {
  return receive(
      node_id, FunctionCode::kTpdo1, f, out,
      [&] { return e2e_check_bound(cfg, st, f, sync_counter); }, unpack_feedback);
}
ReceiveResult receive_command_bound(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, uint8_t sync_counter,
                                    Command& out) {
  return receive(
      node_id, FunctionCode::kRpdo1, f, out,
      [&] { return e2e_check_bound(cfg, st, f, sync_counter); }, unpack_command);
}

// --- COB-ID split ---------------------------------------------------------------------------
bool split_cob_id(uint32_t id, CobIdParts& out) {
  if (id > kMaxStandardId) return false;
  const uint32_t base = id & 0x780u;
  const uint8_t node = static_cast<uint8_t>(id & 0x7Fu);
  if (node == 0u) return false;  // NMT, SYNC, or an unused base id
  FunctionCode fc;
  switch (base) {
    case 0x080u:
      fc = FunctionCode::kEmcy;
      break;
    case 0x180u:
      fc = FunctionCode::kTpdo1;
      break;
    case 0x200u:
      fc = FunctionCode::kRpdo1;
      break;
    case 0x280u:
      fc = FunctionCode::kTpdo2;
      break;
    case 0x300u:
      fc = FunctionCode::kRpdo2;
      break;
    case 0x580u:
      fc = FunctionCode::kSdoTx;
      break;
    case 0x600u:
      fc = FunctionCode::kSdoRx;
      break;
    case 0x700u:
      fc = FunctionCode::kHeartbeat;
      break;
    default:
      return false;
  }
  out = CobIdParts{fc, node};
  return true;
}

}  // namespace dservo::protocol
