#include "dservo/protocol/system.hpp"

namespace dservo::protocol::system {
namespace {

constexpr int32_t kI32Max = 2147483647;
constexpr int32_t kI16Max = 32767;

bool is_nan(double v) {
  return v != v;  // no <cmath> in the freestanding subset
}

// Round half away from zero and clamp to the symmetric range [-limit, limit].
template <typename T>
Scaled<T> round_symmetric(double v, double limit) {
  if (is_nan(v)) return {0, ScaleStatus::kNotANumber};
  if (v >= limit + 0.5) return {static_cast<T>(limit), ScaleStatus::kSaturated};
  if (v <= -(limit + 0.5)) return {static_cast<T>(-limit), ScaleStatus::kSaturated};
  const double r = v >= 0.0 ? v + 0.5 : v - 0.5;
  double t = static_cast<double>(static_cast<int64_t>(r));
  if (t > limit) t = limit;
  if (t < -limit) t = -limit;
  return {static_cast<T>(static_cast<int64_t>(t)), ScaleStatus::kOk};
}

Frame blank(uint32_t base, uint8_t node_id, uint8_t len) {
  Frame f;
  f.id = system_cob_id(base, node_id);
  f.len = len;
  return f;
}

bool id_ok(uint8_t node_id, uint32_t base, const Frame& f) {
  return is_valid_node_id(node_id) && f.id == system_cob_id(base, node_id);
}

CodecStatus check_frame(uint8_t node_id, uint32_t base, uint8_t len, const Frame& f) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (!id_ok(node_id, base, f)) return CodecStatus::kWrongId;
  if (f.len != len) return CodecStatus::kWrongLength;
  return CodecStatus::kOk;
}

uint8_t nibble(const Frame& f) {
  return static_cast<uint8_t>(f.data[1] >> 4);
}

bool mode_ok(int8_t m) {
  return m == 0 || m == 1 || m == 8;
}

template <typename T, typename Unpack>
ReceiveResult receive(uint8_t node_id, uint32_t base, const E2ECheckerConfig& cfg,
                      E2ECheckerState& st, const Frame& f, T& out, Unpack unpack) {
  if (!is_valid_node_id(node_id)) return {CodecStatus::kInvalidNodeId, E2EStatus::kNoNewData};
  if (f.id != system_cob_id(base, node_id)) return {CodecStatus::kWrongId, E2EStatus::kNoNewData};
  const E2EStatus e = e2e_check(cfg, st, f);
  if (!e2e_deliverable(e)) return {CodecStatus::kE2E, e};
  T value;
  const CodecStatus c = unpack(node_id, f, value);
  if (c != CodecStatus::kOk) return {c, e};
  out = value;
  return {CodecStatus::kOk, e};
}

E2ECheckerConfig checker(uint32_t base, uint8_t node_id, uint8_t len, uint8_t max_delta) {
  return {e2e_data_id(system_cob_id(base, node_id)), len, max_delta};
}

}  // namespace

// --- Scaling ------------------------------------------------------------------------------------
Scaled<int32_t> position_to_raw(double position_rad) {
  return round_symmetric<int32_t>(position_rad * 1e7, kI32Max);
}
Scaled<int32_t> velocity_to_raw(double velocity_rad_s) {
  return round_symmetric<int32_t>(velocity_rad_s * 1e6, kI32Max);
}
Scaled<int16_t> acceleration_to_raw(double acceleration_rad_s2) {
  return round_symmetric<int16_t>(acceleration_rad_s2 * 1e3, kI16Max);
}
Scaled<int16_t> following_error_to_raw(double error_rad) {
  return round_symmetric<int16_t>(error_rad * 1e6, kI16Max);
}
Scaled<int16_t> torque_offset_to_raw(double torque_Nm, uint32_t lsb_uNm) {
  if (!torque_lsb_valid(lsb_uNm)) return {0, ScaleStatus::kNotANumber};
  return round_symmetric<int16_t>(torque_Nm * 1e6 / static_cast<double>(lsb_uNm), kI16Max);
}
double position_from_raw(int32_t raw) {
  return static_cast<double>(raw) * 1e-7;
}
double velocity_from_raw(int32_t raw) {
  return static_cast<double>(raw) * 1e-6;
}
double acceleration_from_raw(int16_t raw) {
  return static_cast<double>(raw) * 1e-3;
}
double following_error_from_raw(int16_t raw) {
  return static_cast<double>(raw) * 1e-6;
}
double torque_offset_from_raw(int16_t raw, uint32_t lsb_uNm) {
  if (!torque_lsb_valid(lsb_uNm)) return 0.0;
  return static_cast<double>(raw) * static_cast<double>(lsb_uNm) * 1e-6;
}

