// Two motions of the PUMA 560 plant for judging the integrator against a fine-step reference
// (tests/sim/plant_test.cpp asserts the default's bound; tests/bench/dynamics_bench.cpp
// tabulates error against cost for other sub-step counts):
//
//  - scenario_motion: the kind of motion of the default scenario
//    (host_sim/scenarios/puma560-scheme3-ff.yaml): joints 1-3 on quintic moves near their speed
//    limits (0 → 1.2, π/4 → π/4 + 0.8, −π/2 → −π/2 + 1.0 rad over 1.2 s from t = 0.2 s), the
//    wrist held by its brakes, 2 s at 1 ms. The voltages are the model's own computed-torque
//    feedforward through the motor equations at the middle of each period, plus a
//    proportional position loop of 20 rad/s on the true state at the period's start (smooth:
//    no encoder quantisation, so two runs differ by integration error alone).
//  - sinusoid_motion: sinusoidal voltages on all six joints from a bent pose (by default 3 V
//    of 2..7 Hz for 0.3 s; hard_sinusoids() lists harder ones, up to amplifier saturation).
//
// Both return the true state at the end of every period.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/plant.hpp"

namespace dservo::sim::test {

struct MotionRecord {
  std::vector<JointVector> q_rad, qd_rad_s;  ///< at the end of each period
  std::vector<JointVector> v_c_V;            ///< the voltages held over each period
};

struct Deviation {
  double q_rad = 0.0;         ///< max over periods and joints of |q − q_ref|
  double qd_rad_s = 0.0;      ///< max |q̇ − q̇_ref|
  double motor_counts = 0.0;  ///< max |k_r (q − q_ref)| cpr / 2π: the error in encoder counts
};

inline Deviation deviation(const ArmModel& m, const MotionRecord& a, const MotionRecord& ref) {
  Deviation d;
  for (std::size_t k = 0; k < ref.q_rad.size(); ++k) {
    for (int i = 0; i < m.dof(); ++i) {
      const Drive& dr = m.joints[static_cast<std::size_t>(i)].drive;
      const double e = std::abs(a.q_rad[k][i] - ref.q_rad[k][i]);
      d.q_rad = std::max(d.q_rad, e);
      d.qd_rad_s = std::max(d.qd_rad_s, std::abs(a.qd_rad_s[k][i] - ref.qd_rad_s[k][i]));
      d.motor_counts =
          std::max(d.motor_counts, e * std::abs(dr.gear_ratio) *
                                       static_cast<double>(dr.encoder_cpr) / 6.283185307179586);
    }
  }
  return d;
}

/// Quintic rest-to-rest move from q0 to q1 over [t0, t0 + T]: position, velocity, acceleration.
inline void quintic(double q0, double q1, double t0, double T, double t, double& q, double& qd,
                    double& qdd) {
  const double s = std::clamp((t - t0) / T, 0.0, 1.0);
  const double dq = q1 - q0;
  q = q0 + dq * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
  qd = dq / T * 30.0 * s * s * (1.0 - s) * (1.0 - s);
  qdd = dq / (T * T) * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s);
}

