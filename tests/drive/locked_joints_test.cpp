// Plant::set_locked_joints: held joints stay exactly still, the driven ones follow the rows of
// (1) with the held joints fixed, and mask 0 is the free arm bit for bit.
#include <gtest/gtest.h>

#include <random>

#include "dservo/app/alloc_count.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/plant.hpp"

using namespace dservo::sim;

namespace {
ArmModel model(const char* file) {
  return load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/" + file);
}
}  // namespace

TEST(LockedJoints, MaskZeroIsTheFreeArmBitForBit) {
  Plant a(model("textbook-2link.yaml")), b(model("textbook-2link.yaml"));
  b.set_locked_joints(0);
  JointVector q0(2), v(2);
  q0 << 0.3, -0.5;
  v << 40.0, -25.0;
  a.reset(q0, JointVector::Zero(2));
  b.reset(q0, JointVector::Zero(2));
  for (int k = 0; k < 200; ++k) {
    a.set_command_voltages(v);
    b.set_command_voltages(v);
    a.advance(0.001);
    b.advance(0.001);
  }
  EXPECT_EQ(a.true_state().q_rad, b.true_state().q_rad);
  EXPECT_EQ(a.true_state().qd_rad_s, b.true_state().qd_rad_s);
}

TEST(LockedJoints, HeldJointStaysExactlyStillWhateverItsMotorDoes) {
  Plant p(model("puma560.yaml"));
  p.set_locked_joints(0b010101);  // joints 1, 3, 5 held
  JointVector q0(6);
  q0 << 0.2, -0.4, 0.6, 0.1, -0.3, 0.5;
  p.reset(q0, JointVector::Zero(6));
  const auto counts0 = p.measure().encoder_counts;
  JointVector v = JointVector::Constant(6, 30.0);
  for (int k = 0; k < 300; ++k) {
    p.set_command_voltages(v);
    p.advance(0.001);
  }
  const TrueState& t = p.true_state();
  for (int i : {0, 2, 4}) {
    EXPECT_EQ(t.q_rad[i], q0[i]) << "joint " << i + 1;
    EXPECT_EQ(t.qd_rad_s[i], 0.0);
    EXPECT_EQ(t.qdd_rad_s2[i], 0.0);
    EXPECT_EQ(p.measure().encoder_counts[i], counts0[i]);
  }
  for (int i : {1, 3, 5}) EXPECT_GT(std::abs(t.q_rad[i] - q0[i]), 1e-3) << "joint " << i + 1;
}

// The constrained solution is the full model's motion with brake torques on the held joints
// only: q̈ = (q̈_d, 0) put into the full inverse dynamics gives back the motor torques of the
// driven joints exactly.
TEST(LockedJoints, AccelerationSatisfiesTheFullModelWithBrakeTorquesOnlyOnHeldJoints) {
  const ArmModel m = model("puma560.yaml");
  const Dynamics full(m, RotorTerms::kIncluded);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::uint32_t mask : {0b000001u, 0b100010u, 0b011100u, 0b111110u}) {
    Plant p(m);
    p.set_locked_joints(mask);
    Plant free_plant(m);
    for (int trial = 0; trial < 20; ++trial) {
      JointVector q(6), qd(6), v(6);
      for (int i = 0; i < 6; ++i) {
        q[i] = u(rng);
        qd[i] = ((mask >> i) & 1u) ? 0.0 : 2.0 * u(rng);
        v[i] = 50.0 * u(rng);
      }
      p.reset(q, qd);
      p.set_command_voltages(v);
      JointVector qdd(6);
      p.acceleration(q, qd, qdd);
      // Motor torques at this state, from the free plant's electrical model.
      free_plant.reset(q, qd);
      free_plant.set_command_voltages(v);
      free_plant.advance(1e-12);  // samples the electrical state at (q, qd)
      const JointVector tau_motor = free_plant.true_state().tau_joint_Nm;
      JointVector tau(6);
      full.inverse_dynamics(q, qd, qdd, tau);
      for (int i = 0; i < 6; ++i) {
        if ((mask >> i) & 1u) {
          EXPECT_EQ(qdd[i], 0.0);
        } else {
          EXPECT_NEAR(tau[i], tau_motor[i], 1e-6 * (1.0 + std::abs(tau_motor[i])))
              << "mask " << mask << " joint " << i + 1;
        }
      }
    }
  }
}

// Two-link arm, elbow held: the shoulder alone must follow the one-degree-of-freedom equation
// B_11 q̈_1 = τ_1 − (C q̇)_1 − g_1 with the elbow fixed, integrated here on its own.
TEST(LockedJoints, ShoulderWithElbowHeldMatchesTheOneJointEquation) {
  const ArmModel m = model("textbook-2link.yaml");
  Plant p(m);
  p.set_locked_joints(0b10);
  JointVector q0(2);
  q0 << -0.4, 0.7;
  p.reset(q0, JointVector::Zero(2));
  const Dynamics dyn(m, RotorTerms::kIncluded);
  const Drive& d = m.joints[0].drive;
  const double v_c = 120.0;
  auto f = [&](double q1, double qd1) {
    JointVector q(2), qd(2), c(2), g(2);
    q << q1, q0[1];
    qd << qd1, 0.0;
    JointMatrix B;
    dyn.terms(q, qd, B, c, g);
    const double w = d.gear_ratio * qd1;
    const double i = (d.G_v * v_c - d.k_v_V_s_rad * w) / d.R_a_ohm;
    const double tau = d.gear_ratio * (d.k_t_Nm_A * i - d.viscous_Nm_s_rad * w);
    return (tau - c[0] - g[0]) / B(0, 0);
  };
  double x = q0[0], xd = 0.0;
  const double h = 1e-5;
  JointVector v(2);
  v << v_c, 500.0;
  for (int k = 0; k < 200; ++k) {
    p.set_command_voltages(v);
    p.advance(0.001);
    for (int s = 0; s < 100; ++s) {  // RK4 with a 100x finer step
      const double k1v = f(x, xd), k1x = xd;
      const double k2v = f(x + h / 2 * k1x, xd + h / 2 * k1v), k2x = xd + h / 2 * k1v;
      const double k3v = f(x + h / 2 * k2x, xd + h / 2 * k2v), k3x = xd + h / 2 * k2v;
      const double k4v = f(x + h * k3x, xd + h * k3v), k4x = xd + h * k3v;
      x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
      xd += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
  }
  EXPECT_NEAR(p.true_state().q_rad[0], x, 1e-7);
  EXPECT_NEAR(p.true_state().qd_rad_s[0], xd, 1e-5);
  EXPECT_EQ(p.true_state().q_rad[1], q0[1]);
  EXPECT_GT(std::abs(x - q0[0]), 0.01) << "the shoulder did move";
}

TEST(LockedJoints, AdvanceWithHeldJointsDoesNotAllocate) {
  Plant p(model("puma560.yaml"));
  p.set_locked_joints(0b101010);
  const JointVector v = JointVector::Constant(6, 10.0);
  dservo::alloc_count::Window allocations;
  allocations.start();
  for (int k = 0; k < 50; ++k) {
    p.set_command_voltages(v);
    p.advance(0.001);
  }
  allocations.stop();
  EXPECT_EQ(allocations.count(), 0);
}
