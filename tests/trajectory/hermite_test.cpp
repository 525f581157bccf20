// Quintic Hermite segments (profile moves from a moving state, the knot interpolator) against
// analytic truth: a 6x6 linear solve of the boundary conditions done here independently,
// exact reproduction of degree-5 polynomials, the interpolation error of t^6 (which is exactly
// (t - t0)^3 (t - t1)^3) and of a sinusoid against the stated bounds.
#include <gtest/gtest.h>

#include <cmath>

#include "dservo/trajectory/hermite.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace {

using namespace dservo::trajectory;
using S = Sample<double>;

// Independent truth: solve for the coefficients of q(tau) = sum c_k tau^k from the six
// boundary conditions by Gaussian elimination in long double.
struct Poly6 {
  long double c[6]{};
  long double d(int order, long double t) const {
    long double v = 0;
    for (int k = order; k < 6; ++k) {
      long double f = 1;
      for (int m = 0; m < order; ++m) f *= static_cast<long double>(k - m);
      v += c[k] * f * std::pow(t, static_cast<long double>(k - order));
    }
    return v;
  }
};
Poly6 solve_boundary(const S& a, const S& b, long double T) {
  long double M[6][7] = {};
  const long double rhs[6] = {a.q, a.qd, a.qdd, b.q, b.qd, b.qdd};
  for (int row = 0; row < 6; ++row) {
    const int order = row % 3;
    const long double t = row < 3 ? 0.0L : T;
    for (int k = order; k < 6; ++k) {
      long double f = 1;
      for (int m = 0; m < order; ++m) f *= static_cast<long double>(k - m);
      M[row][k] = f * std::pow(t, static_cast<long double>(k - order));
    }
    M[row][6] = rhs[row];
  }
  for (int col = 0; col < 6; ++col) {
    int piv = col;
    for (int r = col + 1; r < 6; ++r)
      if (std::fabs(M[r][col]) > std::fabs(M[piv][col])) piv = r;
    for (int k = 0; k < 7; ++k) std::swap(M[col][k], M[piv][k]);
    for (int r = 0; r < 6; ++r) {
      if (r == col) continue;
      const long double f = M[r][col] / M[col][col];
      for (int k = 0; k < 7; ++k) M[r][k] -= f * M[col][k];
    }
  }
  Poly6 p;
  for (int k = 0; k < 6; ++k) p.c[k] = M[k][6] / M[k][k];
  return p;
}

TEST(QuinticHermite, MatchesTheBoundaryValueSolutionEverywhere) {
  const S a{0.3, -1.2, 4.0, 0}, b{-0.7, 0.5, -2.5, 0};
  const double t0 = 1.25, T = 0.8;
  QuinticHermite<double> h;
  ASSERT_EQ(QuinticHermite<double>::make(t0, a, t0 + T, b, h), Status::kOk);
  const Poly6 ref = solve_boundary(a, b, T);
  for (int i = 0; i <= 400; ++i) {
    const double tau = T * i / 400.0;
    const S s = h.at(t0 + tau);
    EXPECT_NEAR(s.q, static_cast<double>(ref.d(0, tau)), 1e-12) << tau;
    EXPECT_NEAR(s.qd, static_cast<double>(ref.d(1, tau)), 1e-11) << tau;
    EXPECT_NEAR(s.qdd, static_cast<double>(ref.d(2, tau)), 1e-10) << tau;
    // The jerk is the segment's inside the interval; at t1 the held end state takes over.
    if (i < 400) {
      EXPECT_NEAR(s.qddd, static_cast<double>(ref.d(3, tau)), 1e-9) << tau;
    }
  }
  // Boundary states exactly as given (both halves are evaluated from their own end).
  const S e0 = h.at(t0 + 1e-300), e1 = h.at(t0 + T * (1 - 1e-16));
  EXPECT_DOUBLE_EQ(e0.q, a.q);
  EXPECT_NEAR(e1.q, b.q, 1e-15);
  EXPECT_NEAR(e1.qd, b.qd, 1e-13);
  EXPECT_NEAR(e1.qdd, b.qdd, 1e-12);
  EXPECT_NEAR(h.start_state().qddd, static_cast<double>(ref.d(3, 0)), 1e-9);
  EXPECT_NEAR(h.end_state().qddd, static_cast<double>(ref.d(3, T)), 1e-9);
}

