// Analytic trajectories: boundary conditions, and each derivative against a central
// difference of the one below it.
#include <gtest/gtest.h>

#include <cmath>

#include "dservo/trajectory/trajectory.hpp"

namespace {

using namespace dservo::trajectory;

template <class Traj>
void expect_derivatives_consistent(const Traj& tr, double t0, double t1, double tol_rel) {
  const double h = 1e-6;
  double scale_v = 0, scale_a = 0, scale_j = 0;
  for (double t = t0; t <= t1; t += 1e-3) {
    const auto s = tr.at(t);
    scale_v = std::fmax(scale_v, std::fabs(s.qd));
    scale_a = std::fmax(scale_a, std::fabs(s.qdd));
    scale_j = std::fmax(scale_j, std::fabs(s.qddd));
  }
  for (double t = t0 + 2e-3; t < t1 - 2e-3; t += 7.3e-3) {
    const auto m = tr.at(t - h), p = tr.at(t + h), s = tr.at(t);
    EXPECT_NEAR(s.qd, (p.q - m.q) / (2 * h), tol_rel * scale_v) << t;
    EXPECT_NEAR(s.qdd, (p.qd - m.qd) / (2 * h), tol_rel * scale_a + 1e-12) << t;
    if (scale_j > 0) {
      EXPECT_NEAR(s.qddd, (p.qdd - m.qdd) / (2 * h), tol_rel * scale_j) << t;
    }
  }
}

TEST(Quintic, RestToRestWithAnalyticDerivativesUpToJerk) {
  Quintic<double> q;
  ASSERT_EQ(Quintic<double>::make(0.2, -1.3, 0.5, 2.0, q), Status::kOk);
  const auto a = q.at(0.5), b = q.at(2.5);
  EXPECT_DOUBLE_EQ(a.q, 0.2);
  EXPECT_DOUBLE_EQ(b.q, -1.3);
  EXPECT_DOUBLE_EQ(a.qd, 0.0);
  EXPECT_DOUBLE_EQ(b.qdd, 0.0);
  const auto mid = q.at(1.5);
  EXPECT_NEAR(mid.q, -0.55, 1e-12);
  EXPECT_NEAR(std::fabs(mid.qd), q.peak_velocity(), 1e-12);
  EXPECT_NEAR(mid.qdd, 0.0, 1e-12);
  const double s_pk = 0.5 - std::sqrt(3.0) / 6.0;
  EXPECT_NEAR(std::fabs(q.at(0.5 + 2.0 * s_pk).qdd), q.peak_acceleration(), 1e-9);
  expect_derivatives_consistent(q, 0.5, 2.5, 1e-5);
  // Hold before and after.
  EXPECT_DOUBLE_EQ(q.at(0.0).q, 0.2);
  EXPECT_DOUBLE_EQ(q.at(9.0).q, -1.3);
  EXPECT_DOUBLE_EQ(q.at(9.0).qd, 0.0);
}

// The textbook's trajectory tra_4: joint 1 from 0 to pi/2 in 1 s at 3 pi/4 rad/s, joint 2
// from pi/4 to pi/2 at pi/3 rad/s.
TEST(Trapezoid, ReproducesTheTextbookProfile) {
  const double pi = std::acos(-1.0);
  Trapezoid<double> j1, j2;
  ASSERT_EQ(Trapezoid<double>::make(0.0, pi / 2, 0.0, 1.0, 3 * pi / 4, j1), Status::kOk);
  ASSERT_EQ(Trapezoid<double>::make(pi / 4, pi / 2, 0.0, 1.0, pi / 3, j2), Status::kOk);
  // t_c = (q_i - q_f + v_c t_f)/v_c; a = v_c^2/(q_i - q_f + v_c t_f)
  EXPECT_NEAR(j1.accel_time_s(), (0 - pi / 2 + 3 * pi / 4) / (3 * pi / 4), 1e-12);
  EXPECT_NEAR(j1.acceleration(), std::pow(3 * pi / 4, 2) / (-pi / 2 + 3 * pi / 4), 1e-12);
  EXPECT_NEAR(j1.at(0.5).qd, 3 * pi / 4, 1e-12);
  EXPECT_NEAR(j2.at(0.5).qd, pi / 3, 1e-12);
  EXPECT_NEAR(j1.at(0.5).q, pi / 4, 1e-12);  // symmetric profile: half way at t_f/2
  EXPECT_DOUBLE_EQ(j1.at(1.0).q, pi / 2);
  EXPECT_DOUBLE_EQ(j2.at(2.5).q, pi / 2);
  EXPECT_DOUBLE_EQ(j1.at(2.5).qd, 0.0);
  expect_derivatives_consistent(j1, 0.0, 1.0, 1e-5);
  // Continuity of position and velocity at the switching instants.
  for (double ts : {j1.accel_time_s(), 1.0 - j1.accel_time_s()}) {
    EXPECT_NEAR(j1.at(ts - 1e-9).q, j1.at(ts + 1e-9).q, 1e-8);
    EXPECT_NEAR(j1.at(ts - 1e-9).qd, j1.at(ts + 1e-9).qd, 1e-7);
  }
}

TEST(Trapezoid, RefusesACruiseSpeedOutsideTheFeasibleRange) {
  Trapezoid<double> t;
  EXPECT_EQ(Trapezoid<double>::make(0.0, 1.0, 0.0, 1.0, 0.9, t), Status::kCruiseOutOfRange);
  EXPECT_EQ(Trapezoid<double>::make(0.0, 1.0, 0.0, 1.0, 2.1, t), Status::kCruiseOutOfRange);
  EXPECT_EQ(Trapezoid<double>::make(0.0, 1.0, 0.0, 1.0, 2.0, t), Status::kOk);  // triangle
  EXPECT_EQ(Trapezoid<double>::make(0.0, 1.0, 0.0, 0.0, 1.5, t), Status::kBadDuration);
  EXPECT_EQ(Trapezoid<double>::make(0.0, std::nan(""), 0.0, 1.0, 1.5, t), Status::kBadValue);
  Quintic<double> q;
  EXPECT_EQ(Quintic<double>::make(0.0, 1.0, 0.0, -1.0, q), Status::kBadDuration);
}

TEST(Trapezoid, DownhillMoveMirrorsUphill) {
  Trapezoid<double> up, down;
  ASSERT_EQ(Trapezoid<double>::make(0.0, 2.0, 0.0, 1.0, 3.0, up), Status::kOk);
  ASSERT_EQ(Trapezoid<double>::make(2.0, 0.0, 0.0, 1.0, 3.0, down), Status::kOk);
  for (double t = 0; t <= 1.0; t += 0.01) {
    EXPECT_NEAR(up.at(t).q + down.at(t).q, 2.0, 1e-12);
    EXPECT_NEAR(up.at(t).qd, -down.at(t).qd, 1e-12);
  }
}

TEST(Quintic, FloatEvaluationAgreesWithDouble) {
  Quintic<float> f;
  Quintic<double> d;
  ASSERT_EQ(Quintic<float>::make(0.0f, 50.0f, 0.0f, 1.0f, f), Status::kOk);
  ASSERT_EQ(Quintic<double>::make(0.0, 50.0, 0.0, 1.0, d), Status::kOk);
  for (int k = 0; k <= 1000; ++k) {
    const double t = k * 1e-3;
    // 1e-6 of the move: about 16 float ulps at 50 (time and polynomial rounded in float).
    EXPECT_NEAR(f.at(static_cast<float>(t)).q, d.at(t).q, 50.0 * 1e-6);
  }
}

}  // namespace
