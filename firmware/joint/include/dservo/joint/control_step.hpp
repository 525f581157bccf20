// One joint's control step while the loop is closed: the trajectory sampled at this cycle's
// time, the paper's scheme (control::servo_apply) closed on the motor encoder with the linear
// and the disturbance feedforward, and the output quantised to the bus (RPDO1 setpoint in the
// drive's voltage LSB). Config / State / apply over the scalar set S of the control law (float,
// double, fixed point). No I/O, no heap.
#pragma once

#include <cstdint>

#include "dservo/control/servo.hpp"
#include "dservo/joint/command.hpp"
#include "dservo/joint/config.hpp"
#include "dservo/joint/encoder.hpp"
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
  // the hold voltage, trajectory time 0 now (unless the trajectory runs on bus time).
  void start(uint32_t cycle, int32_t position_counts);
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

  JointConfig cfg_{};
  Encoder enc_{};
  control::ServoConfig<S> servo_cfg_{};
  control::ServoState<S> servo_{};
  trajectory::Quintic<R> quintic_{};
  trajectory::Trapezoid<R> trapezoid_{};
  uint32_t run_start_cycle_ = 0;
  double q_d_rad_ = 0;
  double e_rad_ = 0;
  bool ran_ = false;
  uint32_t running_cycles_ = 0;
};

extern template class ControlStep<control::FloatScalars<double>>;
extern template class ControlStep<control::FloatScalars<float>>;
extern template class ControlStep<control::FixedScalars>;

}  // namespace dservo::joint
