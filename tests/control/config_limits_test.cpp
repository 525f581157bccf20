// The values a configuration converts: QGain saturates instead of casting beyond int64, the
// feedforward lag's coefficient stays in [0, 1) for every period and T_P, design_gains refuses
// results the firmware cannot realise, and make_servo_config refuses, per scalar set, every
// value that set cannot represent (naming it), before converting anything.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "dservo/control/servo.hpp"

namespace {

using namespace dservo::control;
using F = FixedScalars;
using D = FloatScalars<double>;
using Fl = FloatScalars<float>;

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(QGainLimits, BeyondTheExponentRangeSaturatesAndInfinityToo) {
  for (double g : {1e70, 1e200, 1.7e308, kInf}) {
    const QGain q = QGain::from_double(g);
    EXPECT_EQ(q.mant, INT32_MAX) << g;
    EXPECT_EQ(q.shift, -QGain::kMaxShift) << g;
    const QGain n = QGain::from_double(-g);
    EXPECT_EQ(n.mant, -INT32_MAX) << g;
  }
  // The largest value inside the range converts exactly (31 significant bits).
  const double top = QGain::max_value();
  EXPECT_NEAR(QGain::from_double(top).to_double() / top, 1.0, 1e-9);
  EXPECT_GT(top, 3.3e69);
  EXPECT_LT(top, 3.5e69);
  // Below the range: toward 0, never a wrong sign or a huge value.
  const QGain tiny = QGain::from_double(1e-80);
  EXPECT_GE(tiny.mant, 0);
  EXPECT_LT(std::fabs(tiny.to_double()), 1e-50);
}

TEST(FeedforwardLag, OneMinusExpIsAccurateAndBoundedForEveryRatio) {
  for (double x : {1e-9, 1e-4, 0.01, 0.3, 0.49, 0.5, 0.51, 1.0, 2.0, 10.0, 50.0, 1e3, 1e5, 1e300}) {
    const double a = one_minus_exp_neg(x);
    EXPECT_GE(a, 0.0) << x;
    EXPECT_LE(a, 1.0) << x;
    EXPECT_NEAR(a, -std::expm1(-x), 1e-13 * (1 + std::fabs(std::expm1(-x)))) << x;
  }
  EXPECT_EQ(one_minus_exp_neg(0.0), 0.0);
  EXPECT_EQ(one_minus_exp_neg(-1.0), 0.0);
  EXPECT_EQ(one_minus_exp_neg(std::nan("")), 0.0);
}

Design scheme1(double K_P, double T_P_s) {
  Design d;
  d.scheme = Scheme::kPosition;
  d.k_m = 0.5;
  d.T_m_s = 0.0375;
  d.K_P = K_P;
  d.T_P_s = T_P_s;
  d.k_TP = 1;
  return d;
}

ServoOptions options(double period_s) {
  ServoOptions o;
  o.period_s = period_s;
  o.v_max_V = 10;
  o.feedforward = true;
  return o;
}

// The configuration of the issue: scheme 1, K_P 1, T_P 1 us at 0.1 s. The old series for the
// lag coefficient gave about 7e53 and QGain's conversion then overflowed int64 (UB).
TEST(ServoConfigLimits, SchemeOneWithTpFarBelowThePeriodHasALagCoefficientBelowOne) {
  const auto r = make_servo_config<F>(scheme1(1, 1e-6), options(0.1));
  ASSERT_TRUE(r.ok()) << r.field;
  ASSERT_TRUE(r.config.ff.lag);
  const double alpha = r.config.ff.lag_alpha.to_double();
  EXPECT_GT(alpha, 0.999);
  EXPECT_LE(alpha, 1.0);
  const auto rd = make_servo_config<D>(scheme1(1, 1e-6), options(0.1));
  ASSERT_TRUE(rd.ok());
  EXPECT_NEAR(rd.config.ff.lag_alpha, 1.0, 1e-12);
}

TEST(ServoConfigLimits, GainsOutsideTheRealisableRangeAreRefusedInEverySet) {
  for (double K : {1e10, 1e300, kInf, -1.0, 0.0, std::nan("")}) {
    const Design d = scheme1(K, 1.0);
    EXPECT_FALSE(make_servo_config<F>(d, options(1e-3)).ok()) << K;
    EXPECT_FALSE(make_servo_config<Fl>(d, options(1e-3)).ok()) << K;
    const auto r = make_servo_config<D>(d, options(1e-3));
    EXPECT_FALSE(r.ok()) << K;
    EXPECT_EQ(std::string(r.field), "K_P");
  }
  Design d2 = scheme1(1, 1.0);
  d2.k_m = 0;  // the feedforward's c2 = 1/(k_m K_P) would be infinite
  const auto r = make_servo_config<F>(d2, options(1e-3));
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(std::string(r.field), "k_m");
}

// A derived value one set represents and another does not: the feedforward's c2 = 1/(k_m K_P)
// at k_m = 1e-40 is 1e40: fine in double and in QGain (up to 3.4e69), beyond float's margin
// (1e30); at k_m = 1e-75 it is beyond QGain's range too.
TEST(ServoConfigLimits, EachSetChecksTheValuesItConverts) {
  Design d = scheme1(1, 1.0);
  d.k_m = 1e-40;
  EXPECT_TRUE(make_servo_config<D>(d, options(1e-3)).ok());
  const auto rf = make_servo_config<Fl>(d, options(1e-3));
  EXPECT_FALSE(rf.ok());
  EXPECT_EQ(std::string(rf.field), "feedforward c2");
  EXPECT_TRUE(make_servo_config<F>(d, options(1e-3)).ok());  // 1e40 < 3.4e69: QGain holds it
  d.k_m = 1e-75;  // c2 = 1e75: beyond QGain's range, still a double
  EXPECT_TRUE(make_servo_config<D>(d, options(1e-3)).ok());
  const auto rq = make_servo_config<F>(d, options(1e-3));
  EXPECT_FALSE(rq.ok());
  EXPECT_EQ(std::string(rq.field), "feedforward c2");
}

TEST(ServoConfigLimits, FilterGainsMustBeFinite) {
  Design d = scheme1(1, 1.0);
  ServoOptions o = options(1e-3);
  o.svf.k1 = kInf;
  o.svf.k2 = 10;
  const auto r = make_servo_config<F>(d, o);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status, ServoConfigStatus::kBadSvf);
}

