// The three schemes of section 3 closed around the motor G(s) = k_m/(s(1 + s T_m)) of (8),
// simulated finely (RK4 at 1/100 of the control period, see motor_loop.hpp), against the
// paper's closed-loop transfer functions and its predictions X_R and T_R.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "motor_loop.hpp"

namespace {

using namespace dservo;
using namespace dservo::control;
using S = FloatScalars<double>;

constexpr double kPeriod = 1e-3;

// Test motor: R_a = 10 ohm, k_t = 2 N m/A, k_v = 2 V s/rad (the textbook drive), so
// k_m = 0.5 and T_m = 2.5 I_T; b_avg = 100 kg m^2 at k_r = 100.
MotorData motor_with_Tm(double T_m) {
  const double I_T = T_m / 2.5;
  return MotorData{10.0, 2.0, 2.0, I_T - 0.01, 100.0, 100.0, 1.0};
}

Design design(Scheme s, const MotorData& m, double wn, double zeta, double xr = 0, double tp = 0,
              double ta = 0) {
  DesignSpec sp;
  sp.scheme = s;
  sp.omega_n_rad_s = wn;
  sp.zeta = zeta;
  sp.X_R = xr;
  sp.T_P_s = tp;
  sp.T_A_s = ta;
  const DesignResult r = design_gains(m, sp);
  EXPECT_TRUE(r.ok()) << r.field << ": " << r.why;
  return r.design;
}

ServoConfig<S> config(const Design& d, bool ff, double wnf = 0, double zf = 1.0) {
  ServoOptions o;
  o.period_s = kPeriod;
  o.v_max_V = 1e4;  // no saturation in these tests
  o.feedforward = ff;
  if (wnf > 0) o.svf = SvfDesign::from_bandwidth(wnf, zf);
  const ServoConfigResult<S> r = make_servo_config<S>(d, o);
  EXPECT_TRUE(r.ok()) << r.field;
  return r.config;
}

test::Motor motor(const Design& d) { return test::Motor{d.k_m, d.T_m_s, 10.0 / 2.0}; }

std::vector<double> poly_mul(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a.size() + b.size() - 1, 0.0);
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}
std::vector<double> poly_add(std::vector<double> a, std::vector<double> b) {
  if (a.size() < b.size()) std::swap(a, b);
  const size_t off = a.size() - b.size();
  for (size_t i = 0; i < b.size(); ++i) a[off + i] += b[i];
  return a;
}

// Characteristic polynomial of Fig. 3 for each scheme, derived from the block diagram:
// s^2 (1 + s T_m) + k_m C_A(s) s (...) etc. (highest power first).
std::vector<double> characteristic(const Design& d) {
  const double km = d.k_m;
  const std::vector<double> plant = {d.T_m_s, 1.0, 0.0, 0.0};  // s^2 (1 + s T_m)
  switch (d.scheme) {
    case Scheme::kPosition:  // + k_m K_P k_TP (1 + s T_P)
      return poly_add(plant, {km * d.K_P * d.k_TP * d.T_P_s, km * d.K_P * d.k_TP});
    case Scheme::kPositionVelocity:  // + k_m K_V (1 + s T_V)(k_TV s + K_P k_TP)
      return poly_add(plant, poly_mul({km * d.K_V * d.T_V_s, km * d.K_V},
                                      {d.k_TV, d.K_P * d.k_TP}));
    case Scheme::kPositionVelocityAcceleration:  // + k_m K_A (1 + s T_A)(k_TA s^2 + K_V k_TV s + K_V K_P k_TP)
      return poly_add(plant, poly_mul({km * d.K_A * d.T_A_s, km * d.K_A},
                                      {d.k_TA, d.K_V * d.k_TV, d.K_V * d.K_P * d.k_TP}));
  }
  return {};
}

// theta/theta_d with theta_i = k_TP theta_d: the numerator is the forward path.
std::vector<double> reference_numerator(const Design& d) {
  const double km = d.k_m;
  switch (d.scheme) {
    case Scheme::kPosition: return {km * d.K_P * d.k_TP * d.T_P_s, km * d.K_P * d.k_TP};
    case Scheme::kPositionVelocity: return poly_mul({km * d.K_V * d.T_V_s, km * d.K_V}, {d.K_P * d.k_TP});
    case Scheme::kPositionVelocityAcceleration:
      return poly_mul({km * d.K_A * d.T_A_s, km * d.K_A}, {d.K_V * d.K_P * d.k_TP});
  }
  return {};
}

