// Q-format fixed point: arithmetic, and the fixed-point control law against its float twin.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "dservo/trajectory/trajectory.hpp"
#include "motor_loop.hpp"

namespace {

using namespace dservo;
using namespace dservo::control;
using F = FixedScalars;
using D = FloatScalars<double>;

TEST(FixedPoint, AdditionSaturatesInsteadOfWrapping) {
  const Q<19> big = Q<19>::from_double(4000.0);
  EXPECT_EQ((big + big).raw, INT32_MAX);
  EXPECT_EQ((-big - big).raw, INT32_MIN);
  EXPECT_EQ((Q<19>::min() - Q<19>::from_double(1.0)).raw, INT32_MIN);
  EXPECT_EQ((-Q<19>::min()).raw, INT32_MAX);  // -INT32_MIN does not fit: saturates
  const Q64<40> w = Q64<40>::max();
  EXPECT_EQ((w + w).raw, INT64_MAX);
  EXPECT_EQ((Q64<40>::min() - w).raw, INT64_MIN);
}

TEST(FixedPoint, ConversionFromRealRoundsToNearestAndSaturates) {
  EXPECT_EQ(Q<19>::from_double(1.0).raw, 1 << 19);
  EXPECT_EQ(Q<19>::from_double(1e9).raw, INT32_MAX);
  EXPECT_EQ(Q<19>::from_double(-1e9).raw, INT32_MIN);
  EXPECT_EQ(Q<19>::from_double(std::numeric_limits<double>::quiet_NaN()).raw, 0);
  EXPECT_EQ(Q<0>::from_double(2.5).raw, 3);
  EXPECT_EQ(Q<0>::from_double(-2.5).raw, -3);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-4000.0, 4000.0);
  for (int i = 0; i < 10000; ++i) {
    const double x = u(rng);
    EXPECT_LE(std::fabs(Q<19>::from_double(x).to_double() - x), Q<19>::lsb() / 2 + 1e-15);
  }
}

TEST(FixedPoint, GainsKeepThirtyOneSignificantBitsAtAnyMagnitude) {
  for (double g : {1e-6, 3.3e-4, 0.01, 1.0, 6.25, 21.333333, 4.2e3, 1.5e6, -7.77}) {
    const QGain q = QGain::from_double(g);
    EXPECT_LE(std::fabs(q.to_double() - g), std::fabs(g) * std::ldexp(1.0, -30)) << g;
  }
}

TEST(FixedPoint, ProductsRoundAndSaturateInTheResultFormat) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> ux(-300.0, 300.0), ug(-50.0, 50.0);
  for (int i = 0; i < 10000; ++i) {
    const Q<19> x = Q<19>::from_double(ux(rng));
    const QGain g = QGain::from_double(ug(rng));
    const Q<17> y = mul<Q<17>>(g, x);
    const double exact = g.to_double() * x.to_double();
    if (std::fabs(exact) < Q<17>::max_value()) {
      EXPECT_LE(std::fabs(y.to_double() - exact), Q<17>::lsb() / 2 + 1e-12);
    }
  }
  const Q<19> x = Q<19>::from_double(4000.0);
  EXPECT_EQ(mul<Q<20>>(QGain::from_double(1e6), x).raw, INT32_MAX);
  EXPECT_EQ(mul<Q<20>>(QGain::from_double(-1e6), x).raw, INT32_MIN);
  EXPECT_EQ(mul<Q64<40>>(QGain::from_double(1e30), x).raw, INT64_MAX);
}

Design scheme_design(Scheme s) { return test::reference_design(s); }

template <class S>
ServoConfig<S> scheme_config(const Design& d, bool ff) {
  ServoOptions o;
  o.v_max_V = 1000.0;
  o.feedforward = ff;
  if (d.scheme == Scheme::kPositionVelocityAcceleration) o.svf = SvfDesign::from_bandwidth(200.0, 1.0);
  const ServoConfigResult<S> r = make_servo_config<S>(d, o);
  EXPECT_TRUE(r.ok()) << r.field;
  return r.config;
}

// L1 norm of the sampled response of theta to a one-sample unit pulse on theta_i (float loop).
double l1_gain_theta_i_to_theta(const Design& d) {
  const ServoConfig<D> c = scheme_config<D>(d, false);
  const test::Motor m{d.k_m, d.T_m_s, 5.0};
  const double delta = 1e-3;
  const auto base = test::run_servo<D>(c, m, 1e-3, 10.0, [](double) { return test::RefSample{}; },
                                       [](double) { return 0.0; });
  const auto pulse = test::run_servo<D>(
      c, m, 1e-3, 10.0,
      [&](double t) { return test::RefSample{std::fabs(t - 0.1) < 1e-9 ? delta / d.k_TP : 0.0, 0, 0, 0}; },
      [](double) { return 0.0; });
  double l1 = 0;
  for (size_t i = 0; i < base.t_s.size(); ++i) l1 += std::fabs(pulse.theta_rad[i] - base.theta_rad[i]) / delta;
  return l1;
}