TEST(QuinticHermite, ReproducesAQuinticTrajectoryFromItsKnots) {
  // Knots taken from a degree-5 polynomial: every segment is that polynomial (the stream of a
  // quintic move is interpolated without error, whatever the knot period).
  const double c[6] = {0.1, -0.4, 2.0, -3.0, 1.7, -0.35};
  auto f = [&](double t, int order) {
    double v = 0;
    for (int k = order; k < 6; ++k) {
      double fac = 1;
      for (int m = 0; m < order; ++m) fac *= k - m;
      v += c[k] * fac * std::pow(t, k - order);
    }
    return v;
  };
  const double h = 0.004;
  double worst_q = 0, worst_j = 0;
  for (int k = 0; k < 250; ++k) {
    const double t0 = k * h, t1 = t0 + h;
    const S a{f(t0, 0), f(t0, 1), f(t0, 2), 0}, b{f(t1, 0), f(t1, 1), f(t1, 2), 0};
    QuinticHermite<double> seg;
    ASSERT_EQ(QuinticHermite<double>::make(t0, a, t1, b, seg), Status::kOk);
    for (int i = 0; i < 8; ++i) {
      const double t = t0 + h * i / 8.0;
      worst_q = std::fmax(worst_q, std::fabs(seg.at(t).q - f(t, 0)));
      worst_j = std::fmax(worst_j, std::fabs(seg.at(t).qddd - f(t, 3)));
    }
  }
  EXPECT_LT(worst_q, 1e-14);
  EXPECT_LT(worst_j, 1e-5);  // jerk from three divisions by h = 4 ms of rounded knot values
}

TEST(QuinticHermite, InterpolationErrorOfTSixthIsExactlyTheStatedRemainder) {
  // f = t^6, f^(6) = 720: e(t) = f - H = (t - t0)^3 (t - t1)^3 exactly, so the stated
  // constants (46080, 13416, 1920, 120) are the maxima of its derivatives.
  const double t0 = 0.5, h = 0.1, t1 = t0 + h;
  auto f = [](double t, int order) {
    const double fac[4] = {1, 6, 30, 120};
    return fac[order] * std::pow(t, 6 - order);
  };
  QuinticHermite<double> seg;
  ASSERT_EQ(QuinticHermite<double>::make(t0, S{f(t0, 0), f(t0, 1), f(t0, 2), 0}, t1,
                                         S{f(t1, 0), f(t1, 1), f(t1, 2), 0}, seg),
            Status::kOk);
  double max_e[4] = {};
  for (int i = 0; i <= 10000; ++i) {
    const double t = t0 + h * i / 10000.0;
    const double u = t - t0, w = t - t1;
    const double e = f(t, 0) - seg.at(t).q;
    EXPECT_NEAR(e, u * u * u * w * w * w, 1e-15);
    const S s = seg.at(t);
    max_e[0] = std::fmax(max_e[0], std::fabs(e));
    max_e[1] = std::fmax(max_e[1], std::fabs(f(t, 1) - s.qd));
    max_e[2] = std::fmax(max_e[2], std::fabs(f(t, 2) - s.qdd));
    if (i < 10000) max_e[3] = std::fmax(max_e[3], std::fabs(f(t, 3) - s.qddd));
  }
  const double M6 = 720;
  EXPECT_NEAR(max_e[0], M6 * std::pow(h, 6) / 46080, 1e-14);
  EXPECT_NEAR(max_e[1], M6 * std::pow(h, 5) / 13416.4, 1e-9);
  EXPECT_NEAR(max_e[2], M6 * std::pow(h, 4) / 1920, 1e-9);
  EXPECT_NEAR(max_e[3], M6 * std::pow(h, 3) / 120, 1e-7);
}