// The paper's forms (9), (13), (20) as theta/theta_d polynomials: 1 / (1 + a1 s + a2 s^2 ...)
std::vector<double> paper_denominator(const Design& d) {
  const double kk = d.k_m * d.K_P * d.k_TP;
  switch (d.scheme) {
    case Scheme::kPosition:  // (9): 1 + s^2 (1 + s T_m) / (k_m K_P k_TP (1 + s T_P))
      return poly_add(poly_mul({d.T_m_s / kk, 1.0 / kk}, {1.0, 0.0, 0.0}), {d.T_P_s, 1.0});
    case Scheme::kPositionVelocity:  // (13)
      return {1.0 / (kk * d.K_V), d.k_TV / (d.K_P * d.k_TP), 1.0};
    case Scheme::kPositionVelocityAcceleration:  // (20)
      return {(1.0 + d.k_m * d.K_A * d.k_TA) / (kk * d.K_V * d.K_A), d.k_TV / (d.K_P * d.k_TP), 1.0};
  }
  return {};
}

void expect_step_matches(const Design& d, const ServoConfig<S>& c, double bound, double t_end) {
  const auto tr = test::run_servo<S>(
      c, motor(d), kPeriod, t_end,
      [](double t) { return test::RefSample{t > 0 ? 1.0 : 0.0, 0, 0, 0}; },
      [](double) { return 0.0; });
  const std::vector<double> num =
      d.scheme == Scheme::kPosition ? std::vector<double>{d.T_P_s, 1.0} : std::vector<double>{1.0};
  const std::vector<double> den = paper_denominator(d);
  double worst = 0;
  for (size_t i = 1; i < tr.t_s.size(); i += 5) {
    const double y = test::step_response(num, den, tr.t_s[i]);
    worst = std::max(worst, std::fabs(tr.theta_rad[i] - y));
  }
  EXPECT_LT(worst, bound) << "scheme " << static_cast<int>(d.scheme);
  EXPECT_NEAR(tr.theta_rad.back(), 1.0, 1e-3);
}

// Bound 1.5% of the step: the controller runs at 1 kHz with a zero-order hold, whose half-sample
// delay the continuous transfer functions do not have (measured 2026-12-14: scheme 1 1.00%,
// scheme 2 and 3 below 0.5%).
TEST(Schemes, Scheme1StepResponseMatchesTransferFunction9) {
  const Design d = design(Scheme::kPosition, motor_with_Tm(0.05), 20.0, 0.0, 0.0, 0.5);
  expect_step_matches(d, config(d, false), 0.015, 3.0);
}

TEST(Schemes, Scheme2StepResponseMatchesTransferFunction13) {
  const Design d = design(Scheme::kPositionVelocity, motor_with_Tm(0.05), 10.0, 0.8);
  expect_step_matches(d, config(d, false), 0.01, 2.0);
}

// Scheme 3 reconstructs the acceleration with the state variable filter (omega_nf = 20
// omega_n, zeta_f = 1), whose lag (20) leaves out: bound 2% of the step.
TEST(Schemes, Scheme3StepResponseMatchesTransferFunction20) {
  const Design d = design(Scheme::kPositionVelocityAcceleration, motor_with_Tm(0.05), 10.0, 0.8,
                          4.0 * 100.0 / 0.5);
  EXPECT_TRUE(d.tf_exact);
  expect_step_matches(d, config(d, false, 200.0), 0.02, 2.0);
}

// The paper's (9), (13), (20) are the block diagram's closed loops: same polynomials.
TEST(Schemes, PaperTransferFunctionsEqualTheBlockDiagramClosedLoops) {
  const MotorData m = motor_with_Tm(0.05);
  const Design ds[] = {design(Scheme::kPosition, m, 20.0, 0.0, 0.0, 0.5),
                       design(Scheme::kPositionVelocity, m, 10.0, 0.8),
                       design(Scheme::kPositionVelocityAcceleration, m, 10.0, 0.8, 800.0)};
  for (const Design& d : ds) {
    const auto ch = characteristic(d);
    const auto nu = reference_numerator(d);
    const std::vector<double> num = d.scheme == Scheme::kPosition ? std::vector<double>{d.T_P_s, 1.0}
                                                                  : std::vector<double>{1.0};
    for (double t : {0.05, 0.2, 0.5, 1.0}) {
      EXPECT_NEAR(test::step_response(nu, ch, t), test::step_response(num, paper_denominator(d), t),
                  1e-9);
    }
  }
}

