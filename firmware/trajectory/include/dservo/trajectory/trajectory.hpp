// Analytic joint trajectories with their derivatives up to jerk (the feedforward (27) needs
// the third). Evaluated in floating point R (float on a Cortex-M4F, double on Linux boards);
// the fixed-point controller converts the sample to its Q formats at its input.
//
// Both are rest-to-rest from q0 at t0 to q1 at t0 + duration, and hold q1 afterwards (and q0
// before t0). Factories return a status; nothing throws or allocates.
#pragma once

#include <cstdint>

namespace dservo::trajectory {

template <class R>
struct Sample {
  R q{};     // position
  R qd{};    // velocity
  R qdd{};   // acceleration
  R qddd{};  // jerk
};

enum class Status : uint8_t {
  kOk,
  kBadDuration,       // duration <= 0 or not finite
  kBadValue,          // NaN or infinite position
  kCruiseOutOfRange,  // trapezoid: |v_c| must lie in (|dq|/T, 2|dq|/T]
  kBadLimit,          // a velocity, acceleration, deceleration or jerk limit <= 0 or not finite
  kBadState,          // NaN or infinite velocity or acceleration of an initial/end state
  kExceedsLimit,      // the motion is possible but breaks a stated limit (see check_limits)
};

namespace detail {
template <class R>
constexpr bool finite(R x) {
  return x == x && x - x == R(0);
}
}  // namespace detail

// Quintic rest-to-rest: q(s) = q0 + dq (10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/T; zero
// velocity and acceleration at both ends, jerk continuous inside.
template <class R>
class Quintic {
 public:
  static constexpr Status make(R q0, R q1, R t0_s, R duration_s, Quintic& out) {
    if (!detail::finite(q0) || !detail::finite(q1) || !detail::finite(t0_s)) return Status::kBadValue;
    if (!detail::finite(duration_s) || !(duration_s > R(0))) return Status::kBadDuration;
    out = Quintic(q0, q1, t0_s, duration_s);
    return Status::kOk;
  }
  constexpr Quintic() = default;

  constexpr Sample<R> at(R t_s) const {
    Sample<R> o;
    if (!(t_s > t0_)) {
      o.q = q0_;
      return o;
    }
    if (t_s >= t0_ + T_) {
      o.q = q0_ + dq_;
      return o;
    }
    // p(s) = 10 s^3 - 15 s^4 + 6 s^5 is point-symmetric about s = 1/2 (p(1 - s) = 1 - p(s)):
    // the second half is evaluated from the end, in Horner form, so that a float evaluation
    // keeps its precision near q1 instead of cancelling large terms.
    const R u = (t_s - t0_) / T_;
    const bool back = u > R(0.5);
    const R s = back ? R(1) - u : u;
    const R p = s * s * s * (R(10) + s * (R(-15) + s * R(6)));
    const R dp = s * s * (R(30) + s * (R(-60) + s * R(30)));
    const R ddp = s * (R(60) + s * (R(-180) + s * R(120)));
    const R dddp = R(60) + s * (R(-360) + s * R(360));
    o.q = back ? q0_ + dq_ - dq_ * p : q0_ + dq_ * p;
    o.qd = dq_ / T_ * dp;
    o.qdd = (back ? -dq_ : dq_) / (T_ * T_) * ddp;
    o.qddd = dq_ / (T_ * T_ * T_) * dddp;
    return o;
  }
  constexpr R duration_s() const { return T_; }
  constexpr R end_s() const { return t0_ + T_; }
  // Peak |velocity| and |acceleration|: 15/8 dq/T at the middle, 10/sqrt(3) dq/T^2 at
  // s = 1/2 -+ sqrt(3)/6.
  constexpr R peak_velocity() const { return abs(dq_) * R(15) / (R(8) * T_); }
  constexpr R peak_acceleration() const { return abs(dq_) * R(5.773502691896258) / (T_ * T_); }

 private:
  constexpr Quintic(R q0, R q1, R t0, R T) : q0_(q0), dq_(q1 - q0), t0_(t0), T_(T) {}
  static constexpr R abs(R x) { return x < R(0) ? -x : x; }
  R q0_{}, dq_{}, t0_{}, T_{R(1)};
};

// Trapezoidal velocity profile: constant acceleration to the cruise velocity v_c, cruise,
// constant deceleration; duration T, |v_c| in (|dq|/T, 2|dq|/T] (at the upper bound the
// cruise phase vanishes: a triangle). t_c = (q0 - q1 + v_c T)/v_c, a = v_c^2/(q0 - q1 + v_c T),
// with v_c taking the sign of dq. Jerk is zero inside each phase (Dirac pulses at the three
// switching instants are not representable and are reported as zero).
template <class R>
class Trapezoid {
 public:
  static constexpr Status make(R q0, R q1, R t0_s, R duration_s, R cruise_speed, Trapezoid& out) {
    if (!detail::finite(q0) || !detail::finite(q1) || !detail::finite(t0_s) ||
        !detail::finite(cruise_speed)) {
      return Status::kBadValue;
    }
    if (!detail::finite(duration_s) || !(duration_s > R(0))) return Status::kBadDuration;
    const R dq = q1 - q0;
    const R adq = dq < R(0) ? -dq : dq;
    const R vc = cruise_speed < R(0) ? -cruise_speed : cruise_speed;
    if (adq == R(0)) {
      out = Trapezoid(q0, q1, t0_s, duration_s, R(0), R(0), duration_s / R(2));
      return Status::kOk;
    }
    if (!(vc > adq / duration_s) || vc > R(2) * adq / duration_s) return Status::kCruiseOutOfRange;
    const R v = dq < R(0) ? -vc : vc;
    const R tc = (q0 - q1 + v * duration_s) / v;
    const R a = v * v / (q0 - q1 + v * duration_s);
    out = Trapezoid(q0, q1, t0_s, duration_s, v, a, tc);
    return Status::kOk;
  }
  constexpr Trapezoid() = default;

  constexpr Sample<R> at(R t_s) const {
    Sample<R> o;
    const R t = t_s - t0_;
    if (!(t > R(0))) {
      o.q = q0_;
      return o;
    }
    if (t >= T_) {
      o.q = q1_;
      return o;
    }
    if (t < tc_) {
      o.q = q0_ + R(0.5) * a_ * t * t;
      o.qd = a_ * t;
      o.qdd = a_;
    } else if (t <= T_ - tc_) {
      o.q = q0_ + a_ * tc_ * (t - R(0.5) * tc_);
      o.qd = v_;
      o.qdd = R(0);
    } else {
      const R r = T_ - t;
      o.q = q1_ - R(0.5) * a_ * r * r;
      o.qd = a_ * r;
      o.qdd = -a_;
    }
    return o;
  }
  constexpr R duration_s() const { return T_; }
  constexpr R end_s() const { return t0_ + T_; }
  constexpr R accel_time_s() const { return tc_; }
  constexpr R acceleration() const { return a_; }

 private:
  constexpr Trapezoid(R q0, R q1, R t0, R T, R v, R a, R tc)
      : q0_(q0), q1_(q1), t0_(t0), T_(T), v_(v), a_(a), tc_(tc) {}
  R q0_{}, q1_{}, t0_{}, T_{R(1)}, v_{}, a_{}, tc_{};
};

}  // namespace dservo::trajectory