// Every rounding of the fixed law, expressed as an equivalent error on the position loop's
// input e_P: angle roundings directly, rate roundings through 1/K_P, acceleration roundings
// through 1/(K_P K_V), voltage roundings through the inmost PI's proportional gain back to
// e_P, and the feedforward input conversions through their coefficients. Counts are upper
// bounds of the roundings per sample at each point.
double equivalent_position_error(const Design& d, bool ff) {
  const double la = F::angle::lsb(), lr = F::rate::lsb(), lacc = F::accel::lsb(),
               lj = F::jerk::lsb(), lv = F::volt::lsb();
  const FeedforwardDesign f = feedforward_design(d);
  double e = 6 * la / 2;  // theta_d, theta conversions; k_TP theta, c0 theta_d products; sums
  if (ff) e += 4 * la / 2 + std::fabs(f.c1) * lr / 2 + std::fabs(f.c2) * lacc / 2 + std::fabs(f.c3) * lj / 2;
  switch (d.scheme) {
    case Scheme::kPosition: e += 4 * lv / 2 / (d.K_P * d.T_P_s); break;
    case Scheme::kPositionVelocity:
      e += 4 * lr / 2 / d.K_P + 4 * lv / 2 / (d.K_P * d.K_V * d.T_V_s);
      break;
    case Scheme::kPositionVelocityAcceleration: {
      // The filter's own roundings (state in Q formats, a stable filter): bounded by the
      // sum of its impulse response, about 1/(1 - exp(-zeta_f w_nf T)) samples deep.
      const double depth = 1.0 / (1.0 - std::exp(-200.0 * 1e-3));
      const double w2 = 200.0 * 200.0, k1 = 2 * 200.0;
      const double lf = F::angle_fine::lsb();
      const double acc_err = depth * (w2 * 3 * lf + k1 * 3 * lr / 2) + w2 * la / 2 + 3 * lacc / 2;
      e += 4 * lr / 2 / d.K_P + acc_err * d.k_TA / (d.K_P * d.K_V) +
           4 * lv / 2 / (d.K_P * d.K_V * d.K_A * d.T_A_s);
      break;
    }
  }
  return e;
}

// The fixed build against the float reference on the same closed-loop run (fine plant,
// quintic trajectory, feedforward on and off, a disturbance step): the trajectories agree
// within 2 x (equivalent rounding error) x (L1 gain of the loop) at every sample.
TEST(FixedPoint, FixedLawTracksItsFloatTwinWithinTheBoundOfItsQFormats) {
  trajectory::Quintic<double> q;
  ASSERT_EQ(trajectory::Quintic<double>::make(0.0, 50.0, 0.1, 1.0, q), trajectory::Status::kOk);
  const test::RefFn ref = [&](double t) {
    const auto x = q.at(t);
    return test::RefSample{x.q, x.qd, x.qdd, x.qddd};
  };
  const test::DistFn dist = [](double t) { return t > 1.3 ? 0.5 : 0.0; };
  for (Scheme s : {Scheme::kPosition, Scheme::kPositionVelocity, Scheme::kPositionVelocityAcceleration}) {
    const Design d = scheme_design(s);
    const double l1 = l1_gain_theta_i_to_theta(d);
    for (bool ff : {false, true}) {
      const test::Motor m{d.k_m, d.T_m_s, 5.0};
      const auto a = test::run_servo<D>(scheme_config<D>(d, ff), m, 1e-3, 2.0, ref, dist);
      const auto b = test::run_servo<F>(scheme_config<F>(d, ff), m, 1e-3, 2.0, ref, dist);
      double worst = 0;
      for (size_t i = 0; i < a.t_s.size(); ++i) worst = std::fmax(worst, std::fabs(a.theta_rad[i] - b.theta_rad[i]));
      const double bound = 2.0 * equivalent_position_error(d, ff) * l1;
      EXPECT_LT(worst, bound) << "scheme " << static_cast<int>(s) << " ff " << ff;
      // The bound means something: below 10 encoder counts of 4096 per turn (1.5e-2 rad).
      EXPECT_LT(bound, 1.5e-3) << "bound too loose to mean anything";
      std::printf("scheme %d ff %d: |fixed - float| max %.3g rad, bound %.3g rad (L1 %.2f)\n",
                  static_cast<int>(s), ff, worst, bound, l1);
    }
  }
}

// Extreme inputs: far beyond every range, the output saturates with the right sign; nothing
// wraps to the opposite rail.
TEST(FixedPoint, ExtremeInputsSaturateTheOutputWithTheRightSign) {
  for (Scheme s : {Scheme::kPosition, Scheme::kPositionVelocity, Scheme::kPositionVelocityAcceleration}) {
    const Design d = scheme_design(s);
    const ServoConfig<F> c = scheme_config<F>(d, true);
    for (int sign : {+1, -1}) {
      ServoState<F> st;
      servo_reset(c, st, F::angle{}, F::volt{});
      ServoInput<F> in;
      in.ref.theta_d_rad = sign > 0 ? F::angle::max() : F::angle::min();
      in.ref.theta_dot_d_rad_s = sign > 0 ? F::rate::max() : F::rate::min();
      in.ref.theta_ddot_d_rad_s2 = sign > 0 ? F::accel::max() : F::accel::min();
      in.ref.theta_dddot_d_rad_s3 = sign > 0 ? F::jerk::max() : F::jerk::min();
      in.theta_rad = sign > 0 ? F::angle::min() : F::angle::max();
      in.theta_dot_rad_s = sign > 0 ? F::rate::min() : F::rate::max();
      for (int k = 0; k < 5000; ++k) {
        const ServoOutput<F> o = servo_apply(c, st, in);
        ASSERT_NEAR(o.v_c_V.to_double(), sign * 1000.0, 1e-5) << "scheme " << static_cast<int>(s) << " tick " << k;
        ASSERT_TRUE(o.saturated);
      }
    }
  }
}

}  // namespace
