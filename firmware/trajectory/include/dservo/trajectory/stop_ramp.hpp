// The controlled stop (SS1/SS2 ramp, CiA 402 quick stop and halt): from the current desired
// state (q, q', q'') to rest with |q''| <= d_max and |q'''| <= j_max, the loop closed all the
// way. The acceleration starts at the current q'' and changes at the jerk limit, so the
// feedforward and the voltage command never jump; the stop distance and time are in closed
// form, so the joint can state in advance where it will come to rest and check that it did.
//
// In the frame where the initial velocity u0 = sigma q' >= 0 (sigma = sign q', or sign q''
// from rest) with b0 = sigma q'', at most three phases of constant jerk:
//   1. jerk toward -a_p (from b0 to the peak deceleration -a_p), t1 = |b0 + a_p| / j
//   2. constant -a_p, t2 >= 0
//   3. jerk +j back to zero acceleration, t3 = a_p / j
// with a_p = d_max when that leaves t2 >= 0, else t2 = 0 and a_p = sqrt(j u0 + b0^2 / 2).
// Velocity change balance: (b0 - a_p)|b0 + a_p| / (2j) - a_p t2 - a_p^2 / (2j) = -u0.
// When the current deceleration alone already overshoots (b0 < 0 and u0 < b0^2 / (2j)), the
// acceleration is ramped through zero to +a_q = sqrt((b0^2 - 2 j u0) / 2) and back, and the
// velocity dips briefly past zero (the shortest stop that ends with zero acceleration).
// Each phase moves the position by v t + a t^2 / 2 + jerk t^3 / 6 from its start state: the
// stop distance is the sum, computed at make() (rest_position(), distance()).
// Special case for tests: from (u0, 0) with u0 >= d_max^2 / j_max the stop takes
// u0 / d_max + d_max / j_max and travels u0^2 / (2 d_max) + u0 d_max / (2 j_max).
#pragma once

#include "dservo/trajectory/trajectory.hpp"

namespace dservo::trajectory {

template <class R>
struct StopLimits {
  R d_max{};  // deceleration bound, > 0 (0x6085 quick stop deceleration, 0x6084 for halt)
  R j_max{};  // jerk bound, > 0
};

template <class R>
class StopRamp {
 public:
  static constexpr int kMaxPhases = 3;

  static constexpr Status make(const Sample<R>& from, R t0_s, const StopLimits<R>& lim,
                               StopRamp& out) {
    if (!detail::finite(from.q) || !detail::finite(t0_s)) return Status::kBadValue;
    if (!detail::finite(from.qd) || !detail::finite(from.qdd)) return Status::kBadState;
    const R D = lim.d_max, J = lim.j_max;
    if (!detail::finite(D) || !(D > R(0)) || !detail::finite(J) || !(J > R(0))) {
      return Status::kBadLimit;
    }
    StopRamp m;
    m.t0_ = t0_s;
    m.q0_ = from.q;
    m.v0_ = from.qd;
    m.a0_ = from.qdd;
    if (from.qd == R(0) && from.qdd == R(0)) {
      m.finish();
      out = m;
      return Status::kOk;
    }
    const R sigma = from.qd > R(0) ? R(1)
                    : from.qd < R(0) ? R(-1)
                                     : (from.qdd > R(0) ? R(1) : R(-1));
    const R u0 = sigma * from.qd;
    const R b0 = sigma * from.qdd;
    const R u_end = u0 + b0 * abs(b0) / (R(2) * J);  // velocity if q'' went straight to 0
    if (u_end > R(0)) {
      R ap = D;
      R dv1 = (b0 - ap) * abs(b0 + ap) / (R(2) * J);
      R t2 = (u0 + dv1 - ap * ap / (R(2) * J)) / ap;
      if (t2 < R(0)) {
        ap = sqrt_newton(J * u0 + R(0.5) * b0 * b0);
        t2 = R(0);
      }
      const R j1 = (-ap - b0) < R(0) ? -J : J;
      m.add(abs(-ap - b0) / J, sigma * j1);
      m.add(t2, R(0));
      m.add(ap / J, sigma * J);
    } else {
      const R aq = sqrt_newton(R(0.5) * (b0 * b0 - R(2) * J * u0));
      m.add((aq - b0) / J, sigma * J);
      m.add(aq / J, -sigma * J);
    }
    m.finish();
    out = m;
    return Status::kOk;
  }
  constexpr StopRamp() = default;

  constexpr Sample<R> at(R t_s) const {
    Sample<R> o;
    const R t = t_s - t0_;
    if (!(t > R(0))) return Sample<R>{q0_, v0_, a0_, n_ > 0 ? jerk_[0] : R(0)};
    if (t >= T_ || n_ == 0) {
      o.q = q_end_;
      return o;
    }
    int i = 0;
    while (i + 1 < n_ && t >= st_[i + 1]) ++i;
    const R tau = t - st_[i];
    const R j = jerk_[i];
    o.q = sq_[i] + tau * (sv_[i] + tau * (R(0.5) * sa_[i] + tau * j / R(6)));
    o.qd = sv_[i] + tau * (sa_[i] + R(0.5) * j * tau);
    o.qdd = sa_[i] + j * tau;
    o.qddd = j;
    return o;
  }
  constexpr R duration_s() const { return T_; }
  constexpr R end_s() const { return t0_ + T_; }
  constexpr R rest_position() const { return q_end_; }
  // Signed displacement from the start to rest (its magnitude is the stop distance).
  constexpr R distance() const { return q_end_ - q0_; }
  constexpr int phases() const { return n_; }
  constexpr R phase_duration_s(int i) const { return dur_[i]; }
  constexpr R phase_jerk(int i) const { return jerk_[i]; }

 private:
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
  constexpr void add(R duration, R jerk) {
    if (!(duration > R(0)) || n_ >= kMaxPhases) return;
    dur_[n_] = duration;
    jerk_[n_] = jerk;
    ++n_;
  }
  constexpr void finish() {
    R t = R(0), q = q0_, v = v0_, a = a0_;
    for (int i = 0; i < n_; ++i) {
      st_[i] = t;
      sq_[i] = q;
      sv_[i] = v;
      sa_[i] = a;
      const R d = dur_[i], j = jerk_[i];
      q += d * (v + d * (R(0.5) * a + d * j / R(6)));
      v += d * (a + R(0.5) * j * d);
      a += j * d;
      t += d;
    }
    T_ = t;
    q_end_ = q;
  }

  R t0_{}, q0_{}, v0_{}, a0_{}, T_{}, q_end_{};
  int n_ = 0;
  R dur_[kMaxPhases]{}, jerk_[kMaxPhases]{};
  R st_[kMaxPhases]{}, sq_[kMaxPhases]{}, sv_[kMaxPhases]{}, sa_[kMaxPhases]{};
};

}  // namespace dservo::trajectory
