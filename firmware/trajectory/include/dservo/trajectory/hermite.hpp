// Quintic Hermite segment: the unique polynomial of degree 5 that takes the state (q, q', q'')
// at t0 to the state (q, q', q'') at t1, with analytic derivatives up to jerk. It serves three
// uses:
//   - a profile move from the current desired state to rest at a target in a given duration
//     (make_quintic_move): a new move issued during a move continues position, velocity and
//     acceleration, so the voltage command never jumps;
//   - the knot interpolator of a cyclic set-point stream: between two knots (q_k, q'_k, q''_k)
//     and (q_k+1, ...) the segment reproduces a quintic trajectory exactly and any smooth one
//     with the error bounds below; its third derivative is the jerk the feedforward (27) needs,
//     formed from both knots' positions, velocities and accelerations;
//   - a blend from the current desired state into the next received knot after a gap.
//
// Error bound of the interpolation of a smooth q(t) with knots h = t1 - t0 apart (leading
// order, exact when q is a polynomial of degree 6 with q^(6) = M6): the error is
// e(t) = M6 / 720 * (t - t0)^3 (t - t1)^3, so, with the maxima over the segment of the
// derivatives of s^3 (s - 1)^3 (s in [0, 1]):
//   |e|    <= M6 h^6 / 46080   (max |s^3 (s-1)^3| = 1/64 at s = 1/2, divided by 720)
//   |e'|   <= M6 h^5 / 13416   (max 0.0536656 at s = 0.2764 and 0.7236)
//   |e''|  <= M6 h^4 / 1920    (max 0.375 at s = 1/2)
//   |e'''| <= M6 h^3 / 120     (max 6 at the knots)
// For h = 4 ms and a sinusoid of 1 rad at 10 rad/s (M6 = 1e6 rad/s^6) the jerk error is
// 5.3e-4 rad/s^3 against a jerk of 1000 rad/s^3. tests/trajectory measures these bounds.
//
// Numerics (float on a Cortex-M4F): the polynomial is kept in the normalised time s in [0, 1]
// in Horner form twice, expanded about s = 0 and about s = 1, and each half of the segment is
// evaluated from its nearer end, so a float evaluation keeps its precision at both knots.
#pragma once

#include "dservo/trajectory/trajectory.hpp"

namespace dservo::trajectory {

namespace detail {
template <class R>
constexpr bool finite_sample(const Sample<R>& s) {
  return finite(s.q) && finite(s.qd) && finite(s.qdd);
}
template <class R>
constexpr R abs_of(R x) {
  return x < R(0) ? -x : x;
}
}  // namespace detail

template <class R>
class QuinticHermite {
 public:
  // From state `a` at t0_s to state `b` at t1_s (the jerk members of a and b are ignored).
  static constexpr Status make(R t0_s, const Sample<R>& a, R t1_s, const Sample<R>& b,
                               QuinticHermite& out) {
    if (!detail::finite(t0_s) || !detail::finite(t1_s)) return Status::kBadValue;
    if (!detail::finite(a.q) || !detail::finite(b.q)) return Status::kBadValue;
    if (!detail::finite_sample(a) || !detail::finite_sample(b)) return Status::kBadState;
    const R T = t1_s - t0_s;
    if (!(T > R(0)) || !detail::finite(T)) return Status::kBadDuration;
    out = QuinticHermite(t0_s, T, a, b);
    return Status::kOk;
  }
  constexpr QuinticHermite() = default;

  // Before t0 the start state is returned unchanged (the segment is not defined there); after t1
  // the end state continues as its constant-acceleration extrapolation (see extrapolate), which
  // is a held position when the end is at rest.
  constexpr Sample<R> at(R t_s) const {
    const R tau = t_s - t0_;
    if (!(tau > R(0))) return start_;
    if (tau >= T_) return extrapolate(end_, tau - T_);
    const R s = tau / T_;
    Sample<R> o;
    if (s <= R(0.5)) {
      eval(fwd_, s, o);
      o.qd = o.qd / T_;
    } else {
      eval(bwd_, R(1) - s, o);
      o.qd = -o.qd / T_;
      o.qddd = -o.qddd;
    }
    o.qdd = o.qdd / (T_ * T_);
    o.qddd = o.qddd / (T_ * T_ * T_);
    return o;
  }

