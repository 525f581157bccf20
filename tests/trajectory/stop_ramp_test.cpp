// The jerk-limited controlled stop: closed-form time and distance of the textbook case, the
// stop distance against an independent integration of the sampled velocity, bounds on
// deceleration and jerk at every instant, continuity of the acceleration at the start (the
// voltage never jumps), the overshooting case, symmetry.
#include <gtest/gtest.h>

#include <cmath>

#include "dservo/trajectory/stop_ramp.hpp"

namespace {

using namespace dservo::trajectory;
using S = Sample<double>;
using L = StopLimits<double>;

// Integrates the ramp's own velocity with the trapezoidal rule in 1 us steps: an independent
// check of the closed-form positions and of the stop distance.
double integrated_distance(const StopRamp<double>& r, double t0) {
  const double dt = 1e-6;
  double x = 0, v_prev = r.at(t0).qd;
  for (double t = t0 + dt; t <= r.end_s() + dt; t += dt) {
    const double v = r.at(t).qd;
    x += 0.5 * (v + v_prev) * dt;
    v_prev = v;
  }
  return x;
}

void expect_bounded_and_at_rest(const StopRamp<double>& r, const S& from, const L& lim) {
  const double t0 = r.end_s() - r.duration_s();
  const double a_cap = std::fmax(lim.d_max, std::fabs(from.qdd)) * (1 + 1e-12);
  S prev = r.at(t0);
  EXPECT_EQ(prev.qdd, from.qdd);  // the acceleration starts where it was
  for (double t = t0 + 1e-5; t <= r.end_s(); t += 1e-5) {
    const S s = r.at(t);
    EXPECT_LE(std::fabs(s.qdd), a_cap) << t;
    EXPECT_LE(std::fabs(s.qddd), lim.j_max * (1 + 1e-12)) << t;
    EXPECT_LE(std::fabs(s.qdd - prev.qdd), lim.j_max * 1e-5 * (1 + 1e-9)) << t;
    prev = s;
  }
  const S end = r.at(r.end_s());
  EXPECT_EQ(end.qd, 0.0);
  EXPECT_EQ(end.qdd, 0.0);
  const S just_before = r.at(r.end_s() - 1e-9);
  EXPECT_NEAR(just_before.qd, 0.0, 1e-9);
  EXPECT_NEAR(just_before.qdd, 0.0, 1e-6);
  EXPECT_NEAR(r.rest_position(), from.q + r.distance(), 1e-15);
  EXPECT_NEAR(just_before.q, r.rest_position(), 1e-12);
  EXPECT_NEAR(integrated_distance(r, t0), r.distance(), 1e-9);
}

TEST(StopRamp, FromConstantVelocityTheTextbookSCurve) {
  const L lim{5.0, 100.0};
  const S from{0.25, 2.0, 0.0, 0};
  StopRamp<double> r;
  ASSERT_EQ(StopRamp<double>::make(from, 1.0, lim, r), Status::kOk);
  // u0 = 2 >= D^2/J = 0.25: T = u0/D + D/J, distance = u0^2/(2D) + u0 D/(2J).
  EXPECT_NEAR(r.duration_s(), 2.0 / 5.0 + 5.0 / 100.0, 1e-14);
  EXPECT_NEAR(r.distance(), 4.0 / 10.0 + 2.0 * 5.0 / 200.0, 1e-14);
  EXPECT_EQ(r.phases(), 3);
  expect_bounded_and_at_rest(r, from, lim);
}

TEST(StopRamp, SlowStopNeverReachesTheDecelerationBound) {
  const L lim{5.0, 100.0};
  const S from{0.0, 0.1, 0.0, 0};  // u0 < D^2/J: a_p = sqrt(J u0) = sqrt(10)
  StopRamp<double> r;
  ASSERT_EQ(StopRamp<double>::make(from, 0.0, lim, r), Status::kOk);
  const double ap = std::sqrt(100.0 * 0.1);
  EXPECT_NEAR(r.duration_s(), 2 * ap / 100.0, 1e-14);
  EXPECT_NEAR(r.distance(), 0.1 * r.duration_s() / 2, 1e-14);  // symmetric velocity profile
  EXPECT_EQ(r.phases(), 2);
  expect_bounded_and_at_rest(r, from, lim);
}

TEST(StopRamp, StartsFromTheCurrentAccelerationWhateverItIs) {
  const L lim{4.0, 60.0};
  // accelerating, decelerating within the bound, decelerating beyond the bound, from rest.
  const S starts[] = {{0.0, 1.5, 6.0, 0}, {0.0, 1.5, -2.0, 0}, {0.0, 1.5, -9.0, 0},
                      {0.0, 0.0, 3.0, 0}, {1.0, -0.7, 2.5, 0}, {0.0, 3.0, 12.0, 0}};
  for (const S& from : starts) {
    StopRamp<double> r;
    ASSERT_EQ(StopRamp<double>::make(from, 0.0, lim, r), Status::kOk) << from.qd << " " << from.qdd;
    expect_bounded_and_at_rest(r, from, lim);
    // The stop moves in the direction of the initial motion and never reverses except in the
    // short dip case (tested below).
    const double dir = from.qd != 0 ? (from.qd > 0 ? 1 : -1) : (from.qdd > 0 ? 1 : -1);
    EXPECT_GT(dir * r.distance(), 0.0);
    // Time-optimal structure: the bound is used whenever a hold phase exists.
    if (r.phases() == 3 && r.phase_jerk(1) == 0.0) {
      EXPECT_NEAR(std::fabs(r.at(r.end_s() - r.duration_s() + r.phase_duration_s(0) +
                                 0.5 * r.phase_duration_s(1))
                                .qdd),
                  lim.d_max, 1e-12);
    }
  }
}

TEST(StopRamp, DecelerationThatWouldOvershootRampsThroughZero) {
  const L lim{10.0, 50.0};
  // b0 = -8, u0 = 0.2 < b0^2/(2J) = 0.64: the velocity dips below zero and returns.
  const S from{0.0, 0.2, -8.0, 0};
  StopRamp<double> r;
  ASSERT_EQ(StopRamp<double>::make(from, 0.0, lim, r), Status::kOk);
  const double aq = std::sqrt(0.5 * (64.0 - 2 * 50.0 * 0.2));
  EXPECT_NEAR(r.duration_s(), (aq + 8.0) / 50.0 + aq / 50.0, 1e-14);
  double vmin = 0;
  for (double t = 0; t < r.duration_s(); t += 1e-5) vmin = std::fmin(vmin, r.at(t).qd);
  EXPECT_LT(vmin, 0.0);
  expect_bounded_and_at_rest(r, from, lim);
}

TEST(StopRamp, MirrorImageAndRestAndRefusals) {
  const L lim{3.0, 30.0};
  StopRamp<double> p, n;
  ASSERT_EQ(StopRamp<double>::make(S{0.5, 1.2, 0.7, 0}, 0.0, lim, p), Status::kOk);
  ASSERT_EQ(StopRamp<double>::make(S{-0.5, -1.2, -0.7, 0}, 0.0, lim, n), Status::kOk);
  EXPECT_NEAR(p.distance(), -n.distance(), 1e-15);
  EXPECT_NEAR(p.duration_s(), n.duration_s(), 1e-15);
  StopRamp<double> rest;
  ASSERT_EQ(StopRamp<double>::make(S{0.3, 0, 0, 0}, 2.0, lim, rest), Status::kOk);
  EXPECT_EQ(rest.duration_s(), 0.0);
  EXPECT_EQ(rest.at(2.5).q, 0.3);
  EXPECT_EQ(StopRamp<double>::make(S{0, 1, 0, 0}, 0.0, L{0.0, 1.0}, rest), Status::kBadLimit);
  EXPECT_EQ(StopRamp<double>::make(S{0, 1, 0, 0}, 0.0, L{1.0, 0.0}, rest), Status::kBadLimit);
  EXPECT_EQ(StopRamp<double>::make(S{0, std::nan(""), 0, 0}, 0.0, lim, rest), Status::kBadState);
  EXPECT_EQ(StopRamp<double>::make(S{std::nan(""), 1, 0, 0}, 0.0, lim, rest), Status::kBadValue);
}

TEST(StopRamp, FloatRampEndsAtRestAtItsStatedPosition) {
  const StopLimits<float> lim{5.0f, 100.0f};
  StopRamp<float> r;
  ASSERT_EQ(StopRamp<float>::make(Sample<float>{1.0f, 2.0f, 1.0f, 0}, 0.0f, lim, r), Status::kOk);
  StopRamp<double> d;
  ASSERT_EQ(StopRamp<double>::make(S{1.0, 2.0, 1.0, 0}, 0.0, L{5.0, 100.0}, d), Status::kOk);
  EXPECT_NEAR(r.rest_position(), d.rest_position(), 1e-6);
  EXPECT_NEAR(r.duration_s(), d.duration_s(), 1e-6);
  EXPECT_EQ(r.at(r.end_s()).qd, 0.0f);
}

}  // namespace
