#include "dservo/joint/safe_stop.hpp"

#include "dservo/protocol/arith.hpp"

namespace dservo::joint {

SafeStopConfig SafeStopConfig::from(const JointConfig& c) {
  SafeStopConfig s;
  s.rest_velocity_rad_s = c.stop.rest_velocity_rad_s;
  s.rest_cycles = c.stop.rest_cycles;
  const double n = c.stop.timeout_s / c.servo.period_s;
  auto cycles = static_cast<uint32_t>(n);
  if (static_cast<double>(cycles) < n - 1e-9) ++cycles;
  s.timeout_cycles = cycles < 1 ? 1 : cycles;
  return s;
}

StopOutcome SafeStop::apply(uint32_t cycle, bool fresh, double qdot_rad_s, bool ramp_done) {
  if (!active_) return StopOutcome::kInProgress;
  if (fresh) {
    const bool slow = qdot_rad_s <= cfg_.rest_velocity_rad_s && qdot_rad_s >= -cfg_.rest_velocity_rad_s;
    rest_run_ = ramp_done && slow ? proto::sat_add(rest_run_, 1u) : 0;
  }
  if (rest_run_ >= cfg_.rest_cycles) return StopOutcome::kRest;
  if (cycle - current_.cycle >= cfg_.timeout_cycles) return StopOutcome::kTimeout;
  return StopOutcome::kInProgress;
}

void SafeStop::finish(StopOutcome o, FaultKind escalated_by, uint32_t cycle, double q_rad) {
  if (!active_) return;
  current_.outcome = o;
  current_.escalated_by = escalated_by;
  current_.end_cycle = cycle;
  current_.distance_rad = q_rad - current_.start_q_rad;
  active_ = false;
  push(current_);
}

void SafeStop::push(const StopRecord& r) {
  if (count_ < log_.size()) {
    log_[count_++] = r;
  } else {
    dropped_ = proto::sat_add(dropped_, 1u);
  }
}

}  // namespace dservo::joint