TEST(QuinticHermite, SinusoidStreamStaysWithinTheStatedBoundsAndNearThem) {
  // The knot stream of q = A sin(w t) at period h: measured errors against the leading-order
  // bounds with M6 = A w^6. Within 1 % above (the bound is leading order) and above 80 % of it
  // (the bound is tight: a lower-order interpolator would exceed it by orders of magnitude).
  // Below h = 4 ms the velocity and position bounds fall under double rounding (about 1e-16 /
  // h^m of the derivative m): there only "bound + rounding floor" is checked.
  const double A = 1.0, w = 10.0, M6 = A * std::pow(w, 6);
  const double floor_err[4] = {1e-15, 1e-11, 1e-8, 1e-4};
  for (double h : {0.001, 0.002, 0.004, 0.008, 0.016, 0.032}) {
    double e[4] = {};
    for (int k = 0; k < 200; ++k) {
      const double t0 = k * h, t1 = t0 + h;
      auto st = [&](double t) {
        return S{A * std::sin(w * t), A * w * std::cos(w * t), -A * w * w * std::sin(w * t), 0};
      };
      QuinticHermite<double> seg;
      ASSERT_EQ(QuinticHermite<double>::make(t0, st(t0), t1, st(t1), seg), Status::kOk);
      for (int i = 0; i < 16; ++i) {  // the next segment owns t1
        const double t = t0 + h * i / 16.0;
        const S s = seg.at(t);
        e[0] = std::fmax(e[0], std::fabs(A * std::sin(w * t) - s.q));
        e[1] = std::fmax(e[1], std::fabs(A * w * std::cos(w * t) - s.qd));
        e[2] = std::fmax(e[2], std::fabs(-A * w * w * std::sin(w * t) - s.qdd));
        e[3] = std::fmax(e[3], std::fabs(-A * w * w * w * std::cos(w * t) - s.qddd));
      }
    }
    const double bound[4] = {M6 * std::pow(h, 6) / 46080, M6 * std::pow(h, 5) / 13416.4,
                             M6 * std::pow(h, 4) / 1920, M6 * std::pow(h, 3) / 120};
    for (int m = 0; m < 4; ++m) {
      if (bound[m] > 1000 * floor_err[m]) {
        EXPECT_LE(e[m], 1.01 * bound[m]) << "h " << h << " derivative " << m;
        EXPECT_GE(e[m], 0.8 * bound[m]) << "h " << h << " derivative " << m;
      } else {
        EXPECT_LE(e[m], bound[m] + floor_err[m]) << "h " << h << " derivative " << m;
      }
    }
  }
}

TEST(QuinticMove, FromRestIsTheRestToRestQuintic) {
  Quintic<double> ref;
  ASSERT_EQ(Quintic<double>::make(0.2, -1.3, 0.5, 2.0, ref), Status::kOk);
  QuinticHermite<double> m;
  ASSERT_EQ(make_quintic_move(S{0.2, 0, 0, 0}, -1.3, 0.5, 2.0, m), Status::kOk);
  // Inside the move (at t0 the Quintic reports its pre-start hold, jerk 0).
  for (int i = 1; i < 2000; ++i) {
    const double t = 0.5 + 2.0 * i / 2000.0;
    const S a = ref.at(t), b = m.at(t);
    EXPECT_NEAR(a.q, b.q, 1e-13);
    EXPECT_NEAR(a.qd, b.qd, 1e-12);
    EXPECT_NEAR(a.qdd, b.qdd, 1e-11);
    EXPECT_NEAR(a.qddd, b.qddd, 1e-10);
  }
  EXPECT_DOUBLE_EQ(m.at(9.0).q, -1.3);
  EXPECT_EQ(m.at(9.0).qd, 0.0);
}

TEST(QuinticMove, ANewMoveDuringAMoveContinuesPositionVelocityAndAcceleration) {
  Quintic<double> first;
  ASSERT_EQ(Quintic<double>::make(0.0, 1.0, 0.0, 1.0, first), Status::kOk);
  for (double ts : {0.13, 0.5, 0.77}) {
    const S at_switch = first.at(ts);
    QuinticHermite<double> second;
    ASSERT_EQ(make_quintic_move(at_switch, -0.4, ts, 0.9, second), Status::kOk);
    const S s = second.at(ts + 1e-12);
    EXPECT_NEAR(s.q, at_switch.q, 1e-11);
    EXPECT_NEAR(s.qd, at_switch.qd, 1e-9);
    EXPECT_NEAR(s.qdd, at_switch.qdd, 1e-7);
    const S end = second.at(ts + 0.9);
    EXPECT_DOUBLE_EQ(end.q, -0.4);
    EXPECT_EQ(end.qd, 0.0);
    // The desired acceleration changes across the switch by no more than the jerk allows:
    // |a(ts + 1 ms) - a(ts - 1 ms)| <= 1 ms * (max |jerk| before + max |jerk| after).
    double j_before = 0, j_after = 0;
    for (int i = 0; i <= 100; ++i) {
      j_before = std::fmax(j_before, std::fabs(first.at(ts - 1e-3 * i / 100.0).qddd));
      j_after = std::fmax(j_after, std::fabs(second.at(ts + 1e-3 * i / 100.0).qddd));
    }
    const double step = std::fabs(second.at(ts + 1e-3).qdd - first.at(ts - 1e-3).qdd);
    EXPECT_LE(step, 1e-3 * (j_before + j_after) + 1e-9) << ts;
  }
}