// --- Encoders -----------------------------------------------------------------------------------
CodecStatus encode_command(uint8_t node_id, const Command& c, E2ESender& s, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (c.setpoint_id > 15u || !mode_ok(c.mode) || c.start_sync > 240u) {
    return CodecStatus::kInvalidField;
  }
  Frame f = blank(kCobCommand, node_id, kCommandLen);
  f.data[1] = static_cast<uint8_t>(c.setpoint_id << 4);
  bytes::put_u16(f.data, 2, c.controlword);
  f.data[4] = bytes::from_i8(c.mode);
  f.data[5] = c.start_sync;
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_setpoint(uint8_t node_id, const Setpoint& p, E2ESender& s, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (p.setpoint_id > 15u || p.target_position == INT32_MIN) return CodecStatus::kInvalidField;
  Frame f = blank(kCobSetpoint, node_id, kSetpointLen);
  f.data[1] = static_cast<uint8_t>(p.setpoint_id << 4);
  bytes::put_u32(f.data, 2, bytes::from_i32(p.target_position));
  bytes::put_u16(f.data, 6, p.duration_ms);
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_knot_position(uint8_t node_id, const KnotPosition& k, E2ESender& s,
                                 Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (k.tag_low > 15u || k.position == INT32_MIN || k.torque_offset == INT16_MIN) {
    return CodecStatus::kInvalidField;
  }
  Frame f = blank(kCobKnotPosition, node_id, kKnotLen);
  f.data[1] = static_cast<uint8_t>(k.tag_low << 4);
  bytes::put_u32(f.data, 2, bytes::from_i32(k.position));
  bytes::put_u16(f.data, 6, bytes::from_i16(k.torque_offset));
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_knot_velocity(uint8_t node_id, const KnotVelocity& k, E2ESender& s,
                                 Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (k.tag_high > 15u || k.velocity == INT32_MIN || k.acceleration == INT16_MIN) {
    return CodecStatus::kInvalidField;
  }
  Frame f = blank(kCobKnotVelocity, node_id, kKnotLen);
  f.data[1] = static_cast<uint8_t>(k.tag_high << 4);
  bytes::put_u32(f.data, 2, bytes::from_i32(k.velocity));
  bytes::put_u16(f.data, 6, bytes::from_i16(k.acceleration));
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_status(uint8_t node_id, const Status& st, E2ESender& s, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (st.gap_counter > 15u || st.following_error == INT16_MIN ||
      (st.error_register & 0x40u) != 0) {
    return CodecStatus::kInvalidField;
  }
  Frame f = blank(kCobStatus, node_id, kStatusLen);
  f.data[1] = static_cast<uint8_t>(st.gap_counter << 4);
  bytes::put_u16(f.data, 2, st.statusword);
  f.data[4] = bytes::from_i8(st.mode_display);
  bytes::put_u16(f.data, 5, bytes::from_i16(st.following_error));
  f.data[7] = st.error_register;
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

CodecStatus encode_position(uint8_t node_id, const PositionReport& r, E2ESender& s, Frame& out) {
  if (!is_valid_node_id(node_id)) return CodecStatus::kInvalidNodeId;
  if (r.accepted_setpoint_id > 15u) return CodecStatus::kInvalidField;
  Frame f = blank(kCobPosition, node_id, kPositionLen);
  f.data[1] = static_cast<uint8_t>(r.accepted_setpoint_id << 4);
  bytes::put_u32(f.data, 2, bytes::from_i32(r.position_actual));
  bytes::put_u16(f.data, 6, r.error_code);
  e2e_protect(s, f);
  out = f;
  return CodecStatus::kOk;
}

// --- Unpack -------------------------------------------------------------------------------------
CodecStatus unpack_command(uint8_t node_id, const Frame& f, Command& out) {
  const CodecStatus c = check_frame(node_id, kCobCommand, kCommandLen, f);
  if (c != CodecStatus::kOk) return c;
  Command v;
  v.setpoint_id = nibble(f);
  v.controlword = bytes::get_u16(f.data, 2);
  v.mode = bytes::to_i8(f.data[4]);
  v.start_sync = f.data[5];
  if (!mode_ok(v.mode) || v.start_sync > 240u) return CodecStatus::kInvalidField;
  out = v;
  return CodecStatus::kOk;
}

CodecStatus unpack_setpoint(uint8_t node_id, const Frame& f, Setpoint& out) {
  const CodecStatus c = check_frame(node_id, kCobSetpoint, kSetpointLen, f);
  if (c != CodecStatus::kOk) return c;
  Setpoint v;
  v.setpoint_id = nibble(f);
  v.target_position = bytes::to_i32(bytes::get_u32(f.data, 2));
  v.duration_ms = bytes::get_u16(f.data, 6);
  if (v.target_position == INT32_MIN) return CodecStatus::kInvalidField;
  out = v;
  return CodecStatus::kOk;
}

CodecStatus unpack_knot_position(uint8_t node_id, const Frame& f, KnotPosition& out) {
  const CodecStatus c = check_frame(node_id, kCobKnotPosition, kKnotLen, f);
  if (c != CodecStatus::kOk) return c;
  KnotPosition v;
  v.tag_low = nibble(f);
  v.position = bytes::to_i32(bytes::get_u32(f.data, 2));
  v.torque_offset = bytes::to_i16(bytes::get_u16(f.data, 6));
  if (v.position == INT32_MIN || v.torque_offset == INT16_MIN) return CodecStatus::kInvalidField;
  out = v;
  return CodecStatus::kOk;
}

CodecStatus unpack_knot_velocity(uint8_t node_id, const Frame& f, KnotVelocity& out) {
  const CodecStatus c = check_frame(node_id, kCobKnotVelocity, kKnotLen, f);
  if (c != CodecStatus::kOk) return c;
  KnotVelocity v;
  v.tag_high = nibble(f);
  v.velocity = bytes::to_i32(bytes::get_u32(f.data, 2));
  v.acceleration = bytes::to_i16(bytes::get_u16(f.data, 6));
  if (v.velocity == INT32_MIN || v.acceleration == INT16_MIN) return CodecStatus::kInvalidField;
  out = v;
  return CodecStatus::kOk;
}

CodecStatus unpack_status(uint8_t node_id, const Frame& f, Status& out) {
  const CodecStatus c = check_frame(node_id, kCobStatus, kStatusLen, f);
  if (c != CodecStatus::kOk) return c;
  Status v;
  v.gap_counter = nibble(f);
  v.statusword = bytes::get_u16(f.data, 2);
  v.mode_display = bytes::to_i8(f.data[4]);
  v.following_error = bytes::to_i16(bytes::get_u16(f.data, 5));
  v.error_register = f.data[7];
  if (v.following_error == INT16_MIN || (v.error_register & 0x40u) != 0) {
    return CodecStatus::kInvalidField;
  }
  out = v;
  return CodecStatus::kOk;
}

CodecStatus unpack_position(uint8_t node_id, const Frame& f, PositionReport& out) {
  const CodecStatus c = check_frame(node_id, kCobPosition, kPositionLen, f);
  if (c != CodecStatus::kOk) return c;
  PositionReport v;
  v.accepted_setpoint_id = nibble(f);
  v.position_actual = bytes::to_i32(bytes::get_u32(f.data, 2));
  v.error_code = bytes::get_u16(f.data, 6);
  out = v;
  return CodecStatus::kOk;
}

// --- Checkers and receive -----------------------------------------------------------------------
E2ECheckerConfig command_checker_config(uint8_t node_id) {
  return checker(kCobCommand, node_id, kCommandLen, 14);
}
E2ECheckerConfig setpoint_checker_config(uint8_t node_id) {
  return checker(kCobSetpoint, node_id, kSetpointLen, 14);
}
E2ECheckerConfig knot_position_checker_config(uint8_t node_id) {
  return checker(kCobKnotPosition, node_id, kKnotLen, 14);
}
E2ECheckerConfig knot_velocity_checker_config(uint8_t node_id) {
  return checker(kCobKnotVelocity, node_id, kKnotLen, 14);
}
E2ECheckerConfig status_checker_config(uint8_t node_id, uint8_t max_delta) {
  return checker(kCobStatus, node_id, kStatusLen, max_delta);
}
E2ECheckerConfig position_checker_config(uint8_t node_id) {
  return checker(kCobPosition, node_id, kPositionLen, 14);
}

ReceiveResult receive_command(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                              const Frame& f, Command& out) {
  return receive(node_id, kCobCommand, cfg, st, f, out, unpack_command);
}
ReceiveResult receive_setpoint(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, Setpoint& out) {
  return receive(node_id, kCobSetpoint, cfg, st, f, out, unpack_setpoint);
}
ReceiveResult receive_knot_position(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, KnotPosition& out) {
  return receive(node_id, kCobKnotPosition, cfg, st, f, out, unpack_knot_position);
}
ReceiveResult receive_knot_velocity(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, KnotVelocity& out) {
  return receive(node_id, kCobKnotVelocity, cfg, st, f, out, unpack_knot_velocity);
}
ReceiveResult receive_status(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                             const Frame& f, Status& out) {
  return receive(node_id, kCobStatus, cfg, st, f, out, unpack_status);
}
ReceiveResult receive_position(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, PositionReport& out) {
  return receive(node_id, kCobPosition, cfg, st, f, out, unpack_position);
}

// --- SYNC time base -----------------------------------------------------------------------------
uint8_t sync_forward(uint8_t from, uint8_t to, uint8_t overflow) {
  if (overflow < 1u || from < 1u || to < 1u || from > overflow || to > overflow) return overflow;
  return static_cast<uint8_t>((to + overflow - from) % overflow);
}

uint8_t sync_add(uint8_t c, uint32_t n, uint8_t overflow) {
  if (overflow < 1u) return c;
  const uint32_t zero_based = (c >= 1u ? c - 1u : 0u) + n % overflow;
  return static_cast<uint8_t>(zero_based % overflow + 1u);
}

StartResult start_rule(uint8_t now, uint8_t start, uint8_t overflow) {
  if (overflow < 2u || now < 1u || now > overflow) return {StartDecision::kInvalid, 0};
  if (start == 0u) return {StartDecision::kAccepted, 0};
  if (start > overflow) return {StartDecision::kInvalid, 0};
  const uint8_t d = sync_forward(now, start, overflow);
  if (2u * d < overflow) return {StartDecision::kAccepted, d};
  return {StartDecision::kLate, 0};
}

// --- Slots --------------------------------------------------------------------------------------
bool own_slot(uint8_t sync_counter, uint8_t slot_period, uint8_t start_value) {
  if (slot_period < 1u) return false;
  const int d = static_cast<int>(sync_counter) - static_cast<int>(start_value);
  const int s = static_cast<int>(slot_period);
  return ((d % s) + s) % s == 0;
}

SlotFrame second_slot_frame(const SlotPending& p) {
  if (p.emcy) return SlotFrame::kEmcy;
  if (p.sdo_response) return SlotFrame::kSdoResponse;
  if (p.heartbeat) return SlotFrame::kHeartbeat;
  return SlotFrame::kPositionReport;
}

uint8_t knot_frame_offset(uint8_t rank, bool part_b, uint8_t joints, uint8_t period) {
  if (joints == 0u || period == 0u || rank >= joints) return 0;
  const uint32_t f = 2u * rank + (part_b ? 1u : 0u);
  return static_cast<uint8_t>((f * period) / (2u * joints));
}

uint8_t knot_send_counter(uint8_t tag, uint8_t rank, bool part_b, uint8_t joints, uint8_t period,
                          uint8_t overflow) {
  if (overflow < 1u) return tag;
  const uint32_t back = 2u * period - knot_frame_offset(rank, part_b, joints, period);
  return sync_add(tag, overflow - back % overflow, overflow);
}

}  // namespace dservo::protocol::system
