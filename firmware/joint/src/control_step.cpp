#include "dservo/joint/control_step.hpp"

#include "dservo/protocol/arith.hpp"

namespace dservo::joint {

template <class S>
ConfigCheck ControlStep<S>::init(const JointConfig& c, const Encoder& e) {
  auto sc = control::make_servo_config<S>(c.design, c.servo);
  if (!sc.ok()) return ConfigCheck{ConfigStatus::kBadServo, sc.field};
  const trajectory::Status ts = source_.init(c.trajectory);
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
void ControlStep<S>::start(uint32_t cycle, int32_t position_counts, bool hold) {
  control::servo_reset(servo_cfg_, servo_,
                       control::from_real<typename S::angle>(enc_.motor_rad(position_counts)),
                       control::from_real<typename S::volt>(cfg_.hold_voltage_V));
  run_start_cycle_ = cycle;
  transfer_pending_ = false;
  streamed_ = false;
  source_.clear_offset();
  if (hold) {
    source_.hold(static_cast<R>(enc_.joint_rad(position_counts)));
  } else {
    source_.follow_trajectory();
  }
}

template <class S>
bool ControlStep<S>::begin_stop(uint32_t cycle, const protocol::Feedback& fb,
                                const trajectory::StopLimits<R>& limits) {
  const R t = static_cast<R>(time_s(cycle));
  const trajectory::Sample<R> now = source_.at(t);
  trajectory::Sample<R> from;
  from.q = static_cast<R>(enc_.joint_rad(fb.position_counts));
  from.qd = static_cast<R>(enc_.joint_rad_s(fb.velocity_raw));
  // The acceleration the loop is being asked for now, within the stop's own bound.
  from.qdd = now.qdd > limits.d_max ? limits.d_max : (now.qdd < -limits.d_max ? -limits.d_max : now.qdd);
  const MotionSource<R> before = source_;
  if (source_.stop(from, t, limits) != trajectory::Status::kOk) return false;
  replaced_ = before;
  transfer_pending_ = true;
  return true;
}

template <class S>
trajectory::Status ControlStep<S>::begin_move_quintic(uint32_t cycle, R q1_rad, R duration_s) {
  const R t = static_cast<R>(time_s(cycle));
  return source_.move_quintic(source_.at(t), t, q1_rad, duration_s);
}

template <class S>
trajectory::Status ControlStep<S>::begin_move_trapezoid(uint32_t cycle, R q1_rad,
                                                        const trajectory::ProfileLimits<R>& lim) {
  const R t = static_cast<R>(time_s(cycle));
  return source_.move_trapezoid(source_.at(t), t, q1_rad, lim);
}

template <class S>
trajectory::Status ControlStep<S>::stream_to(uint32_t cycle, uint32_t b_cycle,
                                             const trajectory::Sample<R>& b, R tau_b_Nm) {
  const R t = static_cast<R>(time_s(cycle));
  return stream_segment(cycle, source_.at(t), source_.torque_offset_Nm(t), b_cycle, b, tau_b_Nm);
}

template <class S>
trajectory::Status ControlStep<S>::stream_segment(uint32_t a_cycle, const trajectory::Sample<R>& a,
                                                  R tau_a_Nm, uint32_t b_cycle,
                                                  const trajectory::Sample<R>& b, R tau_b_Nm) {
  const trajectory::Status st =
      source_.stream_segment(static_cast<R>(time_s(a_cycle)), a, tau_a_Nm,
                             static_cast<R>(time_s(b_cycle)), b, tau_b_Nm);
  if (st == trajectory::Status::kOk) streamed_ = true;
  return st;
}

template <class S>
trajectory::Status ControlStep<S>::begin_commanded_stop(uint32_t cycle,
                                                        const trajectory::StopLimits<R>& limits) {
  const R t = static_cast<R>(time_s(cycle));
  return source_.stop(source_.at(t), t, limits);
}

template <class S>
double ControlStep<S>::d_hat_motor_Nm(const MotionSource<R>& src, uint32_t k, R t_s) const {
  if (streamed_) return static_cast<double>(src.torque_offset_Nm(t_s)) / cfg_.k_r;
  if (cfg_.disturbance_count == 0) return 0.0;
  const std::size_t i = k < cfg_.disturbance_count ? k : cfg_.disturbance_count - 1;
  return cfg_.disturbance_Nm[i];
}

template <class S>
control::ServoInput<S> ControlStep<S>::input(const trajectory::Sample<R>& s,
                                             const protocol::Feedback& fb,
                                             double d_hat_motor) const {
  using control::from_real;
  const double kr = cfg_.k_r;
  control::ServoInput<S> in;
  in.ref.theta_d_rad = from_real<typename S::angle>(kr * static_cast<double>(s.q));
  in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(kr * static_cast<double>(s.qd));
  in.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(kr * static_cast<double>(s.qdd));
  in.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(kr * static_cast<double>(s.qddd));
  in.theta_rad = from_real<typename S::angle>(enc_.motor_rad(fb.position_counts));
  in.theta_dot_rad_s = from_real<typename S::rate>(enc_.motor_rad_s(fb.velocity_raw));
  in.d_hat_Nm = from_real<typename S::torque>(d_hat_motor);
  return in;
}

template <class S>
double ControlStep<S>::trial_V(const trajectory::Sample<R>& s, const protocol::Feedback& fb,
                               double d_hat) const {
  control::ServoState<S> st = servo_;
  const control::ServoOutput<S> o = control::servo_apply(servo_cfg_, st, input(s, fb, d_hat));
  return o.valid ? control::to_real(o.v_c_V) : 0.0;
}

template <class S>
void ControlStep<S>::shift_integral(double dv_V) {
  using A = typename S::volt_acc;
  const A d = control::convert<A>(control::from_real<typename S::volt>(dv_V));
  switch (servo_cfg_.scheme) {
    case control::Scheme::kPosition:
      servo_.s1.pi.integral = servo_.s1.pi.integral + d;
      break;
    case control::Scheme::kPositionVelocity:
      servo_.s2.pi.integral = servo_.s2.pi.integral + d;
      break;
    case control::Scheme::kPositionVelocityAcceleration:
      servo_.s3.pi.integral = servo_.s3.pi.integral + d;
      break;
  }
}

template <class S>
bool ControlStep<S>::apply(uint32_t cycle, const protocol::Feedback* fresh, DriveCommand& cmd) {
  const uint32_t k = trajectory_cycle(cycle);
  const R tr = static_cast<R>(time_s(cycle));
  const trajectory::Sample<R> s = source_.at(tr);
  const double kr = cfg_.k_r;
  q_d_rad_ = static_cast<double>(s.q);
  if (fresh == nullptr) return true;
  const double theta = enc_.motor_rad(fresh->position_counts);
  if (transfer_pending_) {
    // Bumpless: what the replaced reference would command now, less what the new one would.
    transfer_V_ = trial_V(replaced_.at(tr), *fresh, d_hat_motor_Nm(replaced_, k, tr)) -
                  trial_V(s, *fresh, d_hat_motor_Nm(source_, k, tr));
    shift_integral(transfer_V_);
    transfer_pending_ = false;
  }
  const control::ServoOutput<S> o =
      control::servo_apply(servo_cfg_, servo_, input(s, *fresh, d_hat_motor_Nm(source_, k, tr)));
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