struct DisturbanceRun {
  double peak = 0, final_abs = 0, recovery_s = 0;
  std::vector<double> t, theta;
};

DisturbanceRun disturbance_run(const Design& d, const ServoConfig<S>& c, double t_end,
                               double d0 = 1.0) {
  const double t_step = 0.1;
  const auto tr = test::run_servo<S>(
      c, motor(d), kPeriod, t_end, [](double) { return test::RefSample{}; },
      [=](double t) { return t >= t_step ? d0 : 0.0; });
  DisturbanceRun r;
  for (size_t i = 0; i < tr.t_s.size(); ++i) {
    if (tr.t_s[i] < t_step) continue;
    r.t.push_back(tr.t_s[i]);
    r.theta.push_back(tr.theta_rad[i]);
    r.peak = std::max(r.peak, std::fabs(tr.theta_rad[i]));
  }
  r.final_abs = std::fabs(r.theta.back());
  r.recovery_s = test::tail_time_constant(r.t, r.theta, 0.05, 5e-4);
  return r;
}

// The response to a step disturbance torque matches the block diagram's disturbance
// transfer function (10), (17), (21): theta(s) = -k_m Rd d0 / characteristic(s).
TEST(Schemes, StepDisturbanceResponseMatchesDisturbanceTransferFunctions) {
  const MotorData m = motor_with_Tm(0.05);
  const Design ds[] = {design(Scheme::kPosition, m, 20.0, 0.0, 0.0, 0.5),
                       design(Scheme::kPositionVelocity, m, 10.0, 0.8),
                       design(Scheme::kPositionVelocityAcceleration, m, 10.0, 0.8, 800.0)};
  for (const Design& d : ds) {
    const ServoConfig<S> c = config(d, false, d.scheme == Scheme::kPositionVelocityAcceleration ? 200.0 : 0.0);
    const DisturbanceRun r = disturbance_run(d, c, 3.0);
    const std::vector<double> num = {-d.k_m * 5.0, 0.0};  // s D(s), D = 1/s
    double worst = 0;
    for (size_t i = 0; i < r.t.size(); i += 5) {
      worst = std::max(worst, std::fabs(r.theta[i] - test::step_response(num, characteristic(d), r.t[i] - 0.1)));
    }
    // Schemes 1, 2: 3% of the peak (sampling). Scheme 3: 8%, the filter's lag at omega_nf =
    // 20 omega_n is in the acceleration loop, which (21) leaves out (measured 5.2%).
    const double bound = d.scheme == Scheme::kPositionVelocityAcceleration ? 0.08 : 0.03;
    EXPECT_LT(worst, bound * r.peak) << "scheme " << static_cast<int>(d.scheme);
  }
}

TEST(Schemes, StepDisturbanceLeavesNoSteadyStateError) {
  const MotorData m = motor_with_Tm(0.05);
  const Design ds[] = {design(Scheme::kPosition, m, 20.0, 0.0, 0.0, 0.5),
                       design(Scheme::kPositionVelocity, m, 10.0, 0.8),
                       design(Scheme::kPositionVelocityAcceleration, m, 10.0, 0.8, 800.0)};
  for (const Design& d : ds) {
    const ServoConfig<S> c = config(d, false, d.scheme == Scheme::kPositionVelocityAcceleration ? 200.0 : 0.0);
    const DisturbanceRun r = disturbance_run(d, c, 10.0 * d.T_R_s + 2.0);
    EXPECT_GT(r.peak, 1e-4);
    EXPECT_LT(r.final_abs, 1e-4 * r.peak) << "scheme " << static_cast<int>(d.scheme);
  }
}

// (21): with omega_n, zeta and T_A = T_m fixed, the disturbance response is proportional to
// 1/X_R, so doubling X_R halves the peak error.
TEST(Schemes, PeakDisturbanceErrorScalesAsOneOverXR) {
  const MotorData m = motor_with_Tm(0.05);
  double peaks[3] = {0, 0, 0};
  const double xr[3] = {800.0, 1600.0, 3200.0};
  for (int i = 0; i < 3; ++i) {
    const Design d = design(Scheme::kPositionVelocityAcceleration, m, 10.0, 0.8, xr[i]);
    EXPECT_DOUBLE_EQ(d.X_R, xr[i]);
    peaks[i] = disturbance_run(d, config(d, false, 200.0), 2.0).peak;
  }
  EXPECT_NEAR(peaks[0] * xr[0] / (peaks[1] * xr[1]), 1.0, 0.03);
  EXPECT_NEAR(peaks[0] * xr[0] / (peaks[2] * xr[2]), 1.0, 0.05);
  // And X_R is the rejection factor (21): peak of k_m Rd/X_R times the unit-gain response.
}