  constexpr R start_s() const { return t0_; }
  constexpr R end_s() const { return t0_ + T_; }
  constexpr R duration_s() const { return T_; }
  constexpr const Sample<R>& start_state() const { return start_; }
  constexpr const Sample<R>& end_state() const { return end_; }

  // Largest |q''| on the segment: at an end or at a root of q''' (a quadratic in s), exact.
  constexpr R peak_acceleration() const {
    R best = max2(detail::abs_of(start_.qdd), detail::abs_of(end_.qdd));
    R roots[2] = {};
    const int n = quadratic_roots_in_unit(R(60) * fwd_.c5, R(24) * fwd_.c4, R(6) * fwd_.c3, roots);
    for (int i = 0; i < n; ++i) best = max2(best, detail::abs_of(at(t0_ + roots[i] * T_).qdd));
    return best;
  }
  // Largest |q'| on the segment: at an end or at a root of q'' (a cubic in s), found by
  // bisection inside the intervals where q'' is monotonic (split at the roots of q''').
  constexpr R peak_velocity() const {
    R best = max2(detail::abs_of(start_.qd), detail::abs_of(end_.qd));
    R cuts[4] = {R(0), R(0), R(0), R(1)};
    R r[2] = {};
    const int n = quadratic_roots_in_unit(R(60) * fwd_.c5, R(24) * fwd_.c4, R(6) * fwd_.c3, r);
    int m = 1;
    for (int i = 0; i < n; ++i) cuts[m++] = r[i];
    cuts[m++] = R(1);
    for (int i = 0; i + 1 < m; ++i) {
      R lo = cuts[i], hi = cuts[i + 1];
      R flo = acc_s(lo), fhi = acc_s(hi);
      if ((flo < R(0)) == (fhi < R(0))) continue;  // no sign change of q'' here
      for (int it = 0; it < 80 && hi - lo > R(0); ++it) {
        const R mid = (lo + hi) / R(2);
        if (mid <= lo || mid >= hi) break;
        const R fm = acc_s(mid);
        if ((fm < R(0)) == (flo < R(0))) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      best = max2(best, detail::abs_of(at(t0_ + lo * T_).qd));
      best = max2(best, detail::abs_of(at(t0_ + hi * T_).qd));
    }
    return best;
  }
  // kExceedsLimit if the segment's peak |q'| is above v_max or its peak |q''| above a_max
  // (limits <= 0 or not finite: kBadLimit).
  constexpr Status check_limits(R v_max, R a_max) const {
    if (!detail::finite(v_max) || !(v_max > R(0)) || !detail::finite(a_max) || !(a_max > R(0))) {
      return Status::kBadLimit;
    }
    if (peak_velocity() > v_max || peak_acceleration() > a_max) return Status::kExceedsLimit;
    return Status::kOk;
  }

  // Constant-acceleration extrapolation of a state by dt (jerk 0): position, velocity and
  // acceleration continue; used across a missing knot.
  static constexpr Sample<R> extrapolate(const Sample<R>& s, R dt) {
    Sample<R> o;
    o.q = s.q + dt * (s.qd + R(0.5) * dt * s.qdd);
    o.qd = s.qd + dt * s.qdd;
    o.qdd = s.qdd;
    o.qddd = R(0);
    return o;
  }

 private:
  // p(s) = q0 + c1 s + c2 s^2 + c3 s^3 + c4 s^4 + c5 s^5 in normalised time (T = 1).
  struct Poly {
    R c0{}, c1{}, c2{}, c3{}, c4{}, c5{};
  };
  // The Hermite coefficients for normalised end derivatives (V = q' T, A = q'' T^2).
  static constexpr Poly coefficients(R q0, R V0, R A0, R q1, R V1, R A1) {
    const R h = q1 - q0;
    Poly p;
    p.c0 = q0;
    p.c1 = V0;
    p.c2 = R(0.5) * A0;
    p.c3 = R(10) * h - R(6) * V0 - R(4) * V1 - R(1.5) * A0 + R(0.5) * A1;
    p.c4 = R(-15) * h + R(8) * V0 + R(7) * V1 + R(1.5) * A0 - A1;
    p.c5 = R(6) * h - R(3) * V0 - R(3) * V1 - R(0.5) * A0 + R(0.5) * A1;
    return p;
  }
  static constexpr void eval(const Poly& p, R s, Sample<R>& o) {
    o.q = p.c0 + s * (p.c1 + s * (p.c2 + s * (p.c3 + s * (p.c4 + s * p.c5))));
    o.qd = p.c1 + s * (R(2) * p.c2 + s * (R(3) * p.c3 + s * (R(4) * p.c4 + s * R(5) * p.c5)));
    o.qdd = R(2) * p.c2 + s * (R(6) * p.c3 + s * (R(12) * p.c4 + s * R(20) * p.c5));
    o.qddd = R(6) * p.c3 + s * (R(24) * p.c4 + s * R(60) * p.c5);
  }
  // q'' in normalised units at s, from the forward expansion (sign is all that matters).
  constexpr R acc_s(R s) const {
    return R(2) * fwd_.c2 + s * (R(6) * fwd_.c3 + s * (R(12) * fwd_.c4 + s * R(20) * fwd_.c5));
  }
  static constexpr R max2(R a, R b) { return a > b ? a : b; }
  static constexpr R sqrt_newton(R x) {
    if (!(x > R(0))) return R(0);
    R r = x > R(1) ? x : R(1);
    for (int i = 0; i < 100; ++i) {
      const R n = R(0.5) * (r + x / r);
      if (!(n < r)) break;
      r = n;
    }
    return r;
  }
  // Roots of a s^2 + b s + c in (0, 1); returns their number.
  static constexpr int quadratic_roots_in_unit(R a, R b, R c, R (&out)[2]) {
    int n = 0;
    auto keep = [&](R s) {
      if (s > R(0) && s < R(1)) out[n++] = s;
    };
    const R scale = max2(max2(detail::abs_of(a), detail::abs_of(b)), detail::abs_of(c));
    if (!(scale > R(0))) return 0;
    if (detail::abs_of(a) <= scale * R(1e-12)) {
      if (detail::abs_of(b) > scale * R(1e-12)) keep(-c / b);
      return n;
    }
    const R disc = b * b - R(4) * a * c;
    if (disc < R(0)) return 0;
    const R sq = sqrt_newton(disc);
    // Numerically stable pair: q = -(b + sign(b) sq)/2, roots q/a and c/q.
    const R qv = b >= R(0) ? R(-0.5) * (b + sq) : R(-0.5) * (b - sq);
    keep(qv / a);
    if (qv != R(0)) keep(c / qv);
    if (n == 2 && out[1] < out[0]) {
      const R t = out[0];
      out[0] = out[1];
      out[1] = t;
    }
    return n;
  }

  constexpr QuinticHermite(R t0, R T, const Sample<R>& a, const Sample<R>& b)
      : t0_(t0), T_(T) {
    start_ = Sample<R>{a.q, a.qd, a.qdd, R(0)};
    end_ = Sample<R>{b.q, b.qd, b.qdd, R(0)};
    fwd_ = coefficients(a.q, a.qd * T, a.qdd * T * T, b.q, b.qd * T, b.qdd * T * T);
    // Expansion about s = 1 in r = 1 - s: the same segment seen backwards, whose start is b with
    // its odd derivatives negated.
    bwd_ = coefficients(b.q, -b.qd * T, b.qdd * T * T, a.q, -a.qd * T, a.qdd * T * T);
    start_.qddd = fwd_.c3 * R(6) / (T * T * T);
    end_.qddd = -bwd_.c3 * R(6) / (T * T * T);
  }

  R t0_{}, T_{R(1)};
  Sample<R> start_{}, end_{};
  Poly fwd_{}, bwd_{};
};

// A profile move: from the current desired state `from` at t0_s to rest at q1 at
// t0_s + duration_s (quintic, jerk finite inside). From rest it is the rest-to-rest Quintic.
template <class R>
constexpr Status make_quintic_move(const Sample<R>& from, R q1, R t0_s, R duration_s,
                                   QuinticHermite<R>& out) {
  if (!detail::finite(q1) || !detail::finite(from.q) || !detail::finite(t0_s)) {
    return Status::kBadValue;
  }
  if (!detail::finite(duration_s) || !(duration_s > R(0))) return Status::kBadDuration;
  return QuinticHermite<R>::make(t0_s, from, t0_s + duration_s, Sample<R>{q1, R(0), R(0), R(0)},
                                 out);
}

}  // namespace dservo::trajectory