inline MotionRecord scenario_motion(const ArmModel& m, const PlantConfig& config,
                                    double duration_s = 2.0) {
  constexpr double kPi = 3.141592653589793;
  constexpr double kPeriod = 1e-3;
  constexpr double kLoop_rad_s = 20.0;
  const double q0[6] = {0.0, kPi / 4, -kPi / 2, 0.0, kPi / 4, 0.0};
  const double q1[3] = {1.2, kPi / 4 + 0.8, -kPi / 2 + 1.0};
  Plant plant(m, config);
  plant.set_locked_joints(0b111000u);
  JointVector start(6);
  for (int i = 0; i < 6; ++i) start[i] = q0[i];
  plant.reset(start, JointVector::Zero(6));
  const Dynamics dyn(m, RotorTerms::kIncluded);
  MotionRecord rec;
  const int periods = static_cast<int>(std::lround(duration_s / kPeriod));
  for (int k = 0; k < periods; ++k) {
    const double t0 = k * kPeriod, tm = t0 + 0.5 * kPeriod;
    JointVector q = start, qd = JointVector::Zero(6), qdd = JointVector::Zero(6);
    JointVector q_plan_t0 = start;
    for (int i = 0; i < 3; ++i) {
      quintic(q0[i], q1[i], 0.2, 1.2, tm, q[i], qd[i], qdd[i]);
      double qd_t0 = 0, qdd_t0 = 0;
      quintic(q0[i], q1[i], 0.2, 1.2, t0, q_plan_t0[i], qd_t0, qdd_t0);
    }
    JointVector tau(6);
    dyn.inverse_dynamics(q, qd, qdd, tau);
    JointVector v = JointVector::Zero(6);
    for (int i = 0; i < 3; ++i) {
      const Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
      const double w_m = d.gear_ratio * qd[i];
      const double friction =
          d.viscous_Nm_s_rad * w_m + std::tanh(w_m / d.coulomb_smoothing_rad_s) *
                                         (w_m > 0.0 ? d.coulomb_pos_Nm : d.coulomb_neg_Nm);
      const double current = (tau[i] / d.gear_ratio + friction) / d.k_t_Nm_A;
      const double v_a = d.R_a_ohm * current + d.k_v_V_s_rad * w_m;
      const double e = q_plan_t0[i] - plant.true_state().q_rad[i];
      v[i] = (v_a + d.k_v_V_s_rad * d.gear_ratio * kLoop_rad_s * e) / d.G_v;
    }
    plant.set_command_voltages(v);
    plant.advance(kPeriod);
    rec.v_c_V.push_back(v);
    rec.q_rad.push_back(plant.true_state().q_rad);
    rec.qd_rad_s.push_back(plant.true_state().qd_rad_s);
  }
  return rec;
}

/// Voltages amplitude_V sin(2π (base_hz + i) t + phase_step i) on joints i = 0..5.
struct Sinusoids {
  double amplitude_V = 3.0;
  double base_hz = 2.0;
  double phase_step_rad = 1.0;
};

inline MotionRecord sinusoid_motion(const ArmModel& m, const PlantConfig& config,
                                    double duration_s = 0.3, const Sinusoids& s = {}) {
  constexpr double kTwoPi = 6.283185307179586;
  Plant plant(m, config);
  JointVector q0(6);
  q0 << 0.1, 0.5, -1.0, 0.2, 0.4, -0.3;
  plant.reset(q0, JointVector::Zero(6));
  MotionRecord rec;
  const int periods = static_cast<int>(std::lround(duration_s / 1e-3));
  for (int k = 0; k < periods; ++k) {
    JointVector v(6);
    const double t = k * 1e-3;
    for (int i = 0; i < 6; ++i) {
      v[i] = s.amplitude_V * std::sin(kTwoPi * (s.base_hz + i) * t + s.phase_step_rad * i);
    }
    plant.set_command_voltages(v);
    plant.advance(1e-3);
    rec.v_c_V.push_back(v);
    rec.q_rad.push_back(plant.true_state().q_rad);
    rec.qd_rad_s.push_back(plant.true_state().qd_rad_s);
  }
  return rec;
}

/// Harder six-joint motions for the integrator's worst case, 1 s each: small to saturating
/// amplitudes (G_v = 4: 10 V is the amplifiers' 40 V limit), slow to fast.
inline std::vector<Sinusoids> hard_sinusoids() {
  return {{1.0, 2.0, 1.0}, {3.0, 2.0, 1.0}, {10.0, 2.0, 1.0},
          {3.0, 0.5, 2.0}, {3.0, 5.0, 3.0}, {6.0, 1.0, 4.0}};
}

}  // namespace dservo::sim::test
