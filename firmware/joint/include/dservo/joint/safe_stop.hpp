// The end of a controlled stop (SS1) and the record of every stop. The joint starts the stop
// (the motion source's ramp, control_step.hpp) and decides escalation from its supervisors;
// this piece says when the stop is over: at rest, or out of time.
//
//   at rest   the ramp has reached its end and |q'| <= rest_velocity in rest_cycles consecutive
//             cycles of valid feedback: brake and torque off (controlword disable operation,
//             the drive leaves Operation enabled and engages its brake)
//   timeout   timeout_cycles = ceil(timeout_s / period) after the start and not at rest: STO
//
// Every stop, controlled or at once, is recorded (StopRecord) in a log of fixed capacity (the
// first kStopLogSize; later ones are counted as dropped), for the summary. No I/O, no heap.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/joint/states.hpp"

namespace dservo::joint {

struct SafeStopConfig {
  double rest_velocity_rad_s = 0.01;
  uint32_t rest_cycles = 10;
  uint32_t timeout_cycles = 2000;

  static SafeStopConfig from(const JointConfig& c);
};

// One stop: what caused it, what the joint did, how it ended, and where the joint came to rest
// against where the ramp's closed form said it would.
struct StopRecord {
  uint32_t cycle = 0;                  // the cycle it began (the fault's, or the NMT command's)
  FaultKind fault = FaultKind::kNone;  // its cause; kNone: requested by NMT
  uint8_t nmt_command = 0;             // the NMT command specifier of a requested stop
  FaultReaction reaction = FaultReaction::kSto;
  StopOutcome outcome = StopOutcome::kInProgress;
  FaultKind escalated_by = FaultKind::kNone;  // kEscalated: the finding that ended the ramp
  uint32_t end_cycle = 0;                     // torque off
  double start_q_rad = 0;                     // measured at the start (SS1)
  double start_qdot_rad_s = 0;
  double ramp_distance_rad = 0;  // SS1: the StopRamp's closed-form displacement (signed)
  double ramp_time_s = 0;        // SS1: its closed-form duration
  double distance_rad = 0;       // SS1: measured q at torque off - start_q_rad
  double step_V = 0;             // SS1: |v_c of its first cycle - v_c of the cycle before|
};

inline constexpr std::size_t kStopLogSize = 16;

class SafeStop {
 public:
  void configure(const SafeStopConfig& c) { cfg_ = c; }
  // A controlled stop begins: its record (reaction kSs1) as the current one.
  void begin(const StopRecord& r) {
    current_ = r;
    active_ = true;
    rest_run_ = 0;
  }
  // A stop at once (STO): recorded as it is.
  void record(const StopRecord& r) { push(r); }
  // One cycle of a controlled stop after the loop ran: in progress, at rest or timed out.
  StopOutcome apply(uint32_t cycle, bool fresh, double qdot_rad_s, bool ramp_done);
  // The controlled stop ends (rest, escalation, timeout) in `cycle` with the joint at q_rad.
  void finish(StopOutcome o, FaultKind escalated_by, uint32_t cycle, double q_rad);
  bool active() const { return active_; }
  StopRecord& current() { return current_; }

  const std::array<StopRecord, kStopLogSize>& log() const { return log_; }
  std::size_t log_size() const { return count_; }
  uint32_t dropped() const { return dropped_; }
  void clear_log() {
    count_ = 0;
    dropped_ = 0;
  }

 private:
  void push(const StopRecord& r);

  SafeStopConfig cfg_{};
  StopRecord current_{};
  bool active_ = false;
  uint32_t rest_run_ = 0;
  std::array<StopRecord, kStopLogSize> log_{};
  std::size_t count_ = 0;
  uint32_t dropped_ = 0;
};

}  // namespace dservo::joint