// The paper's ordering: with the same omega_n and zeta, scheme 3 (T_A < T_m) recovers faster
// than scheme 2 (limited by T_m), and scheme 2 faster than scheme 1 (limited by T_P >> T_m).
// A slow motor (T_m = 0.5 s > 1/(zeta omega_n) = 0.2 s) makes the three T_R differ:
// (12) T_P = 2.5 s, (19) T_m = 0.5 s, (23) max(T_A, 1/(zeta omega_n)) = 0.2 s.
// Measured: the time constant of the tail of the error (envelope from 5% to 0.05% of the peak).
// Each must lie within 35% of the paper's estimate (the estimates name the slowest pole; the
// measured tail also carries the neighbouring poles and, for scheme 3, the filter).
TEST(Schemes, Scheme3RecoversFasterThanScheme2FasterThanScheme1) {
  const MotorData m = motor_with_Tm(0.5);
  const double wn = 5.0, zeta = 1.0;
  const Design d1 = design(Scheme::kPosition, m, 0.0, 0.2, 0.0, 2.5);
  const Design d2 = design(Scheme::kPositionVelocity, m, wn, zeta);
  const Design d3 = design(Scheme::kPositionVelocityAcceleration, m, wn, zeta, 20.0 * wn * wn / 0.5,
                           0.0, 0.1);
  EXPECT_GT(d3.high_gain_ratio, 3.0);
  const DisturbanceRun r1 = disturbance_run(d1, config(d1, false), 40.0);
  const DisturbanceRun r2 = disturbance_run(d2, config(d2, false), 10.0);
  const DisturbanceRun r3 = disturbance_run(d3, config(d3, false, 50.0), 10.0);
  EXPECT_NEAR(r1.recovery_s / d1.T_R_s, 1.0, 0.35) << r1.recovery_s;
  EXPECT_NEAR(r2.recovery_s / d2.T_R_s, 1.0, 0.35) << r2.recovery_s;
  EXPECT_NEAR(r3.recovery_s / d3.T_R_s, 1.0, 0.35) << r3.recovery_s;
  EXPECT_LT(r3.recovery_s, r2.recovery_s);
  EXPECT_LT(r2.recovery_s, r1.recovery_s);
  EXPECT_LT(r3.peak, r2.peak);  // X_R (22) > X_R (18)
}

// Fig. 4a: with T_P < T_m the position loop is unstable whatever the gain.
TEST(Schemes, Scheme1WithTpBelowTmDiverges) {
  const MotorData m = motor_with_Tm(0.05);
  Design d = design(Scheme::kPosition, m, 20.0, 0.0, 0.0, 0.5);
  d.T_P_s = 0.02;  // bypass the design's refusal to show why it refuses
  const auto tr = test::run_servo<S>(config(d, false), motor(d), kPeriod, 20.0,
                                     [](double t) { return test::RefSample{t > 0 ? 0.01 : 0.0, 0, 0, 0}; },
                                     [](double) { return 0.0; });
  double early = 0, late = 0;
  for (size_t i = 0; i < tr.t_s.size(); ++i) {
    const double e = std::fabs(tr.theta_rad[i] - tr.theta_d_rad[i]);
    if (tr.t_s[i] < 2.0) early = std::max(early, e);
    if (tr.t_s[i] > 17.0) late = std::max(late, e);
  }
  EXPECT_GT(late, 100.0 * early);
  // And the stable counterpart with T_P > T_m settles.
  const Design ok = design(Scheme::kPosition, m, 20.0, 0.0, 0.0, 0.5);
  const auto tr2 = test::run_servo<S>(config(ok, false), motor(ok), kPeriod, 3.0,
                                      [](double t) { return test::RefSample{t > 0 ? 0.01 : 0.0, 0, 0, 0}; },
                                      [](double) { return 0.0; });
  EXPECT_NEAR(tr2.theta_rad.back(), 0.01, 1e-4);
}

}  // namespace