TEST(QuinticHermite, PeaksAreTheMaximaOfADenseSampling) {
  const S a{0.0, 2.0, 3.0, 0}, b{0.5, -1.0, 6.0, 0};
  QuinticHermite<double> h;
  ASSERT_EQ(QuinticHermite<double>::make(0.0, a, 0.7, b, h), Status::kOk);
  double vmax = 0, amax = 0;
  for (int i = 0; i <= 700000; ++i) {
    const S s = h.at(0.7 * i / 700000.0);
    vmax = std::fmax(vmax, std::fabs(s.qd));
    amax = std::fmax(amax, std::fabs(s.qdd));
  }
  EXPECT_NEAR(h.peak_velocity(), vmax, 1e-9);
  EXPECT_NEAR(h.peak_acceleration(), amax, 1e-8);
  EXPECT_GT(h.peak_velocity(), 2.0);  // an interior maximum, not an end
  EXPECT_EQ(h.check_limits(vmax * 1.001, amax * 1.001), Status::kOk);
  EXPECT_EQ(h.check_limits(vmax * 0.999, amax * 1.001), Status::kExceedsLimit);
  EXPECT_EQ(h.check_limits(vmax * 1.001, amax * 0.999), Status::kExceedsLimit);
  EXPECT_EQ(h.check_limits(0.0, 1.0), Status::kBadLimit);
  // Rest to rest: the textbook peaks 15/8 h/T and 10/sqrt(3) h/T^2.
  QuinticHermite<double> r;
  ASSERT_EQ(make_quintic_move(S{0, 0, 0, 0}, 1.5, 0.0, 1.2, r), Status::kOk);
  EXPECT_NEAR(r.peak_velocity(), 15.0 / 8.0 * 1.5 / 1.2, 1e-12);
  EXPECT_NEAR(r.peak_acceleration(), 10.0 / std::sqrt(3.0) * 1.5 / 1.44, 1e-12);
}

TEST(QuinticHermite, RefusesImpossibleRequests) {
  QuinticHermite<double> h;
  const S ok{0, 0, 0, 0};
  EXPECT_EQ(QuinticHermite<double>::make(1.0, ok, 1.0, ok, h), Status::kBadDuration);
  EXPECT_EQ(QuinticHermite<double>::make(1.0, ok, 0.5, ok, h), Status::kBadDuration);
  EXPECT_EQ(QuinticHermite<double>::make(0.0, S{std::nan(""), 0, 0, 0}, 1.0, ok, h),
            Status::kBadValue);
  EXPECT_EQ(QuinticHermite<double>::make(0.0, S{0, INFINITY, 0, 0}, 1.0, ok, h),
            Status::kBadState);
  EXPECT_EQ(QuinticHermite<double>::make(0.0, ok, 1.0, S{0, 0, std::nan(""), 0}, h),
            Status::kBadState);
  EXPECT_EQ(make_quintic_move(ok, 1.0, 0.0, 0.0, h), Status::kBadDuration);
  EXPECT_EQ(make_quintic_move(ok, std::nan(""), 0.0, 1.0, h), Status::kBadValue);
}

TEST(QuinticHermite, FloatEvaluationKeepsPrecisionAtBothKnots) {
  // A long move in float: each half evaluated from its own end, so the end position is the
  // given one to float rounding of the value itself, not of the move length.
  QuinticHermite<float> f;
  QuinticHermite<double> d;
  const Sample<float> af{0.0f, 0.0f, 0.0f, 0}, bf{50.0f, 0.0f, 0.0f, 0};
  ASSERT_EQ(QuinticHermite<float>::make(0.0f, af, 1.0f, bf, f), Status::kOk);
  ASSERT_EQ(QuinticHermite<double>::make(0.0, S{0, 0, 0, 0}, 1.0, S{50, 0, 0, 0}, d),
            Status::kOk);
  for (int k = 0; k <= 1000; ++k) {
    const double t = k * 1e-3;
    EXPECT_NEAR(f.at(static_cast<float>(t)).q, d.at(t).q, 50.0 * 1e-6) << t;
  }
  EXPECT_NEAR(f.at(0.9999f).q, 50.0, 1e-5);
}

TEST(QuinticHermite, ExtrapolationContinuesAtConstantAcceleration) {
  const S s{1.0, 2.0, -4.0, 7.0};
  const S e = QuinticHermite<double>::extrapolate(s, 0.01);
  EXPECT_NEAR(e.q, 1.0 + 0.02 - 0.5 * 4.0 * 1e-4, 1e-15);
  EXPECT_NEAR(e.qd, 2.0 - 0.04, 1e-15);
  EXPECT_EQ(e.qdd, -4.0);
  EXPECT_EQ(e.qddd, 0.0);
}

}  // namespace
