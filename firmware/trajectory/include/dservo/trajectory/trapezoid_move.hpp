// Time-optimal trapezoidal move from a moving state to rest at a target, within a velocity
// limit v_max, an acceleration limit a_max (while |q'| grows) and a deceleration limit d_max
// (while |q'| falls): the CiA 402 "linear ramp" profile with profile velocity 0x6081, profile
// acceleration 0x6083 and profile deceleration 0x6084, started from the current desired
// position and velocity so that a new move during a move continues position and velocity.
//
// The profile is a sequence of at most four constant-acceleration phases, chosen in closed
// form (d = distance to the target along the direction of the move, u0 = initial speed along
// it):
//   u0 < 0 (moving away):          brake to rest at d_max, then the rest-to-rest profile back;
//   u0^2 / (2 d_max) > d (cannot stop in time): brake to rest past the target, then come back;
//   u0 > v_max:                    brake to v_max, cruise, brake to rest;
//   otherwise:                     accelerate to min(v_max, u_p), cruise if v_max was reached,
//                                  brake to rest, with the triangle peak
//                                  u_p = sqrt((2 a d d_max + d_max u0^2) / (a + d_max)).
// Each phase is the fastest the limits allow, so the duration is the minimum time. The
// acceleration jumps at the phase boundaries (the nature of a trapezoid: the jerk is a sum of
// Dirac pulses there and is reported as zero); use the quintic move where that matters.
#pragma once

#include "dservo/trajectory/trajectory.hpp"

namespace dservo::trajectory {

template <class R>
struct ProfileLimits {
  R v_max{};  // > 0
  R a_max{};  // > 0, applies while |velocity| increases
  R d_max{};  // > 0, applies while |velocity| decreases
};

template <class R>
class TrapezoidMove {
 public:
  static constexpr int kMaxPhases = 4;

  // From (from.q, from.qd) at t0_s to rest at q1; from.qdd is not used (the profile's
  // acceleration is its own). Status: kBadValue (q), kBadState (velocity), kBadLimit.
  static constexpr Status make(const Sample<R>& from, R q1, R t0_s, const ProfileLimits<R>& lim,
                               TrapezoidMove& out) {
    if (!detail::finite(from.q) || !detail::finite(q1) || !detail::finite(t0_s)) {
      return Status::kBadValue;
    }
    if (!detail::finite(from.qd)) return Status::kBadState;
    const R V = lim.v_max, A = lim.a_max, D = lim.d_max;
    if (!ok_limit(V) || !ok_limit(A) || !ok_limit(D)) return Status::kBadLimit;
    TrapezoidMove m;
    m.t0_ = t0_s;
    m.q0_ = from.q;
    m.v0_ = from.qd;
    m.q1_ = q1;
    const R h = q1 - from.q;
    R sigma = h > R(0) ? R(1) : (h < R(0) ? R(-1) : (from.qd > R(0) ? R(-1) : R(1)));
    R d = sigma * h;
    R u0 = sigma * from.qd;
    if (u0 < R(0)) {  // moving away: brake to rest first
      m.add(-u0 / D, sigma * D);
      d += u0 * u0 / (R(2) * D);
      u0 = R(0);
    } else if (u0 * u0 / (R(2) * D) > d) {  // overshoot unavoidable: brake, then come back
      m.add(u0 / D, -sigma * D);
      d = u0 * u0 / (R(2) * D) - d;
      sigma = -sigma;
      u0 = R(0);
    }
    if (u0 > V) {
      m.add((u0 - V) / D, -sigma * D);
      const R cruise = d - u0 * u0 / (R(2) * D);
      m.add(cruise > R(0) ? cruise / V : R(0), R(0));
      m.add(V / D, -sigma * D);
    } else {
      const R up2 = (R(2) * A * D * d + D * u0 * u0) / (A + D);
      R up = sqrt_newton(up2);
      if (up > V) {
        up = V;
        const R cruise = d - (V * V - u0 * u0) / (R(2) * A) - V * V / (R(2) * D);
        m.add((V - u0) / A, sigma * A);
        m.add(cruise > R(0) ? cruise / V : R(0), R(0));
      } else {
        m.add(up > u0 ? (up - u0) / A : R(0), sigma * A);
      }
      m.add(up / D, -sigma * D);
    }
    m.finish();
    out = m;
    return Status::kOk;
  }
  constexpr TrapezoidMove() = default;

  constexpr Sample<R> at(R t_s) const {
    Sample<R> o;
    R t = t_s - t0_;
    if (!(t > R(0))) {
      o.q = q0_;
      o.qd = v0_;
      return o;
    }
    if (t >= T_ || n_ == 0) {
      o.q = q1_;
      return o;
    }
    int i = 0;
    while (i + 1 < n_ && t >= start_t_[i + 1]) ++i;
    const R a = acc_[i];
    if (i == n_ - 1) {  // the last phase ends at rest exactly at q1: evaluate from the end
      const R r = T_ - t;
      o.q = q1_ + R(0.5) * a * r * r;
      o.qd = -a * r;
    } else {
      const R tau = t - start_t_[i];
      o.q = start_q_[i] + tau * (start_v_[i] + R(0.5) * a * tau);
      o.qd = start_v_[i] + a * tau;
    }
    o.qdd = a;
    return o;
  }
  constexpr R duration_s() const { return T_; }
  constexpr R end_s() const { return t0_ + T_; }
  constexpr int phases() const { return n_; }
  // Phase i: duration and acceleration (tests, telemetry).
  constexpr R phase_duration_s(int i) const { return dur_[i]; }
  constexpr R phase_acceleration(int i) const { return acc_[i]; }
  constexpr R peak_speed() const {
    R best = abs(v0_);
    for (int i = 0; i < n_; ++i) {
      const R v = abs(start_v_[i] + acc_[i] * dur_[i]);
      if (v > best) best = v;
    }
    return best;
  }

 private:
  static constexpr bool ok_limit(R x) { return detail::finite(x) && x > R(0); }
  static constexpr R abs(R x) { return x < R(0) ? -x : x; }
  static constexpr R sqrt_newton(R x) {
    if (!(x > R(0))) return R(0);
    R r = x > R(1) ? x : R(1);
    for (int i = 0; i < 200; ++i) {
      const R n = R(0.5) * (r + x / r);
      if (!(n < r)) break;
      r = n;
    }
    return r;
  }
  constexpr void add(R duration, R accel) {
    if (!(duration > R(0)) || n_ >= kMaxPhases) return;
    dur_[n_] = duration;
    acc_[n_] = accel;
    ++n_;
  }
  constexpr void finish() {
    R t = R(0), q = q0_, v = v0_;
    for (int i = 0; i < n_; ++i) {
      start_t_[i] = t;
      start_q_[i] = q;
      start_v_[i] = v;
      q += dur_[i] * (v + R(0.5) * acc_[i] * dur_[i]);
      v += acc_[i] * dur_[i];
      t += dur_[i];
    }
    T_ = t;
  }

  R t0_{}, q0_{}, v0_{}, q1_{}, T_{};
  int n_ = 0;
  R dur_[kMaxPhases]{}, acc_[kMaxPhases]{};
  R start_t_[kMaxPhases]{}, start_q_[kMaxPhases]{}, start_v_[kMaxPhases]{};
};

}  // namespace dservo::trajectory
