// Supervision of the closed loop, from what the controller itself sees: does the joint follow
// its reference (following error), can the drive give what the loop asks (saturation), and is
// the position feedback plausible (a step the joint cannot make, a position that does not
// move while it must). One call per cycle of valid feedback while the loop is closed (running,
// holding or stopping); it only judges: a finding comes back as a Verdict. No I/O, no heap.
//
// The rules (n counts consecutive cycles of valid feedback; T is the period):
//   following error  |q_d - q| > window in n_fe = max(1, ceil(time / T)) cycles
//   saturation       the last command was clipped at +-v_max, or the drive's TPDO1 flag
//                    (warning or internal limit) is set, in n_sat = max(1, ceil(time / T)) cycles
//   feedback jump    |q_k - q_j| > factor qdot_max (k - j) T + 2 counts between consecutive
//                    valid feedbacks of cycles j < k: the joint cannot move that far without
//                    breaking its velocity limit (which faults on its own), the 2 counts are the
//                    quantisation of both readings
//   feedback frozen  the position count the same in `frozen_cycles` consecutive valid
//                    feedbacks while, since it last changed, the reference moved by more than
//                    `frozen_reference_counts` or the drive's velocity integrates to more than
//                    `frozen_velocity_counts`. A joint holding against gravity does not fire it
//                    (its reference stands still, its velocity is 0); position feedback alone
//                    cannot tell a frozen encoder from a blocked joint: both are torque off.
// Two calls per cycle: check_feedback (jump, then frozen: the feedback itself is not valid,
// torque off) before the limits, check_tracking (following error, then saturation) after.
#pragma once

#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/joint/encoder.hpp"
#include "dservo/joint/states.hpp"

namespace dservo::joint {

struct MotionSupervisorConfig {
  double window_rad = 0.25;
  uint32_t following_error_cycles = 20;
  uint32_t saturation_cycles = 100;
  double step_limit_per_cycle_rad = 0.01;  // factor qdot_max T
  double step_slack_rad = 0;               // 2 counts, joint side
  uint32_t frozen_cycles = 50;
  double frozen_reference_rad = 0;  // counts, joint side
  double frozen_velocity_rad = 0;
  double period_s = 0.001;
  Encoder encoder{};

  static MotionSupervisorConfig from(const JointConfig& c, const Encoder& e);
};

// What the supervisor looks at in one cycle of valid feedback.
struct MotionSample {
  int32_t position_counts = 0;
  double qdot_rad_s = 0;      // the drive's velocity, joint side
  double q_d_rad = 0;         // the reference of this cycle
  bool command_clipped = false;  // the last command was clipped at the voltage limit
  bool drive_limit = false;      // TPDO1 byte 1 bit 7
  uint32_t cycle = 0;
};

// The largest values seen of each monitored quantity, relative to its threshold (1 = fires),
// over the supervised cycles since configuration: how close a run came to a fault.
struct SupervisionPeaks {
  double following_error_rad = 0;
  uint32_t saturated_cycles = 0;
  double step_ratio = 0;  // |step| / allowed step
  uint32_t frozen_cycles = 0;
  double frozen_reference_rad = 0;  // reference motion since the count last changed
  double frozen_velocity_rad = 0;   // integrated velocity since the count last changed
  uint32_t feedback_window_bad = 0;  // the most bad cycles in one feedback window (supervisor)
};

class MotionSupervisor {
 public:
  void configure(const MotionSupervisorConfig& c) { cfg_ = c; }
  // Every run of cycles starts again (the loop closed, a stop began): the counts of the
  // following error, saturation and frozen rules start from zero; the jump rule goes on from
  // the feedback of that cycle (`counts` in `cycle`, the reference then `q_d_rad`), so that the
  // first supervised cycle is judged too.
  void restart(int32_t counts, uint32_t cycle, double q_d_rad) {
    fe_run_ = 0;
    sat_run_ = 0;
    have_last_ = true;
    last_counts_ = counts;
    last_cycle_ = cycle;
    still_run_ = 0;
    still_q_d_rad_ = q_d_rad;
    still_travel_rad_ = 0;
  }
  Verdict check_feedback(const MotionSample& s);
  Verdict check_tracking(const MotionSample& s);
  const SupervisionPeaks& peaks() const { return peaks_; }
  double step_allowed_rad(uint32_t cycles) const;

 private:
  MotionSupervisorConfig cfg_{};
  uint32_t fe_run_ = 0;
  uint32_t sat_run_ = 0;
  bool have_last_ = false;
  int32_t last_counts_ = 0;
  uint32_t last_cycle_ = 0;
  uint32_t still_run_ = 0;      // cycles with the count unchanged
  double still_q_d_rad_ = 0;    // the reference when the count last changed
  double still_travel_rad_ = 0;  // the drive's velocity integrated since then
  SupervisionPeaks peaks_{};
};

}  // namespace dservo::joint
