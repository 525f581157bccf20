#include "dservo/joint/motion_supervisor.hpp"

#include "dservo/protocol/arith.hpp"

namespace dservo::joint {

namespace {

uint32_t cycles_of(double time_s, double period_s) {
  const double n = time_s / period_s;
  auto c = static_cast<uint32_t>(n);
  if (static_cast<double>(c) < n - 1e-9) ++c;  // ceil, robust to 0.02 / 0.001 = 19.999...
  return c < 1 ? 1 : c;
}

double magnitude(double x) {
  return x < 0 ? -x : x;
}

}  // namespace

MotionSupervisorConfig MotionSupervisorConfig::from(const JointConfig& c, const Encoder& e) {
  MotionSupervisorConfig m;
  const SupervisionConfig& v = c.supervision;
  const double T = c.servo.period_s;
  const double count_rad = magnitude(e.rad_per_count / e.k_r);  // one count, joint side
  m.window_rad = v.following_error_window_rad;
  m.following_error_cycles = cycles_of(v.following_error_time_s, T);
  m.saturation_cycles = cycles_of(v.saturation_time_s, T);
  m.step_limit_per_cycle_rad = v.position_step_factor * c.limits.qdot_max_rad_s * T;
  m.step_slack_rad = 2 * count_rad;
  m.frozen_cycles = v.frozen_cycles;
  m.frozen_reference_rad = static_cast<double>(v.frozen_reference_counts) * count_rad;
  m.frozen_velocity_rad = static_cast<double>(v.frozen_velocity_counts) * count_rad;
  m.period_s = T;
  m.encoder = e;
  return m;
}

double MotionSupervisor::step_allowed_rad(uint32_t cycles) const {
  return cfg_.step_limit_per_cycle_rad * static_cast<double>(cycles) + cfg_.step_slack_rad;
}

Verdict MotionSupervisor::check_feedback(const MotionSample& s) {
  // The feedback a restart was seeded with, judged again in its own cycle: nothing new.
  if (have_last_ && s.cycle == last_cycle_ && s.position_counts == last_counts_) return {};
  const double q = cfg_.encoder.joint_rad(s.position_counts);

  // Feedback jump, against the previous valid feedback of this run.
  if (have_last_) {
    const uint32_t n = s.cycle - last_cycle_;  // >= 1 (lost frames in between allowed)
    const double step = magnitude(q - cfg_.encoder.joint_rad(last_counts_));
    const double allowed = step_allowed_rad(n < 1 ? 1 : n);
    if (step / allowed > peaks_.step_ratio) peaks_.step_ratio = step / allowed;
    if (step > allowed) {
      have_last_ = false;
      return Verdict{FaultKind::kFeedbackJump, 0};
    }
  }

  // Frozen: the count unchanged while the reference or the drive's velocity says it moved.
  const bool moved = !have_last_ || s.position_counts != last_counts_;
  const double dt = have_last_ ? static_cast<double>(s.cycle - last_cycle_) * cfg_.period_s : 0.0;
  if (moved) {
    still_run_ = 0;
    still_q_d_rad_ = s.q_d_rad;
    still_travel_rad_ = 0;
  } else {
    still_run_ = proto::sat_add(still_run_, 1u);
    still_travel_rad_ += s.qdot_rad_s * dt;
  }
  have_last_ = true;
  last_counts_ = s.position_counts;
  last_cycle_ = s.cycle;
  // still_run_ counts the repeats: frozen_cycles equal readings are frozen_cycles - 1 repeats.
  if (still_run_ + 1 >= cfg_.frozen_cycles) {
    const double ref = magnitude(s.q_d_rad - still_q_d_rad_);
    const double vel = magnitude(still_travel_rad_);
    if (still_run_ + 1 > peaks_.frozen_cycles) peaks_.frozen_cycles = still_run_ + 1;
    if (ref > peaks_.frozen_reference_rad) peaks_.frozen_reference_rad = ref;
    if (vel > peaks_.frozen_velocity_rad) peaks_.frozen_velocity_rad = vel;
    if (ref > cfg_.frozen_reference_rad || vel > cfg_.frozen_velocity_rad) {
      still_run_ = 0;
      return Verdict{FaultKind::kFeedbackFrozen, 0};
    }
  }

  return {};
}

Verdict MotionSupervisor::check_tracking(const MotionSample& s) {
  const double q = cfg_.encoder.joint_rad(s.position_counts);
  // Following error.
  const double e = magnitude(s.q_d_rad - q);
  if (e > peaks_.following_error_rad) peaks_.following_error_rad = e;
  fe_run_ = e > cfg_.window_rad ? proto::sat_add(fe_run_, 1u) : 0;
  if (fe_run_ >= cfg_.following_error_cycles) {
    fe_run_ = 0;
    return Verdict{FaultKind::kFollowingError, 0};
  }

  // Saturation.
  sat_run_ = s.command_clipped || s.drive_limit ? proto::sat_add(sat_run_, 1u) : 0;
  if (sat_run_ > peaks_.saturated_cycles) peaks_.saturated_cycles = sat_run_;
  if (sat_run_ >= cfg_.saturation_cycles) {
    sat_run_ = 0;
    return Verdict{FaultKind::kSaturation, s.drive_limit ? uint16_t{1} : uint16_t{0}};
  }
  return {};
}

}  // namespace dservo::joint
