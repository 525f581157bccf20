// Where the joint's desired motion comes from: the one thing the control step samples, once per
// cycle, on the joint's trajectory clock (control_step.hpp). Joint side (q, q', q'', q''').
//
// Sources, one active at a time:
//   kTrajectory  the configured move (quintic or trapezoid), what a run follows from power-on
//   kStop        the controlled stop (SS1): the jerk-limited StopRamp from the measured state
//                to rest, its stop distance and time in closed form (stop_ramp.hpp)
//   kHold        hold one position: where the loop was closed after a fault reset or an NMT
//                reset/start, so that a node that comes back never rejoins a moving trajectory
// A new kind of source (a commanded move, a setpoint stream) is one more member and one more
// case in at(): the control step, the supervision and the stop do not change.
//
// No heap, no exceptions; every factory returns the trajectory library's Status.
#pragma once

#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/trajectory/stop_ramp.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace dservo::joint {

enum class SourceKind : uint8_t { kTrajectory, kStop, kHold };

template <class R>
class MotionSource {
 public:
  using Sample = trajectory::Sample<R>;

  // The configured move; the source follows it until told otherwise.
  trajectory::Status init(const TrajectorySpec& t) {
    const R q0 = static_cast<R>(t.q0_rad), q1 = static_cast<R>(t.q1_rad);
    const R t0 = static_cast<R>(t.t0_s), T = static_cast<R>(t.duration_s);
    kind_ = SourceKind::kTrajectory;
    quintic_kind_ = t.kind == TrajectoryKind::kQuintic;
    return quintic_kind_ ? trajectory::Quintic<R>::make(q0, q1, t0, T, quintic_)
                         : trajectory::Trapezoid<R>::make(
                               q0, q1, t0, T, static_cast<R>(t.cruise_rad_s), trapezoid_);
  }

  void follow_trajectory() { kind_ = SourceKind::kTrajectory; }
  // From `from` at time t_s to rest within `lim`. On a bad state (non-finite) the source is
  // left as it was and the status says why.
  trajectory::Status stop(const Sample& from, R t_s, const trajectory::StopLimits<R>& lim) {
    trajectory::StopRamp<R> r;
    const trajectory::Status s = trajectory::StopRamp<R>::make(from, t_s, lim, r);
    if (s != trajectory::Status::kOk) return s;
    ramp_ = r;
    kind_ = SourceKind::kStop;
    return s;
  }
  void hold(R q) {
    hold_q_ = q;
    kind_ = SourceKind::kHold;
  }

  Sample at(R t_s) const {
    switch (kind_) {
      case SourceKind::kTrajectory:
        return quintic_kind_ ? quintic_.at(t_s) : trapezoid_.at(t_s);
      case SourceKind::kStop:
        return ramp_.at(t_s);
      case SourceKind::kHold:
        break;
    }
    Sample s;
    s.q = hold_q_;
    return s;
  }

  SourceKind kind() const { return kind_; }
  // The stop ramp (meaningful while kind() == kStop): end time, closed-form distance.
  const trajectory::StopRamp<R>& ramp() const { return ramp_; }
  // The source is at rest from t_s on (a stop past its end, a hold).
  bool at_rest(R t_s) const {
    return kind_ == SourceKind::kHold || (kind_ == SourceKind::kStop && !(t_s < ramp_.end_s()));
  }

 private:
  SourceKind kind_ = SourceKind::kTrajectory;
  bool quintic_kind_ = true;
  trajectory::Quintic<R> quintic_{};
  trajectory::Trapezoid<R> trapezoid_{};
  trajectory::StopRamp<R> ramp_{};
  R hold_q_{};
};

}  // namespace dservo::joint