TEST(DesignLimits, NonFiniteOrUnrealisableResultsAreRefused) {
  MotorData m{10, 2, 2, 0.01, 100, 50};
  DesignSpec sp;
  sp.scheme = Scheme::kPositionVelocity;
  sp.omega_n_rad_s = 1e300;  // K_V = 2 zeta omega_n / k_m = 2e300, K_P = omega_n^2/... = inf
  sp.zeta = 0.5;
  DesignResult r = design_gains(m, sp);
  EXPECT_EQ(r.status, DesignStatus::kNotRealisable);
  EXPECT_EQ(std::string(r.field), "K_P");
  EXPECT_FALSE(std::isfinite(r.value));
  sp.omega_n_rad_s = 10;
  m.b_avg_kg_m2 = 1e308;  // T_m = 2.5e304 s
  r = design_gains(m, sp);
  EXPECT_EQ(r.status, DesignStatus::kNotRealisable);
  EXPECT_EQ(std::string(r.field), "T_m_s");
  m.b_avg_kg_m2 = 50;
  EXPECT_TRUE(design_gains(m, sp).ok());
}

}  // namespace

namespace {
// Found by tests/fuzz (fuzz_servo, regress-float-v-max-beyond-float): a limit of 1.2e297 V
// is finite in double but infinite in float, and the float law then put out NaN.
TEST(ServoConfigLimits, VoltageLimitMustBeRepresentableInTheSet) {
  ServoOptions o = options(1e-3);
  o.v_max_V = 1.2e297;
  const auto r = make_servo_config<Fl>(scheme1(1, 1.0), o);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status, ServoConfigStatus::kBadLimit);
  EXPECT_FALSE(make_servo_config<F>(scheme1(1, 1.0), o).ok());
  o.v_max_V = 1e200;  // a double still holds it with room for the products
  EXPECT_TRUE(make_servo_config<D>(scheme1(1, 1.0), o).ok());
  EXPECT_FALSE(make_servo_config<Fl>(scheme1(1, 1.0), o).ok());
  o.v_max_V = 1e6;  // and float too
  EXPECT_TRUE(make_servo_config<Fl>(scheme1(1, 1.0), o).ok());
}
}  // namespace

namespace {
// Found by tests/fuzz (fuzz_servo, regress-svf-beyond-its-discretisation): k2 = 2.2e39 at
// 0.083 s is finite, but w2 T is beyond what scaling and squaring brings into the series'
// range, and the "discretised" filter diverged to NaN in double.
TEST(ServoConfigLimits, FilterWhoseDiscretisationFailsIsRefused) {
  ServoOptions o = options(0.0831987);
  o.svf.k1 = 1.06585;
  o.svf.k2 = 2.21184e39;
  const auto r = make_servo_config<D>(scheme1(1, 1.0), o);
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status, ServoConfigStatus::kBadSvf);
  EXPECT_EQ(std::string(r.field), "svf discretisation");
  o.svf = SvfDesign::from_bandwidth(200, 1.0);  // a designed filter still passes
  o.period_s = 1e-3;
  EXPECT_TRUE(make_servo_config<D>(scheme1(1, 1.0), o).ok());
  EXPECT_TRUE(make_servo_config<F>(scheme1(1, 1.0), o).ok());
}
}  // namespace
