// Gain design (15)-(16), (24)-(26) and its predictions; the PI's anti-windup and bumpless
// start; the tick allocates nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dservo/app/alloc_count.hpp"
#include "motor_loop.hpp"

namespace {
// Every heap allocation in this test binary is counted (dservo_alloc_count).
long allocations() { return dservo::alloc_count::total(); }
}  // namespace

namespace {

using namespace dservo;
using namespace dservo::control;

// The textbook two-link arm's drive (R_a 10, k_t 2, k_v 2, I_m 0.01, k_r 100).
MotorData textbook_drive(double b_avg) { return MotorData{10.0, 2.0, 2.0, 0.01, 100.0, b_avg, 1.0}; }

TEST(Design, MotorConstantsFollowSection3) {
  DesignSpec sp;
  sp.omega_n_rad_s = 5;
  sp.zeta = 0.5;
  const DesignResult r = design_gains(textbook_drive(50.0), sp);
  ASSERT_TRUE(r.ok());
  EXPECT_DOUBLE_EQ(r.design.I_T_kg_m2, 0.01 + 50.0 / 1e4);
  EXPECT_DOUBLE_EQ(r.design.k_m, 0.5);
  EXPECT_DOUBLE_EQ(r.design.T_m_s, 10.0 * 0.015 / (2.0 * 2.0));
}

// Cases A and B of the textbook's scheme-2 controller (README.md, "Scenarios"): with unit
// transducer constants on motor-side quantities, (15)-(16) give K_V = 10, K_P = 5 and
// K_V = 32, K_P = 6.25.
TEST(Design, Scheme2GainsReproduceTheTextbookCasesAAndB) {
  DesignSpec a;
  a.omega_n_rad_s = 5;
  a.zeta = 0.5;
  const DesignResult ra = design_gains(textbook_drive(50.0), a);
  ASSERT_TRUE(ra.ok());
  EXPECT_DOUBLE_EQ(ra.design.K_V, 10.0);
  EXPECT_DOUBLE_EQ(ra.design.K_P, 5.0);
  EXPECT_DOUBLE_EQ(ra.design.T_V_s, ra.design.T_m_s);
  DesignSpec b;
  b.omega_n_rad_s = 10;
  b.zeta = 0.8;
  const DesignResult rb = design_gains(textbook_drive(50.0), b);
  ASSERT_TRUE(rb.ok());
  EXPECT_DOUBLE_EQ(rb.design.K_V, 32.0);
  EXPECT_DOUBLE_EQ(rb.design.K_P, 6.25);
  EXPECT_DOUBLE_EQ(rb.design.X_R, rb.design.K_P * rb.design.K_V);  // (18)
  EXPECT_DOUBLE_EQ(rb.design.T_R_s, std::fmax(rb.design.T_m_s, 1.0 / 8.0));  // (19)
}

TEST(Design, Scheme3SatisfiesEquations24To26) {
  DesignSpec sp;
  sp.scheme = Scheme::kPositionVelocityAcceleration;
  sp.omega_n_rad_s = 10;
  sp.zeta = 0.7;
  sp.X_R = 5000;
  sp.k_TP = 2;
  sp.k_TV = 0.5;
  sp.k_TA = 0.1;
  const DesignResult r = design_gains(textbook_drive(100.0), sp);
  ASSERT_TRUE(r.ok());
  const Design& d = r.design;
  EXPECT_NEAR(2 * d.K_P * d.k_TP / d.k_TV, d.omega_n_rad_s / d.zeta, 1e-12);                  // (24)
  EXPECT_NEAR(1 + d.k_m * d.K_A * d.k_TA, d.k_m * d.X_R / (d.omega_n_rad_s * d.omega_n_rad_s), 1e-12);  // (25)
  EXPECT_NEAR(d.K_P * d.k_TP * d.K_V * d.K_A, d.X_R, 1e-9);                                    // (26)
  EXPECT_DOUBLE_EQ(d.T_A_s, d.T_m_s);
  EXPECT_DOUBLE_EQ(d.T_R_s, std::fmax(d.T_A_s, 1.0 / 7.0));                                   // (23)
}

TEST(Design, Scheme1RefusesTpNotAboveTm) {
  DesignSpec sp;
  sp.scheme = Scheme::kPosition;
  sp.omega_n_rad_s = 10;
  sp.T_P_s = 0.01;  // T_m = 0.0375 s
  const DesignResult r = design_gains(textbook_drive(50.0), sp);
  EXPECT_EQ(r.status, DesignStatus::kUnstableTp);
  EXPECT_STREQ(r.field, "T_P_s");
  EXPECT_DOUBLE_EQ(r.lower, 0.0375);
  EXPECT_NE(std::string(r.why).find("Fig. 4a"), std::string::npos);
  sp.T_P_s = 0.0375;  // equal is refused too: (9) is then marginally stable at best
  EXPECT_EQ(design_gains(textbook_drive(50.0), sp).status, DesignStatus::kUnstableTp);
}

TEST(Design, Scheme1DominantPairHasTheRequestedNaturalFrequency) {
  DesignSpec sp;
  sp.scheme = Scheme::kPosition;
  sp.omega_n_rad_s = 30;
  sp.T_P_s = 1.0;
  const DesignResult r = design_gains(textbook_drive(50.0), sp);
  ASSERT_TRUE(r.ok());
  const Design& d = r.design;
  EXPECT_NEAR(d.omega_n_rad_s * d.omega_n_rad_s, d.k_m * d.K_P * d.k_TP * d.T_P_s / d.T_m_s, 1e-9);
  EXPECT_NEAR(d.zeta * d.omega_n_rad_s, 1.0 / (2 * d.T_m_s), 1e-9);
  EXPECT_DOUBLE_EQ(d.X_R, d.K_P * d.k_TP);  // (11)
  EXPECT_DOUBLE_EQ(d.T_R_s, d.T_P_s);       // (12)
  sp.zeta = 0.3;  // both given: refused
  EXPECT_EQ(design_gains(textbook_drive(50.0), sp).status, DesignStatus::kOverdetermined);
}

TEST(Design, BadInputsNameTheFieldAndRange) {
  DesignSpec sp;
  sp.omega_n_rad_s = 5;
  sp.zeta = 0.5;
  MotorData m = textbook_drive(50.0);
  m.R_a_ohm = -1;
  DesignResult r = design_gains(m, sp);
  EXPECT_EQ(r.status, DesignStatus::kBadValue);
  EXPECT_STREQ(r.field, "R_a_ohm");
  m = textbook_drive(50.0);
  m.k_t_Nm_A = std::nan("");
  EXPECT_STREQ(design_gains(m, sp).field, "k_t_Nm_A");
  sp.scheme = Scheme::kPositionVelocityAcceleration;
  sp.X_R = 10;  // below omega_n^2/k_m = 50
  r = design_gains(textbook_drive(50.0), sp);
  EXPECT_EQ(r.status, DesignStatus::kXrTooSmall);
  EXPECT_DOUBLE_EQ(r.lower, 50.0);
}

using D = FloatScalars<double>;

// Integrator clamping: during a long saturation the integrator stops at the headroom, so the
// output leaves the rail on the first sample the error changes sign.
TEST(Pi, IntegratorDoesNotWindUpWhileSaturated) {
  const PiConfig<D> c = make_pi_config<D>(10.0, 0.05, 1e-3, -10.0, 10.0);
  PiState<D> st;
  for (int k = 0; k < 10000; ++k) EXPECT_DOUBLE_EQ(pi_apply(c, st, 100.0, 0.0), 10.0);
  // It never grows past the headroom u_max - p (here negative), nor past where it started.
  EXPECT_LE(st.integral, std::fmax(0.0, 10.0 - 0.5 * 100.0) + 1e-9);
  const double u = pi_apply(c, st, -1.0, 0.0);
  EXPECT_LT(u, 10.0);
  // An unclamped integrator would hold 10 s * 10 * 100 = 1e4 V and stay on the rail for
  // thousands of samples.
}

TEST(Pi, MatchesKTimesOnePlusSTOverSInTheLinearRange) {
  const double K = 4.0, T = 0.2, Ts = 1e-3;
  const PiConfig<D> c = make_pi_config<D>(K, T, Ts, -1e9, 1e9);
  PiState<D> st;
  double integral = 0;
  for (int k = 0; k < 1000; ++k) {
    const double e = std::sin(0.01 * k);
    integral += K * Ts * e;  // backward Euler of K/s
    EXPECT_NEAR(pi_apply(c, st, e, 0.0), K * T * e + integral, 1e-9);
  }
}

TEST(Pi, BumplessStartHoldsTheInitialisedOutput) {
  const PiConfig<D> c = make_pi_config<D>(10.0, 0.05, 1e-3, -100.0, 100.0);
  PiState<D> st;
  pi_set_integral(st, 12.5);
  EXPECT_DOUBLE_EQ(pi_apply(c, st, 0.0, 0.0), 12.5);
}

TEST(Pi, BiasEntersBeforeSaturationAndLimitsTheIntegrator) {
  const PiConfig<D> c = make_pi_config<D>(10.0, 0.05, 1e-3, -10.0, 10.0);
  PiState<D> st;
  EXPECT_DOUBLE_EQ(pi_apply(c, st, 0.0, 8.0), 8.0);
  for (int k = 0; k < 5000; ++k) pi_apply(c, st, 1.0, 8.0);
  EXPECT_LE(st.integral, 2.0 - 0.5 + 1e-9);
}

// A tick of each scheme, float and fixed, makes no heap allocation.
template <class S>
long allocations_per_run(Scheme s) {
  DesignSpec sp;
  sp.scheme = s;
  sp.omega_n_rad_s = 10;
  sp.zeta = s == Scheme::kPosition ? 0.0 : 0.8;
  sp.T_P_s = 0.5;
  sp.X_R = 800;
  const Design d = design_gains(textbook_drive(100.0), sp).design;
  ServoOptions o;
  o.v_max_V = 100;
  o.svf = SvfDesign::from_bandwidth(200.0, 1.0);
  const ServoConfig<S> c = make_servo_config<S>(d, o).config;
  ServoState<S> st;
  servo_reset(c, st, typename S::angle{}, typename S::volt{});
  const ServoInput<S> in = test::make_input<S>(test::RefSample{1.0, 2.0, 3.0, 4.0}, 0.5, 0.1, 0.2);
  const long before = allocations();
  for (int k = 0; k < 1000; ++k) {
    const ServoOutput<S> out = servo_apply(c, st, in);
    if (!out.valid) return -1;
  }
  return allocations() - before;
}

TEST(NoAllocation, TickOfEverySchemeAllocatesNothing) {
  // The counter works: a vector allocates.
  const long before = allocations();
  { std::vector<int> v(10); (void)v; }
  ASSERT_GT(allocations(), before);
  for (Scheme s : {Scheme::kPosition, Scheme::kPositionVelocity, Scheme::kPositionVelocityAcceleration}) {
    EXPECT_EQ(allocations_per_run<FloatScalars<float>>(s), 0);
    EXPECT_EQ(allocations_per_run<FloatScalars<double>>(s), 0);
    EXPECT_EQ(allocations_per_run<FixedScalars>(s), 0);
  }
}

TEST(Servo, NonFiniteInputIsRejectedBeforeItReachesTheState) {
  DesignSpec sp;
  sp.omega_n_rad_s = 10;
  sp.zeta = 0.8;
  const Design d = design_gains(textbook_drive(100.0), sp).design;
  ServoOptions o;
  o.v_max_V = 100;
  const ServoConfig<D> c = make_servo_config<D>(d, o).config;
  ServoState<D> st;
  servo_reset(c, st, 0.0, 0.0);
  ServoInput<D> in = test::make_input<D>(test::RefSample{1.0, 0, 0, 0}, 0.0, 0.0, 0.0);
  servo_apply(c, st, in);
  const ServoState<D> before = st;
  in.theta_rad = std::nan("");
  const ServoOutput<D> o2 = servo_apply(c, st, in);
  EXPECT_FALSE(o2.valid);
  EXPECT_EQ(o2.v_c_V, 0.0);
  EXPECT_EQ(st.s2.pi.integral, before.s2.pi.integral);
}

TEST(Servo, ConfigurationRefusesBadPeriodLimitsAndMissingFilter) {
  DesignSpec sp;
  sp.scheme = Scheme::kPositionVelocityAcceleration;
  sp.omega_n_rad_s = 10;
  sp.zeta = 0.8;
  sp.X_R = 800;
  const Design d = design_gains(textbook_drive(100.0), sp).design;
  ServoOptions o;
  o.v_max_V = 100;
  EXPECT_EQ(make_servo_config<D>(d, o).status, ServoConfigStatus::kSvfMissing);
  o.svf = SvfDesign::from_bandwidth(200.0, 1.0);
  EXPECT_TRUE(make_servo_config<D>(d, o).ok());
  o.period_s = 0;
  EXPECT_EQ(make_servo_config<D>(d, o).status, ServoConfigStatus::kBadPeriod);
  o.period_s = 1e-3;
  o.v_max_V = -1;
  EXPECT_EQ(make_servo_config<D>(d, o).status, ServoConfigStatus::kBadLimit);
  o.v_max_V = 5000;  // beyond the fixed-point voltage range
  EXPECT_EQ(make_servo_config<FixedScalars>(d, o).status, ServoConfigStatus::kBadLimit);
}

}  // namespace
