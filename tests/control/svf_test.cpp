// The state variable filter of Fig. 7.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>

#include "dservo/control/svf.hpp"

namespace {

using namespace dservo::control;
using S = FloatScalars<double>;

TEST(StateVariableFilter, GainsGiveThePapersNaturalFrequencyAndDamping) {
  const SvfDesign d{40.0, 250.0};  // k1, k2
  EXPECT_NEAR(d.omega_nf_rad_s(), std::sqrt(40.0 * 250.0), 1e-9);
  EXPECT_NEAR(d.zeta_f(), 0.5 * std::sqrt(40.0 / 250.0), 1e-12);
  const SvfDesign b = SvfDesign::from_bandwidth(300.0, 0.7);
  EXPECT_NEAR(b.omega_nf_rad_s(), 300.0, 1e-9);
  EXPECT_NEAR(b.zeta_f(), 0.7, 1e-12);
}

// A sinusoid a decade below omega_nf: the reconstructed acceleration has, in steady state,
// the amplitude and phase of H(jw) = w_nf^2/(w_nf^2 - w^2 + 2 j zeta_f w_nf w) times the true
// acceleration, within 1% of its amplitude; and it is within |1 - H(jw)| + 1% of the true
// acceleration. The 1%: the filter sees the samples joined by straight lines, whose chords lie
// below the arc by (w T)^2/12 of the amplitude on average; w_nf^2 (theta - theta_f) scales
// that by (w_nf/w)^2, so the acceleration is low by (w_nf T)^2/12 = 0.75% here.
TEST(StateVariableFilter, ReconstructsAccelerationOfASinusoidADecadeBelowItsBandwidth) {
  const double wnf = 300.0, zf = 0.7, T = 1e-3, w = wnf / 10.0, A = 2.0;
  const SvfConfig<S> c = make_svf_config<S>(SvfDesign::from_bandwidth(wnf, zf), T);
  SvfState<S> st;
  svf_reset(st, 0.0);
  const std::complex<double> H = wnf * wnf / std::complex<double>(wnf * wnf - w * w, 2 * zf * wnf * w);
  const double H_err = std::abs(1.0 - H);
  double worst_vs_H = 0, worst_vs_true = 0, worst_vel = 0;
  for (int k = 0; k < 3000; ++k) {
    const double t = k * T;
    const SvfOutput<S> o = svf_apply(c, st, A * std::sin(w * t));
    if (t < 1.0) continue;  // past the transient (decays as exp(-zeta_f w_nf t))
    const double acc_true = -A * w * w * std::sin(w * t);
    const double acc_H = -A * w * w * std::abs(H) * std::sin(w * t + std::arg(H));
    const double vel_H = A * w * std::abs(H) * std::cos(w * t + std::arg(H));
    worst_vs_H = std::fmax(worst_vs_H, std::fabs(o.theta_ddot_rad_s2 - acc_H));
    worst_vs_true = std::fmax(worst_vs_true, std::fabs(o.theta_ddot_rad_s2 - acc_true));
    worst_vel = std::fmax(worst_vel, std::fabs(o.theta_dot_rad_s - vel_H));
  }
  const double amp = A * w * w;
  const double chord = (wnf * T) * (wnf * T) / 12.0;
  EXPECT_LT(worst_vs_H, (chord + 0.0025) * amp);
  EXPECT_LT(worst_vel, 0.005 * A * w);
  EXPECT_LT(worst_vs_true, (H_err + chord + 0.0025) * amp);
  EXPECT_GT(worst_vs_true, 0.5 * H_err * amp);  // the lag is real, not hidden
}

TEST(StateVariableFilter, ConstantInputGivesZeroVelocityAndAcceleration) {
  const SvfConfig<S> c = make_svf_config<S>(SvfDesign::from_bandwidth(500.0, 0.7), 1e-3);
  SvfState<S> st;
  svf_reset(st, 0.0);
  SvfOutput<S> o;
  for (int k = 0; k < 2000; ++k) o = svf_apply(c, st, 3.0);
  EXPECT_NEAR(o.theta_rad, 3.0, 1e-9);
  EXPECT_NEAR(o.theta_dot_rad_s, 0.0, 1e-9);
  EXPECT_NEAR(o.theta_ddot_rad_s2, 0.0, 1e-6);
}

// The discretisation is exact for a ramp: velocity settles to the slope, acceleration to 0.
TEST(StateVariableFilter, RampIsTrackedExactlyAtTheSamples) {
  const SvfConfig<S> c = make_svf_config<S>(SvfDesign::from_bandwidth(400.0, 1.0), 1e-3);
  SvfState<S> st;
  svf_reset(st, 0.0);
  SvfOutput<S> o;
  for (int k = 0; k < 1000; ++k) o = svf_apply(c, st, 0.5 * k * 1e-3);
  EXPECT_NEAR(o.theta_dot_rad_s, 0.5, 1e-9);
  EXPECT_NEAR(o.theta_ddot_rad_s2, 0.0, 1e-6);
  // Continuous filter's ramp lag: 2 zeta/w_nf times the slope.
  EXPECT_NEAR(0.5 * 999e-3 - o.theta_rad, 0.5 * 2.0 * 1.0 / 400.0, 1e-9);
}

}  // namespace
