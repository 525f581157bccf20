#include "dservo/joint/control_step.hpp"

#include "dservo/protocol/arith.hpp"

namespace dservo::joint {

template <class S>
ConfigCheck ControlStep<S>::init(const JointConfig& c, const Encoder& e) {
  auto sc = control::make_servo_config<S>(c.design, c.servo);
  if (!sc.ok()) return ConfigCheck{ConfigStatus::kBadServo, sc.field};
  const TrajectorySpec& t = c.trajectory;
  const R q0 = static_cast<R>(t.q0_rad), q1 = static_cast<R>(t.q1_rad);
  const R t0 = static_cast<R>(t.t0_s), T = static_cast<R>(t.duration_s);
  trajectory::Status ts = t.kind == TrajectoryKind::kQuintic
                              ? trajectory::Quintic<R>::make(q0, q1, t0, T, quintic_)
                              : trajectory::Trapezoid<R>::make(
                                    q0, q1, t0, T, static_cast<R>(t.cruise_rad_s), trapezoid_);
  if (ts != trajectory::Status::kOk) {
    return ConfigCheck{ConfigStatus::kBadTrajectory, ts == trajectory::Status::kCruiseOutOfRange
                                                         ? "trajectory.cruise_rad_s"
                                                         : "trajectory.duration_s"};
  }
  cfg_ = c;
  enc_ = e;
  servo_cfg_ = sc.config;
  return {};
}

template <class S>
void ControlStep<S>::start(uint32_t cycle, int32_t position_counts) {
  control::servo_reset(servo_cfg_, servo_,
                       control::from_real<typename S::angle>(enc_.motor_rad(position_counts)),
                       control::from_real<typename S::volt>(cfg_.hold_voltage_V));
  run_start_cycle_ = cycle;
}

template <class S>
bool ControlStep<S>::apply(uint32_t cycle, const protocol::Feedback* fresh, DriveCommand& cmd) {
  using control::from_real;
  const uint32_t k = trajectory_cycle(cycle);
  const R tr = static_cast<R>(time_s(cycle));
  const trajectory::Sample<R> s =
      cfg_.trajectory.kind == TrajectoryKind::kQuintic ? quintic_.at(tr) : trapezoid_.at(tr);
  const double kr = cfg_.k_r;
  q_d_rad_ = static_cast<double>(s.q);
  if (fresh == nullptr) return true;
  const double theta = enc_.motor_rad(fresh->position_counts);
  control::ServoInput<S> in;
  in.ref.theta_d_rad = from_real<typename S::angle>(kr * static_cast<double>(s.q));
  in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(kr * static_cast<double>(s.qd));
  in.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(kr * static_cast<double>(s.qdd));
  in.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(kr * static_cast<double>(s.qddd));
  in.theta_rad = from_real<typename S::angle>(theta);
  in.theta_dot_rad_s = from_real<typename S::rate>(enc_.motor_rad_s(fresh->velocity_raw));
  if (cfg_.disturbance_count > 0) {
    const std::size_t i = k < cfg_.disturbance_count ? k : cfg_.disturbance_count - 1;
    in.d_hat_Nm = from_real<typename S::torque>(cfg_.disturbance_Nm[i]);
  }
  const control::ServoOutput<S> o = control::servo_apply(servo_cfg_, servo_, in);
  if (!o.valid) return false;
  const double v = control::to_real(o.v_c_V);
  const protocol::Scaled<int16_t> raw =
      protocol::voltage_to_raw(static_cast<float>(v), cfg_.voltage_lsb_uV);
  if (raw.status == protocol::ScaleStatus::kNotANumber) return false;
  cmd.setpoint_raw = raw.raw;
  cmd.v_c_V = static_cast<double>(protocol::voltage_from_raw(raw.raw, cfg_.voltage_lsb_uV));
  cmd.saturated = o.saturated;
  e_rad_ = q_d_rad_ - theta / kr;
  ran_ = true;
  running_cycles_ = protocol::sat_add(running_cycles_, 1);
  return true;
}

template class ControlStep<control::FloatScalars<double>>;
template class ControlStep<control::FloatScalars<float>>;
template class ControlStep<control::FixedScalars>;

}  // namespace dservo::joint
