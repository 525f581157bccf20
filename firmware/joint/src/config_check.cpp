#include "dservo/joint/config.hpp"

#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/object_dictionary.hpp"

namespace dservo::joint {

namespace {

constexpr bool finite(double x) {
  return x == x && x - x == 0.0;
}

bool in_range(double x, double lo, double hi) {
  return finite(x) && x >= lo && x <= hi;
}

}  // namespace

ConfigCheck check_config(const JointConfig& c) {
  auto bad = [](ConfigStatus s, const char* f) { return ConfigCheck{s, f}; };
  if (c.joint < 1 || c.joint > proto::kMaxJoints) return bad(ConfigStatus::kBadNodeId, "joint");
  if (!proto::is_valid_node_id(c.controller_node_id)) {
    return bad(ConfigStatus::kBadNodeId, "controller_node_id");
  }
  if (!proto::is_valid_node_id(c.drive_node_id) || c.drive_node_id == c.controller_node_id) {
    return bad(ConfigStatus::kBadNodeId, "drive_node_id");
  }
  // Signed: a negative ratio is a gear that turns the motor against the joint (PUMA 560
  // joints 1 and 3); the loops close on the motor side either way.
  if (!in_range(c.k_r < 0 ? -c.k_r : c.k_r, 1e-3, 1e4)) return bad(ConfigStatus::kBadValue, "k_r");
  if (c.encoder_cpr < 4 || c.encoder_cpr > (1u << 30)) {
    return bad(ConfigStatus::kBadEncoder, "encoder_cpr");
  }
  if (!proto::voltage_lsb_valid(c.voltage_lsb_uV)) {
    return bad(ConfigStatus::kBadVoltageLsb, "voltage_lsb_uV");
  }
  // The voltage limit must be representable on the bus at this resolution.
  const double bus_max_V = 32767.0 * static_cast<double>(c.voltage_lsb_uV) * 1e-6;
  if (!in_range(c.servo.v_max_V, 1e-6, bus_max_V)) return bad(ConfigStatus::kBadLimit, "v_max_V");
  if (!in_range(c.hold_voltage_V, -c.servo.v_max_V, c.servo.v_max_V)) {
    return bad(ConfigStatus::kBadValue, "hold_voltage_V");
  }
  if (!in_range(c.servo.period_s, 1e-5, 0.1)) return bad(ConfigStatus::kBadValue, "period_s");
  const Limits& l = c.limits;
  if (!finite(l.q_min_rad) || !finite(l.q_max_rad) || !(l.q_min_rad < l.q_max_rad)) {
    return bad(ConfigStatus::kBadLimit, "position");
  }
  if (!in_range(l.qdot_max_rad_s, 1e-6, 1e4)) return bad(ConfigStatus::kBadLimit, "velocity");
  const TrajectorySpec& t = c.trajectory;
  if (!in_range(t.q0_rad, l.q_min_rad, l.q_max_rad) ||
      !in_range(t.q1_rad, l.q_min_rad, l.q_max_rad)) {
    return bad(ConfigStatus::kBadTrajectory, "trajectory.q");
  }
  if (!in_range(t.t0_s, 0, 1e6)) return bad(ConfigStatus::kBadTrajectory, "trajectory.start_s");
  if (c.feedback_max_delta < 1 || c.feedback_max_delta > 14) {
    return bad(ConfigStatus::kBadValue, "feedback_max_delta");
  }
  if (c.feedback_missing_cycles < 1 || c.feedback_missing_cycles > 100000) {
    return bad(ConfigStatus::kBadTimeout, "feedback_missing_cycles");
  }
  if (c.supervision.feedback_window_cycles < 2 ||
      c.supervision.feedback_window_cycles > kMaxFeedbackWindowCycles) {
    return bad(ConfigStatus::kBadValue, "supervision.feedback_window.cycles");
  }
  if (c.supervision.feedback_window_bad_max >= c.supervision.feedback_window_cycles) {
    return bad(ConfigStatus::kBadValue, "supervision.feedback_window.bad_max");
  }
  const uint32_t timeouts[] = {c.drive_boot_timeout_cycles, c.sdo_timeout_cycles,
                               c.start_timeout_cycles, c.enable_timeout_cycles};
  for (uint32_t x : timeouts) {
    if (x < 1 || x > 10000000) return bad(ConfigStatus::kBadTimeout, "startup timeout");
  }
  if (c.drive_heartbeat_timeout_ms > 60000) {
    return bad(ConfigStatus::kBadTimeout, "drive_heartbeat_timeout_ms");
  }
  const SupervisionConfig& v = c.supervision;
  if (!in_range(v.following_error_window_rad, 1e-6, 1e3)) {
    return bad(ConfigStatus::kBadSupervision, "following_error_window_rad");
  }
  if (!in_range(v.following_error_time_s, 0, 60)) {
    return bad(ConfigStatus::kBadSupervision, "following_error_time_s");
  }
  if (!in_range(v.saturation_time_s, 0, 60)) {
    return bad(ConfigStatus::kBadSupervision, "saturation_time_s");
  }
  if (!in_range(v.position_step_factor, 1, 1000)) {
    return bad(ConfigStatus::kBadSupervision, "position_step_factor");
  }
  if (v.frozen_cycles < 2 || v.frozen_cycles > 1000000) {
    return bad(ConfigStatus::kBadSupervision, "frozen_cycles");
  }
  if (v.frozen_reference_counts < 1 || v.frozen_velocity_counts < 1) {
    return bad(ConfigStatus::kBadSupervision, "frozen_counts");
  }
  if (v.sync_lost_periods < 2 || v.sync_lost_periods > 1000000) {
    return bad(ConfigStatus::kBadSupervision, "sync_lost_periods");
  }
  const StopConfig& s = c.stop;
  if (!in_range(s.deceleration_rad_s2, 1e-3, 1e5)) return bad(ConfigStatus::kBadValue, "stop.deceleration");
  if (!in_range(s.jerk_rad_s3, 1e-3, 1e7)) return bad(ConfigStatus::kBadValue, "stop.jerk");
  if (!in_range(s.timeout_s, 1e-3, 600)) return bad(ConfigStatus::kBadTimeout, "stop.timeout_s");
  if (!in_range(s.rest_velocity_rad_s, 0, 1e3)) return bad(ConfigStatus::kBadValue, "stop.rest_velocity");
  if (s.rest_cycles < 1 || s.rest_cycles > 100000) return bad(ConfigStatus::kBadValue, "stop.rest_cycles");
  for (std::size_t i = 0; i < c.reactions.size(); ++i) {
    const FaultKind k = static_cast<FaultKind>(i);
    if (c.reactions[i] == FaultReaction::kSs1 && !ss1_allowed(k)) {
      return bad(ConfigStatus::kBadReaction, to_string(k));
    }
    if (c.reactions[i] != FaultReaction::kSs1 && c.reactions[i] != FaultReaction::kSto) {
      return bad(ConfigStatus::kBadReaction, to_string(k));
    }
  }
  if (c.disturbance_count > 0 && c.disturbance_Nm == nullptr) {
    return bad(ConfigStatus::kBadValue, "disturbance");
  }
  for (std::size_t i = 0; i < c.disturbance_count; ++i) {
    if (!in_range(c.disturbance_Nm[i], -1e4, 1e4))
      return bad(ConfigStatus::kBadValue, "disturbance");
  }
  return {};
}

std::array<SdoWrite, kSdoWrites> startup_writes(const JointConfig& c) {
  const double lsb_V = static_cast<double>(c.voltage_lsb_uV) * 1e-6;
  double lim = c.servo.v_max_V / lsb_V;
  uint32_t lim_raw = static_cast<uint32_t>(lim);
  if (static_cast<double>(lim_raw) < lim) ++lim_raw;  // round up
  if (lim_raw > 32767u) lim_raw = 32767u;
  return {{
      {proto::od::index::kModesOfOperation, 0, 1,
       proto::bytes::from_i8(proto::kModeCyclicSyncVoltage)},
      {proto::od::index::kTargetVoltageResolution, 0, 4, c.voltage_lsb_uV},
      {proto::od::index::kVoltageLimit, 0, 2, lim_raw},
      {proto::od::index::kProducerHeartbeatTime, 0, 2, c.drive_heartbeat_period_ms},
      {proto::od::index::kConsumerHeartbeatTime, 1, 4,
       proto::nmt::consumer_entry(c.controller_node_id, c.drive_consumer_time_ms)},
  }};
}

}  // namespace dservo::joint
