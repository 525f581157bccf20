// One joint's control step while the loop is closed: the motion source (motion_source.hpp: the
// trajectory, a stop ramp or a hold) sampled at this cycle's time, the paper's scheme
// (control::servo_apply) closed on the motor encoder with the linear and the disturbance
// feedforward, and the output quantised to the bus (RPDO1 setpoint in the drive's voltage
// LSB). Config / State / apply over the scalar set S of the control law (float, double, fixed
// point). No I/O, no heap.
//
// Switching the source while the loop is closed is bumpless: the controlled stop starts from
// the measured state (q, q' of the feedback; q'' of the reference it replaces, since the
// feedback carries no acceleration), and in its first cycle the inmost PI's integrator takes
// the difference between the command the old reference would have given and the new one's, so
// that v_c goes on without a step; the loop then pulls the joint onto the ramp with its own
// dynamics.
#pragma once

#include <cstdint>

#include "dservo/control/servo.hpp"
#include "dservo/joint/command.hpp"
#include "dservo/joint/config.hpp"
#include "dservo/joint/encoder.hpp"
#include "dservo/joint/motion_source.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace dservo::joint {

template <class S>
class ControlStep {
 public:
  using R = typename S::real;  // trajectory precision (double on Linux boards, float on MCUs)

  // Builds the servo configuration and the trajectory; on failure says which field.
  ConfigCheck init(const JointConfig& c, const Encoder& e);

  // Bumpless start in cycle `cycle`: the filter at the measured position, the integrator at
  // the hold voltage, trajectory time 0 now (unless the trajectory runs on bus time). With
  // `hold`, the source holds the measured position instead of following the trajectory.
  void start(uint32_t cycle, int32_t position_counts, bool hold = false);
  // The controlled stop from the measured state `fb` in cycle `cycle` (see the file comment);
  // the first apply() with fresh feedback makes the bumpless transfer. False (nothing changed):
  // the ramp cannot be made (a non-finite state or limit): the caller stops by STO instead.
  bool begin_stop(uint32_t cycle, const protocol::Feedback& fb,
                  const trajectory::StopLimits<R>& limits);
  // Commanded motion (PP, CSP), each from the reference in force at `cycle` (its q, q', q'':
  // the reference goes on without a step, so no transfer is needed). On a bad argument nothing
  // changes and the status says why.
  //   a quintic move to rest at q1 in duration_s, or a trapezoid within `lim`;
  trajectory::Status begin_move_quintic(uint32_t cycle, R q1_rad, R duration_s);
  trajectory::Status begin_move_trapezoid(uint32_t cycle, R q1_rad,
                                          const trajectory::ProfileLimits<R>& lim);
  //   the stream segment to knot b (in force at cycle `b_cycle`, torque offset tau_b_Nm, joint
  //   side), from the reference and the torque offset in force at `cycle`;
  trajectory::Status stream_to(uint32_t cycle, uint32_t b_cycle, const trajectory::Sample<R>& b,
                               R tau_b_Nm);
  //   the segment from knot a (at a_cycle) to knot b (at b_cycle), both from the stream;
  trajectory::Status stream_segment(uint32_t a_cycle, const trajectory::Sample<R>& a, R tau_a_Nm,
                                    uint32_t b_cycle, const trajectory::Sample<R>& b, R tau_b_Nm);
  //   a controlled stop commanded on the bus (quick stop, halt, a lost stream or supervisor):
  //   the jerk-limited ramp to rest from the reference in force (the joint follows it: the
  //   loop is closed and tracking), not from the measured state as a fault's stop.
  trajectory::Status begin_commanded_stop(uint32_t cycle, const trajectory::StopLimits<R>& limits);
  // Hold the reference's position from `cycle` on (after a commanded stop came to rest).
  void hold_reference(uint32_t cycle) {
    source_.hold(source_.at(static_cast<R>(time_s(cycle))).q);
  }
  // The torque offset in force at `cycle` (joint side; 0 until a stream has run).
  double torque_offset_Nm(uint32_t cycle) const {
    return static_cast<double>(source_.torque_offset_Nm(static_cast<R>(time_s(cycle))));
  }
  // The source's sample at cycle `cycle` (joint side), without running the loop.
  trajectory::Sample<R> reference(uint32_t cycle) const {
    return source_.at(static_cast<R>(time_s(cycle)));
  }
  const MotionSource<R>& source() const { return source_; }
  // The integrator shift of the last source switch [V] (0 before any).
  double transfer_V() const { return transfer_V_; }
  // Start of a cycle: the loop has not run yet.
  void begin_cycle() {
    ran_ = false;
    e_rad_ = 0;
  }
  // One cycle of the closed loop. `fresh` is this cycle's valid feedback, or nullptr: then the
  // command of the last cycle is repeated and the control state is not advanced on stale data.
  // Writes the quantised setpoint into `cmd`. False: the control core rejected its input (or
  // gave a value that cannot be sent): the joint must fault.
  bool apply(uint32_t cycle, const protocol::Feedback* fresh, DriveCommand& cmd);

  // The trajectory time of cycle `cycle` [s].
  double time_s(uint32_t cycle) const {
    return static_cast<double>(trajectory_cycle(cycle)) * cfg_.servo.period_s;
  }
  double q_d_rad() const { return q_d_rad_; }  // desired joint position of the last apply
  double e_rad() const { return e_rad_; }      // q_d - q of this cycle (0 if the loop did not run)
  bool ran() const { return ran_; }            // the loop ran in this cycle
  uint32_t running_cycles() const { return running_cycles_; }
  void clear_counters() { running_cycles_ = 0; }

 private:
  uint32_t trajectory_cycle(uint32_t cycle) const {
    return cfg_.trajectory.bus_time ? cycle : cycle - run_start_cycle_;
  }
  control::ServoInput<S> input(const trajectory::Sample<R>& s, const protocol::Feedback& fb,
                               double d_hat_motor_Nm) const;
  // The disturbance estimate of (7) at the motor for source `src`: the stream's torque offset
  // once a stream has run since start(), else the planned table at trajectory cycle k.
  double d_hat_motor_Nm(const MotionSource<R>& src, uint32_t k, R t_s) const;
  // The command of one apply with reference `s` from a copy of the loop state.
  double trial_V(const trajectory::Sample<R>& s, const protocol::Feedback& fb, double d_hat) const;
  void shift_integral(double dv_V);

  JointConfig cfg_{};
  Encoder enc_{};
  control::ServoConfig<S> servo_cfg_{};
  control::ServoState<S> servo_{};
  MotionSource<R> source_{};
  MotionSource<R> replaced_{};     // the source before the last switch (for the transfer)
  bool transfer_pending_ = false;  // the next apply with fresh feedback makes the transfer
  double transfer_V_ = 0;
  uint32_t run_start_cycle_ = 0;
  bool streamed_ = false;  // a stream has run since start(): its offset replaces the table
  double q_d_rad_ = 0;
  double e_rad_ = 0;
  bool ran_ = false;
  uint32_t running_cycles_ = 0;
};

extern template class ControlStep<control::FloatScalars<double>>;
extern template class ControlStep<control::FloatScalars<float>>;
extern template class ControlStep<control::FixedScalars>;

}  // namespace dservo::joint
