// Where the joint's desired motion comes from: the one thing the control step samples, once per
// cycle, on the joint's trajectory clock (control_step.hpp). Joint side (q, q', q'', q''').
//
// Sources, one active at a time:
//   kTrajectory  the configured move (quintic or trapezoid), what a run follows from power-on
//   kStop        the controlled stop (SS1): the jerk-limited StopRamp from the measured state
//                to rest, its stop distance and time in closed form (stop_ramp.hpp)
//   kHold        hold one position: where the loop was closed after a fault reset or an NMT
//                reset/start, so that a node that comes back never rejoins a moving trajectory
//   kMove        a commanded profile move (PP): from the desired state in force when it begins
//                (q, q', q'' of the source it replaces: no step in the reference) to rest at
//                the target, as a quintic of a given duration or a time-optimal trapezoid
//                within the profile limits (0x6081, 0x6083, 0x6084)
//   kStream      one segment of a setpoint stream (CSP): the quintic Hermite from one knot to
//                the next on (q, q', q''), exact for a quintic trajectory, extrapolated at
//                constant acceleration past its end knot (a late knot; at rest it holds)
//
// The torque offset (0x60B2, the centralized model-based feedforward of the stream, joint
// side) is linear between the knots of a stream segment. Every other source keeps the offset
// that was in force when it began, constant, so that no switch of source steps it (a stream
// that stops for a gap keeps compensating the coupling torque it last knew while it decelerates
// and holds); it is zero until a stream has run, and again after clear_offset() (start-up).
//
// No heap, no exceptions; every factory returns the trajectory library's Status.
#pragma once

#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/trajectory/hermite.hpp"
#include "dservo/trajectory/stop_ramp.hpp"
#include "dservo/trajectory/trajectory.hpp"
#include "dservo/trajectory/trapezoid_move.hpp"

namespace dservo::joint {

enum class SourceKind : uint8_t { kTrajectory, kStop, kHold, kMove, kStream };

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
    keep_offset(t_s);
    ramp_ = r;
    kind_ = SourceKind::kStop;
    return s;
  }
  // Holding straight from a stream keeps the offset of its end knot.
  void hold(R q) {
    keep_offset(hermite_.end_s());
    hold_q_ = q;
    kind_ = SourceKind::kHold;
  }
  // A commanded move beginning at t0_s from `from` (the desired state in force then) to rest
  // at q1: a quintic of duration_s, or a trapezoid within `lim`. On a bad argument the source
  // is left as it was and the status says why.
  trajectory::Status move_quintic(const Sample& from, R t0_s, R q1, R duration_s) {
    trajectory::QuinticHermite<R> h;
    Sample to;
    to.q = q1;
    const trajectory::Status s = trajectory::QuinticHermite<R>::make(t0_s, from, t0_s + duration_s, to, h);
    if (s != trajectory::Status::kOk) return s;
    keep_offset(t0_s);
    hermite_ = h;
    move_quintic_ = true;
    kind_ = SourceKind::kMove;
    return s;
  }
  trajectory::Status move_trapezoid(const Sample& from, R t0_s, R q1,
                                    const trajectory::ProfileLimits<R>& lim) {
    trajectory::TrapezoidMove<R> m;
    const trajectory::Status s = trajectory::TrapezoidMove<R>::make(from, q1, t0_s, lim, m);
    if (s != trajectory::Status::kOk) return s;
    keep_offset(t0_s);
    profile_ = m;
    move_quintic_ = false;
    kind_ = SourceKind::kMove;
    return s;
  }
  // The stream segment from knot a (in force at t_a_s, torque offset tau_a_Nm) to knot b (at
  // t_b_s > t_a_s, tau_b_Nm).
  trajectory::Status stream_segment(R t_a_s, const Sample& a, R tau_a_Nm, R t_b_s, const Sample& b,
                                    R tau_b_Nm) {
    trajectory::QuinticHermite<R> h;
    const trajectory::Status s = trajectory::QuinticHermite<R>::make(t_a_s, a, t_b_s, b, h);
    if (s != trajectory::Status::kOk) return s;
    if (!trajectory::detail::finite(tau_a_Nm) || !trajectory::detail::finite(tau_b_Nm)) {
      return trajectory::Status::kBadValue;
    }
    hermite_ = h;
    tau_a_Nm_ = tau_a_Nm;
    tau_b_Nm_ = tau_b_Nm;
    stream_end_at_rest_ = b.qd == R(0) && b.qdd == R(0);
    kind_ = SourceKind::kStream;
    return s;
  }
  // The torque offset at t_s, joint side [N m] (see the file comment).
  R torque_offset_Nm(R t_s) const {
    if (kind_ != SourceKind::kStream) return offset_Nm_;
    const R t0 = hermite_.start_s(), T = hermite_.duration_s();
    const R u = t_s - t0;
    if (!(u > R(0))) return tau_a_Nm_;
    if (!(u < T)) return tau_b_Nm_;
    return tau_a_Nm_ + (tau_b_Nm_ - tau_a_Nm_) * (u / T);
  }
  void clear_offset() { offset_Nm_ = R(0); }
  // Where a commanded move or the current stream segment ends (kMove, kStream).
  R end_s() const {
    return kind_ == SourceKind::kMove && !move_quintic_ ? profile_.end_s() : hermite_.end_s();
  }

  Sample at(R t_s) const {
    switch (kind_) {
      case SourceKind::kTrajectory:
        return quintic_kind_ ? quintic_.at(t_s) : trapezoid_.at(t_s);
      case SourceKind::kStop:
        return ramp_.at(t_s);
      case SourceKind::kMove:
        return move_quintic_ ? hermite_.at(t_s) : profile_.at(t_s);
      case SourceKind::kStream:
        return hermite_.at(t_s);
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
  // The source is at rest from t_s on (a stop or a move past its end, a hold, a stream segment
  // past its end at a knot at rest).
  bool at_rest(R t_s) const {
    if (kind_ == SourceKind::kHold) return true;
    if (kind_ == SourceKind::kStop) return !(t_s < ramp_.end_s());
    if (kind_ == SourceKind::kMove) return !(t_s < end_s());
    // A stream segment toward a knot at rest: held there once it ends (the Hermite's
    // extrapolation of an end at rest is that position).
    if (kind_ == SourceKind::kStream) return stream_end_at_rest_ && !(t_s < end_s());
    return false;
  }

 private:
  // Leaving a stream at t_s, the offset in force then stays (constant).
  void keep_offset(R t_s) {
    if (kind_ == SourceKind::kStream) offset_Nm_ = torque_offset_Nm(t_s);
  }

  SourceKind kind_ = SourceKind::kTrajectory;
  bool quintic_kind_ = true;
  trajectory::Quintic<R> quintic_{};
  trajectory::Trapezoid<R> trapezoid_{};
  trajectory::StopRamp<R> ramp_{};
  R hold_q_{};
  trajectory::QuinticHermite<R> hermite_{};  // kMove (quintic) and kStream
  trajectory::TrapezoidMove<R> profile_{};   // kMove (trapezoid)
  bool move_quintic_ = true;
  R tau_a_Nm_{}, tau_b_Nm_{};  // kStream: the torque offsets of its two knots
  bool stream_end_at_rest_ = false;  // kStream: its end knot has q' = q'' = 0
  R offset_Nm_{};              // every other kind: the offset kept from the last stream
};

}  // namespace dservo::joint
