// The plant: each motor against the analytic transfer function (8), the integrator against a
// fine-step reference, encoders, amplifier limits, payload change, the coupling torque (7)
// and the average inertia b̄.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dservo/sim/design.hpp"
#include "dservo/sim/plant.hpp"
#include "kdl_reference.hpp"
#include "reference_motion.hpp"

namespace dservo::sim {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// One joint, its link replaced by the constant inertia b̄ about the joint axis, gravity off:
// the "arm frozen" case of Fig. 2. Drive data of the textbook arm.
ArmModel single_joint(double b_bar_kg_m2, double F_m_Nm_s_rad) {
  ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  m.joints.resize(1);
  m.gravity_m_s2.setZero();
  Joint& j = m.joints[0];
  j.dh = DhParams{};
  j.q_min_rad = -100.0;
  j.q_max_rad = 100.0;
  j.link.mass_kg = 0.0;
  j.link.com_m.setZero();
  j.link.inertia_kg_m2 = b_bar_kg_m2 * Mat3::Identity();
  j.drive.viscous_Nm_s_rad = F_m_Nm_s_rad;
  j.drive.carrier_link = 0;
  return m;
}

// θ(t) for a step V of v_c at t = 0 from rest: θ̇ obeys
//   I_T θ̈ = k_t (G_v V − k_v θ̇)/R_a − F_m θ̇,
// so θ(s)/V(s) = K / (s (1 + s T)), K = (G_v k_t/R_a)/(k_t k_v/R_a + F_m),
// T = I_T/(k_t k_v/R_a + F_m); with F_m = 0 these are (8): K = G_v/k_v, T = R_a I_T/(k_v k_t).
void check_step_response(double F_m) {
  const double b_bar = 70.0;
  const ArmModel m = single_joint(b_bar, F_m);
  Plant plant(m, PlantConfig{10, 3, 1});
  const Drive& d = m.joints[0].drive;
  const double I_T = d.rotor_inertia_kg_m2 + b_bar / (d.gear_ratio * d.gear_ratio);
  const double damping = d.k_t_Nm_A * d.k_v_V_s_rad / d.R_a_ohm + F_m;
  const double K = d.G_v * d.k_t_Nm_A / d.R_a_ohm / damping;
  const double T = I_T / damping;
  if (F_m == 0.0) {
    EXPECT_DOUBLE_EQ(K, d.G_v / d.k_v_V_s_rad);
    const auto design = drive_design_data(m, 3);
    EXPECT_NEAR(design[0].T_m_s, T, 1e-15);
    EXPECT_DOUBLE_EQ(design[0].I_T_kg_m2, I_T);
  }
  const double V = 5.0;
  JointVector v(1);
  v << V;
  plant.set_command_voltages(v);
  double worst = 0, peak = 0;
  for (int k = 1; k <= 300; ++k) {  // 0.3 s = 7 T, at 1 ms
    plant.advance(1e-3);
    const double t = plant.time_s();
    const double theta = K * V * (t - T * (1.0 - std::exp(-t / T)));
    worst = std::max(worst, std::abs(plant.true_state().q_motor_rad[0] - theta));
    peak = std::max(peak, std::abs(theta));
  }
  // RK4 with h = 0.1 ms on T ≈ 43 ms: error ~ (h/T)^4, far below 1e-9 of the peak angle.
  EXPECT_LT(worst / peak, 1e-9);
}

TEST(Motor, StepResponseWithoutViscousFrictionIsTransferFunctionEq8) {
  check_step_response(0.0);
}

TEST(Motor, StepResponseWithViscousFrictionIsFirstOrderPlusIntegrator) {
  check_step_response(0.05);
}

// Fine-step reference: the same voltages, 200 RK4 sub-steps (5 µs) per 1 ms period; the
// default sub-step count (PlantConfig{}.substeps = 5, 200 µs) against it on the PUMA 560 with
// rotors (motions: tests/sim/reference_motion.hpp). Bounds are 2-3x the values measured on
// 2026-12-15 (printed below), in motor encoder counts, the resolution the firmware sees;
// host_sim/README.md has the table for other sub-step counts and how the default was chosen.
void expect_within(const char* what, const test::Deviation& d, double counts, double qd_rad_s) {
  std::printf(
      "integrator, %s: max |q - q_ref| = %.3g rad (%.3g counts), |qd - qd_ref| = %.3g rad/s\n",
      what, d.q_rad, d.motor_counts, d.qd_rad_s);
  ::testing::Test::RecordProperty(std::string(what) + "_counts", std::to_string(d.motor_counts));
  EXPECT_LT(d.motor_counts, counts) << what;
  EXPECT_LT(d.qd_rad_s, qd_rad_s) << what;
}

PlantConfig reference_config() {
  PlantConfig c;
  c.substeps = 200;
  return c;
}

// The default scenario's kind of motion (joints 1-3 on quintic moves near their speed limits,
// wrist held), 2 s: measured 1.6e-7 counts (9.5e-12 rad), 3.0e-9 rad/s.
TEST(Integrator, DefaultSubstepsMatchFineStepReferenceOnTheDefaultScenarioKindOfMotion) {
  const ArmModel m = load_model_file(test::model_path("puma560.yaml"));
  const test::MotionRecord coarse = test::scenario_motion(m, PlantConfig{});
  const test::MotionRecord fine = test::scenario_motion(m, reference_config());
  expect_within("scenario kind", test::deviation(m, coarse, fine), 5e-7, 1e-8);
  // the arm did make the moves
  EXPECT_NEAR(fine.q_rad.back()[0], 1.2, 1e-3);
  EXPECT_GT(fine.qd_rad_s[800].cwiseAbs().maxCoeff(), 1.0);
}

// All six joints driven: 3 V sinusoids of 2..7 Hz for 0.3 s, measured 8.4e-3 counts
// (6.9e-7 rad), 1.5e-5 rad/s; and the hardest of the six-joint motions the default was
// chosen on, 10 V (amplifier saturation) for 1 s, measured 0.041 counts (3.3e-6 rad),
// 2.6e-5 rad/s (4 sub-steps would give 0.117 counts there).
TEST(Integrator, DefaultSubstepsMatchFineStepReferenceWithAllSixJointsDriven) {
  const ArmModel m = load_model_file(test::model_path("puma560.yaml"));
  const test::MotionRecord coarse = test::sinusoid_motion(m, PlantConfig{});
  const test::MotionRecord fine = test::sinusoid_motion(m, reference_config());
  expect_within("six-joint sinusoids", test::deviation(m, coarse, fine), 0.02, 5e-5);
  EXPECT_GT((fine.q_rad.back() - fine.q_rad.front()).cwiseAbs().maxCoeff(), 1e-3);  // it moved
  const test::Sinusoids saturating{10.0, 2.0, 1.0};
  const test::MotionRecord hard = test::sinusoid_motion(m, PlantConfig{}, 1.0, saturating);
  const test::MotionRecord hard_ref = test::sinusoid_motion(m, reference_config(), 1.0, saturating);
  expect_within("saturating sinusoids", test::deviation(m, hard, hard_ref), 0.08, 8e-5);
}

TEST(Encoder, CountsAreFloorOfMotorAngleTimesCprOverTwoPi) {
  const std::int64_t cpr = 4096;
  const double count = kTwoPi / cpr;
  EXPECT_EQ(encoder_counts(0.0, cpr), 0);
  EXPECT_EQ(encoder_counts(0.5 * count, cpr), 0);
  EXPECT_EQ(encoder_counts(1.5 * count, cpr), 1);
  EXPECT_EQ(encoder_counts(-0.5 * count, cpr), -1);  // floor, not truncation
  EXPECT_EQ(encoder_counts(-1.5 * count, cpr), -2);
}

TEST(Encoder, CountsAreMultiTurnWithoutWrap) {
  const std::int64_t cpr = 1000;
  const double count = kTwoPi / cpr;
  EXPECT_EQ(encoder_counts((1000 * cpr + 0.5) * count, cpr), 1000 * cpr);  // 1000 turns
  const std::int64_t beyond_int32 = 3'000'000'000;
  EXPECT_EQ(encoder_counts((static_cast<double>(beyond_int32) + 0.5) * count, cpr), beyond_int32);
  EXPECT_EQ(encoder_counts(-(static_cast<double>(beyond_int32) - 0.5) * count, cpr), -beyond_int32);
}

TEST(Encoder, PlantReportsMotorSideCountsWithTheGearSign) {
  const ArmModel m = load_model_file(test::model_path("puma560.yaml"));
  Plant plant(m, PlantConfig{10, 3, 1});
  JointVector q(6);
  q << 0.3, 0.3, 0.3, 0.3, 0.3, 0.3;
  plant.reset(q, JointVector::Zero(6));
  for (int i = 0; i < 6; ++i) {
    const Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
    EXPECT_EQ(plant.measure().encoder_counts[i],
              static_cast<std::int64_t>(std::floor(d.gear_ratio * 0.3 * 1000 / kTwoPi)));
  }
  EXPECT_LT(plant.measure().encoder_counts[0], 0);  // k_r1 < 0: the motor turns the other way
}

TEST(Encoder, DifferentiatedVelocityIsCountDifferenceOverOnePeriod) {
  const ArmModel m = load_model_file(test::model_path("puma560.yaml"));
  Plant plant(m, PlantConfig{10, 3, 1});
  JointVector v = JointVector::Constant(6, 2.0);
  plant.set_command_voltages(v);
  std::int64_t prev = plant.measure().encoder_counts[5];
  double prev_angle = plant.true_state().q_motor_rad[5];
  for (int k = 0; k < 50; ++k) {
    plant.advance(1e-3);
    const std::int64_t now = plant.measure().encoder_counts[5];
    EXPECT_DOUBLE_EQ(plant.measure().motor_velocity_rad_s[5],
                     static_cast<double>(now - prev) * kTwoPi / 1000.0 / 1e-3);
    // within one count per period of the true mean velocity
    const double mean = (plant.true_state().q_motor_rad[5] - prev_angle) / 1e-3;
    EXPECT_LE(std::abs(plant.measure().motor_velocity_rad_s[5] - mean), kTwoPi / 1000 / 1e-3);
    prev = now;
    prev_angle = plant.true_state().q_motor_rad[5];
  }
  EXPECT_GT(std::abs(prev), 10);  // it moved
}

TEST(Tachometer, ReportsTheTrueMotorVelocityByDefault) {
  const ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  Plant plant(m, PlantConfig{10, 3, 1});
  JointVector v(2);
  v << 50.0, -30.0;
  plant.set_command_voltages(v);
  for (int k = 0; k < 20; ++k) plant.advance(1e-3);
  EXPECT_EQ(plant.measure().motor_velocity_rad_s, plant.true_state().qd_motor_rad_s);
  EXPECT_GT(std::abs(plant.measure().motor_velocity_rad_s[0]), 0.1);
}

TEST(Amplifier, SaturatesVoltageAndLimitsCurrent) {
  const ArmModel m = load_model_file(test::model_path("puma560.yaml"));
  Plant plant(m, PlantConfig{10, 3, 1});
  JointVector v = JointVector::Constant(6, 100.0);  // G_v v_c = 400 V > V_max = 40 V
  plant.set_command_voltages(v);
  plant.advance(1e-3);
  for (int i = 0; i < 6; ++i) {
    const Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
    EXPECT_DOUBLE_EQ(plant.true_state().v_a_V[i], d.V_max_V);
    // near stall (40 V / 1.6 ohm = 25 A wanted): the current limit holds
    EXPECT_DOUBLE_EQ(plant.true_state().current_A[i], d.I_max_A);
    EXPECT_DOUBLE_EQ(plant.measure().current_A[i], d.I_max_A);
  }
}

TEST(Payload, ChangeAtAGivenTimeTakesEffectThenAndNotBefore) {
  const ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  Plant with(m, PlantConfig{10, 3, 1});
  Plant without(m, PlantConfig{10, 3, 1});
  Payload p;
  p.mass_kg = 10.0;
  with.schedule_payload_change(0.0505, p);  // inside period 51, on a sub-step boundary
  int changed_in = -1;
  for (int k = 1; k <= 100; ++k) {
    with.advance(1e-3);
    without.advance(1e-3);
    if (with.true_state().payload_changed) changed_in = k;
    if (k <= 50) {
      ASSERT_EQ(with.true_state().q_rad, without.true_state().q_rad) << "period " << k;
    }
  }
  EXPECT_EQ(changed_in, 51);
  // Falling under gravity with 10 kg more at the tip: a different motion afterwards.
  EXPECT_GT((with.true_state().q_rad - without.true_state().q_rad).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(Payload, ModelFilePayloadEqualsTheSameMassAddedInCode) {
  const ArmModel loaded = load_model_file(test::model_path("textbook-2link-payload.yaml"));
  ArmModel bare = load_model_file(test::model_path("textbook-2link.yaml"));
  Dynamics a(loaded, RotorTerms::kIncluded);
  Dynamics b(bare, RotorTerms::kIncluded);
  Payload p;
  p.mass_kg = 10.0;
  b.set_payload(p);
  JointVector q(2);
  q << 0.4, -0.9;
  JointMatrix Ba, Bb;
  a.mass_matrix(q, Ba);
  b.mass_matrix(q, Bb);
  EXPECT_EQ(Ba, Bb);
  // the textbook's load: m_L = 10 kg at a2 = 1 m adds m_L (a1² + a2² + 2 a1 a2 c2) to b11
  Dynamics c(bare, RotorTerms::kIncluded);
  JointMatrix Bc;
  c.mass_matrix(q, Bc);
  EXPECT_NEAR(Ba(0, 0) - Bc(0, 0), 10.0 * (2.0 + 2.0 * std::cos(q[1])), 1e-11);
  EXPECT_NEAR(Ba(1, 1) - Bc(1, 1), 10.0, 1e-11);
}

// The motor equation of Fig. 2: k_t i − F_m θ̇ − friction = I_T θ̈ + d, θ = k_r q, with d of (7).
TEST(CouplingTorque, BalancesTheMotorEquationOfFig2) {
  for (const char* file : {"puma560.yaml", "textbook-2link-payload.yaml"}) {
    const ArmModel m = load_model_file(test::model_path(file));
    Plant plant(m, PlantConfig{10, 5, 1});
    JointVector v = JointVector::Constant(m.dof(), 3.0);
    plant.set_command_voltages(v);
    for (int k = 0; k < 30; ++k) plant.advance(1e-3);
    const TrueState& t = plant.true_state();
    const JointVector& b_bar = plant.average_inertia_kg_m2();
    double worst = 0, scale = 0;
    for (int i = 0; i < m.dof(); ++i) {
      const Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
      const double I_T = d.rotor_inertia_kg_m2 + b_bar[i] / (d.gear_ratio * d.gear_ratio);
      const double motor_side = t.tau_joint_Nm[i] / d.gear_ratio;  // k_t i − friction
      const double rhs = I_T * d.gear_ratio * t.qdd_rad_s2[i] + t.coupling_d_Nm[i];
      worst = std::max(worst, std::abs(motor_side - rhs));
      scale = std::max(scale, std::abs(motor_side));
    }
    EXPECT_LT(worst / scale, 1e-10) << file;
    EXPECT_GT(t.coupling_d_Nm.cwiseAbs().maxCoeff(), 0.0);
  }
}

// b̄_ii of the 2-link arm in closed form: b11 = const + 2 m_l2 a1 l2 cos q2, so
// b̄_11 = const + 2 m_l2 a1 l2 · mean(cos q2) and b̄_22 = I_l2 + m_l2 l2² (no k_r² I_m).
TEST(AverageInertia, TwoLinkMatchesTheAnalyticMeanOverTheJointRange) {
  ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  const double base = 10 + 50 * 0.25 + 10 + 50 * (1 + 0.25) + 0.01 + 5 * 1;
  JointVector b = average_inertia_kg_m2(m, 7);
  EXPECT_NEAR(b[0], base, 1e-10);  // mean of cos over [−π, π] is 0
  EXPECT_NEAR(b[1], 10 + 50 * 0.25, 1e-12);
  m.joints[1].q_min_rad = 0.0;
  m.joints[1].q_max_rad = kTwoPi / 4;
  b = average_inertia_kg_m2(m, 200);  // midpoint rule, error ~ 1e-6 here
  EXPECT_NEAR(b[0], base + 2 * 50 * 0.5 * (2.0 / (kTwoPi / 2)), 1e-4);
}

// The mean is kept per model (one run asks for it up to three times). What is kept must be
// the model's own: after a change to any number the mass matrix depends on, the result is the
// changed model's, as computed here independently (the same midpoint grid, B from
// arm_inertia), and the unchanged model gets its own result back bit for bit.
JointVector mean_diagonal(const ArmModel& m, int grid) {
  const Dynamics dyn(m, RotorTerms::kIncluded);
  const int n = m.dof();
  JointVector sum = JointVector::Zero(n), q = JointVector::Zero(n);
  JointMatrix B;
  long count = 0;
  std::vector<int> idx(static_cast<std::size_t>(n), 0);
  for (;;) {
    for (int j = 1; j < n; ++j) {
      const Joint& jt = m.joints[static_cast<std::size_t>(j)];
      q[j] = jt.q_min_rad + (idx[static_cast<std::size_t>(j)] + 0.5) * (jt.q_max_rad - jt.q_min_rad) / grid;
    }
    arm_inertia(dyn, m, q, B);
    sum += B.diagonal();
    ++count;
    int j = 1;
    while (j < n && ++idx[static_cast<std::size_t>(j)] == grid) idx[static_cast<std::size_t>(j++)] = 0;
    if (j >= n) break;
  }
  return sum / static_cast<double>(count);
}

TEST(AverageInertia, KeptPerModelAndNeverAnotherModels) {
  const ArmModel base = load_model_file(test::model_path("puma560.yaml"));
  const int grid = 3;
  const JointVector b0 = average_inertia_kg_m2(base, grid);
  EXPECT_LT((b0 - mean_diagonal(base, grid)).cwiseAbs().maxCoeff(), 1e-12 * b0.cwiseAbs().maxCoeff());
  struct Change {
    const char* what;
    void (*apply)(ArmModel&);
  };
  const Change changes[] = {
      {"link mass", [](ArmModel& m) { m.joints[3].link.mass_kg += 1.0; }},
      {"link centre of mass", [](ArmModel& m) { m.joints[2].link.com_m[0] += 0.05; }},
      {"link inertia", [](ArmModel& m) { m.joints[4].link.inertia_kg_m2(1, 1) += 0.01; }},
      {"rotor inertia", [](ArmModel& m) { m.joints[2].drive.rotor_inertia_kg_m2 *= 2.0; }},
      {"rotor transverse inertia", [](ArmModel& m) { m.joints[2].drive.rotor_transverse_inertia_kg_m2 += 1e-3; }},
      {"motor mass", [](ArmModel& m) { m.joints[3].drive.motor_mass_kg += 1.0; }},
      {"payload", [](ArmModel& m) { m.payload.mass_kg += 2.5; }},
      {"DH length", [](ArmModel& m) { m.joints[2].dh.a_m += 0.1; }},
      {"DH offset", [](ArmModel& m) { m.joints[1].dh.d_m += 0.1; }},
      {"joint range", [](ArmModel& m) { m.joints[2].q_max_rad -= 0.5; }},
  };
  for (const Change& c : changes) {
    ArmModel m = base;
    c.apply(m);
    const JointVector b = average_inertia_kg_m2(m, grid);
    const JointVector truth = mean_diagonal(m, grid);
    EXPECT_LT((b - truth).cwiseAbs().maxCoeff(), 1e-12 * truth.cwiseAbs().maxCoeff()) << c.what;
    ASSERT_GT((truth - b0).cwiseAbs().maxCoeff(), 1e-9) << c.what << " does not change the mean";
    EXPECT_GT((b - b0).cwiseAbs().maxCoeff(), 1e-9) << c.what << ": the unchanged model's mean came back";
  }
  EXPECT_TRUE(average_inertia_kg_m2(base, grid) == b0);
  EXPECT_FALSE(average_inertia_kg_m2(base, grid + 1) == b0);
}

}  // namespace
}  // namespace dservo::sim
