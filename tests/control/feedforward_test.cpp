// Linear feedforward (27)-(29): with a perfect model, tracking of a quintic trajectory.
#include <gtest/gtest.h>

#include <cmath>

#include "dservo/trajectory/trajectory.hpp"
#include "motor_loop.hpp"

namespace {

using namespace dservo;
using namespace dservo::control;
using S = FloatScalars<double>;

Design design_for(Scheme s) {
  const Design d = test::reference_design(s);
  EXPECT_GT(d.K_P, 0.0);
  return d;
}

double tracking_error(Scheme s, bool ff) {
  const Design d = design_for(s);
  ServoOptions o;
  o.v_max_V = 1e5;
  o.feedforward = ff;
  if (s == Scheme::kPositionVelocityAcceleration) o.svf = SvfDesign::from_bandwidth(200.0, 1.0);
  const ServoConfigResult<S> c = make_servo_config<S>(d, o);
  EXPECT_TRUE(c.ok());
  trajectory::Quintic<double> q;
  EXPECT_EQ(trajectory::Quintic<double>::make(0.0, 50.0, 0.1, 1.0, q), trajectory::Status::kOk);
  const auto tr = test::run_servo<S>(
      c.config, test::Motor{d.k_m, d.T_m_s, 5.0}, 1e-3, 1.5,
      [&](double t) {
        const auto x = q.at(t);
        return test::RefSample{x.q, x.qd, x.qdd, x.qddd};
      },
      [](double) { return 0.0; });
  return tr.max_abs_error();
}

// The paper: (27)-(29) give perfect tracking within the linear model. Sampled at 1 kHz the
// residual comes from the zero-order hold; the bar is a 100x cut for every scheme.
TEST(Feedforward, CutsQuinticTrackingErrorHundredfoldInEveryScheme) {
  for (Scheme s : {Scheme::kPosition, Scheme::kPositionVelocity, Scheme::kPositionVelocityAcceleration}) {
    const double without = tracking_error(s, false);
    const double with = tracking_error(s, true);
    EXPECT_GT(without, 0.1) << static_cast<int>(s);  // the trajectory is demanding
    EXPECT_GT(without / with, 100.0) << "scheme " << static_cast<int>(s) << ": " << without << " -> " << with;
    std::printf("scheme %d: max |e| %.4g rad without, %.4g rad with feedforward (%.0fx)\n",
                static_cast<int>(s), without, with, without / with);
  }
}

// The coefficients are the paper's, term by term.
TEST(Feedforward, CoefficientsAreThoseOfEquations27To29) {
  const Design d1 = design_for(Scheme::kPosition);
  const FeedforwardDesign f1 = feedforward_design(d1);
  EXPECT_DOUBLE_EQ(f1.c0, d1.k_TP);
  EXPECT_DOUBLE_EQ(f1.c1, 0.0);
  EXPECT_DOUBLE_EQ(f1.c2, 1.0 / (d1.k_m * d1.K_P));
  EXPECT_DOUBLE_EQ(f1.c3, d1.T_m_s / (d1.k_m * d1.K_P));
  EXPECT_DOUBLE_EQ(f1.lag_T_s, d1.T_P_s);
  const Design d2 = design_for(Scheme::kPositionVelocity);
  const FeedforwardDesign f2 = feedforward_design(d2);
  EXPECT_DOUBLE_EQ(f2.c1, d2.k_TV / d2.K_P);
  EXPECT_DOUBLE_EQ(f2.c2, 1.0 / (d2.k_m * d2.K_P * d2.K_V));
  const Design d3 = design_for(Scheme::kPositionVelocityAcceleration);
  const FeedforwardDesign f3 = feedforward_design(d3);
  EXPECT_DOUBLE_EQ(f3.c1, d3.k_TV / d3.K_P);
  EXPECT_DOUBLE_EQ(f3.c2, (1.0 + d3.k_m * d3.K_A * d3.k_TA) / (d3.k_m * d3.K_P * d3.K_V * d3.K_A));
}

// The model-based disturbance feedforward: a known disturbance torque, compensated through
// R_a/k_t where d enters Fig. 3, leaves (almost) no error, where without it the loop must
// reject it.
TEST(Feedforward, DisturbanceFeedforwardCancelsAKnownTorque) {
  const Design d = design_for(Scheme::kPositionVelocity);
  auto dist = [](double t) { return t > 0.1 ? 2.0 * std::sin(5.0 * t) : 0.0; };
  double err[2] = {0, 0};
  for (int use = 0; use < 2; ++use) {
    ServoOptions o;
    o.v_max_V = 1e5;
    o.disturbance_V_per_Nm = use ? 10.0 / 2.0 : 0.0;
    const auto c = make_servo_config<S>(d, o);
    const auto tr = test::run_servo<S>(c.config, test::Motor{d.k_m, d.T_m_s, 5.0}, 1e-3, 2.0,
                                       [](double) { return test::RefSample{}; }, dist, dist);
    err[use] = tr.max_abs_error();
  }
  EXPECT_GT(err[0], 1e-3);
  EXPECT_GT(err[0] / err[1], 100.0) << err[0] << " " << err[1];
}

}  // namespace
