// Holding brakes of the plant against analytic truth: stick below the holding torque, slip
// with the kinetic torque above it, delays in whole periods, and the shipped models' holding
// torques against the worst static gravity torque of their rated payload.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/plant.hpp"
#include "kdl_reference.hpp"

namespace dservo::sim {
namespace {

constexpr double kMass_kg = 10.0;
constexpr double kCom_m = 0.5;
constexpr double kIzz_kg_m2 = 0.1;
constexpr double kG_m_s2 = 9.81;

// One joint about the base z axis, gravity along −y of the base: a pendulum whose link
// (mass 10 kg, centre of mass 0.5 m out along the link's x axis) is horizontal at q = 0,
// where gravity pulls it with m g l = 49.05 N·m towards negative q. Rotor on the base, no
// friction, a back-EMF constant so small (1e-9 V s/rad) that the shorted armature's torque
// k_r² k_t k_v ω / R_a = 2e-8 N·m per rad/s is negligible.
ArmModel pendulum(double holding_Nm, bool gravity) {
  ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  m.joints.resize(1);
  m.gravity_m_s2 = gravity ? Vec3(0.0, -kG_m_s2, 0.0) : Vec3::Zero();
  Joint& j = m.joints[0];
  j.dh = DhParams{};
  j.q_min_rad = -100.0;
  j.q_max_rad = 100.0;
  j.link.mass_kg = kMass_kg;
  j.link.com_m = Vec3(kCom_m, 0.0, 0.0);
  j.link.inertia_kg_m2 = Mat3::Zero();
  j.link.inertia_kg_m2(2, 2) = kIzz_kg_m2;
  j.drive.gear_ratio = 10.0;
  j.drive.rotor_inertia_kg_m2 = 0.01;
  j.drive.viscous_Nm_s_rad = 0.0;
  j.drive.coulomb_pos_Nm = 0.0;
  j.drive.coulomb_neg_Nm = 0.0;
  j.drive.k_v_V_s_rad = 1e-9;
  j.drive.carrier_link = 0;
  j.brake.holding_torque_Nm = holding_Nm;
  j.brake.engage_delay_s = 0.020;
  j.brake.release_delay_s = 0.030;
  return m;
}

// Inertia about the joint: m l² + I_zz + k_r² I_m (the rotor on the base turns at k_r q̇).
double pendulum_inertia_kg_m2() {
  return kMass_kg * kCom_m * kCom_m + kIzz_kg_m2 + 10.0 * 10.0 * 0.01;
}

JointVector one(double x) {
  JointVector v(1);
  v << x;
  return v;
}

TEST(Brake, HoldsBelowHoldingTorque) {
  Plant plant(pendulum(60.0, true));  // 60 > m g l = 49.05 N·m
  plant.set_brakes(1u);
  plant.reset(one(0.0), one(0.0));
  EXPECT_NEAR(plant.true_state().brake_torque_Nm[0], kMass_kg * kG_m_s2 * kCom_m, 1e-9);
  for (int k = 0; k < 3000; ++k) {  // 3 s
    plant.advance(1e-3);
    ASSERT_NEAR(plant.true_state().q_rad[0], 0.0, 1e-12) << "cycle " << k;
    ASSERT_EQ(plant.true_state().qd_rad_s[0], 0.0);
  }
  EXPECT_EQ(plant.true_state().qdd_rad_s2[0], 0.0);
  // The same joint without its brake falls.
  plant.command_brakes(0u);
  for (int k = 0; k < 60; ++k) plant.advance(1e-3);
  EXPECT_LT(plant.true_state().q_rad[0], -1e-3);
}

TEST(Brake, SlipsAboveHoldingTorqueWithKineticTorque) {
  const double H = 40.0;  // below m g l: the brake cannot hold
  Plant plant(pendulum(H, true));
  plant.set_brakes(1u);
  plant.reset(one(0.0), one(0.0));
  // At q = 0 the net torque is −m g l; the brake takes H of it: q̈ = (−m g l + H) / I.
  const double a = (-kMass_kg * kG_m_s2 * kCom_m + H) / pendulum_inertia_kg_m2();
  EXPECT_NEAR(plant.true_state().qdd_rad_s2[0], a, 1e-12 * std::abs(a));
  EXPECT_NEAR(plant.true_state().brake_torque_Nm[0], H, 1e-12);
  for (int k = 0; k < 10; ++k) plant.advance(1e-3);
  // After 10 ms: q = a t²/2 (cos q stays 1 to 2e-8).
  const double t = 0.010;
  EXPECT_NEAR(plant.true_state().q_rad[0], 0.5 * a * t * t, 1e-6 * std::abs(0.5 * a * t * t));
  EXPECT_NEAR(plant.true_state().qd_rad_s[0], a * t, 1e-6 * std::abs(a * t));
  EXPECT_NEAR(plant.true_state().brake_torque_Nm[0], H, 1e-12);  // opposing q̇ < 0
}

TEST(Brake, KineticTorqueBringsAMovingJointToRest) {
  const double H = 5.0, w0 = 2.0;
  Plant plant(pendulum(H, false));
  plant.set_brakes(1u);
  plant.reset(one(0.0), one(w0));
  const double I = pendulum_inertia_kg_m2();
  const double t_stop = w0 * I / H;               // 1.44 s
  const double q_stop = w0 * w0 * I / (2.0 * H);  // 1.44 rad
  int k = 0;
  for (; k < 2000 && plant.true_state().qd_rad_s[0] != 0.0; ++k) plant.advance(1e-3);
  EXPECT_NEAR(k * 1e-3, t_stop, 1e-3 + 1e-9);
  // Constant deceleration: the stop inside its sub-step is exact; what is left is the
  // shorted armature's 2e-8 N·m per rad/s (about 1e-8 rad over the 1.44 rad).
  EXPECT_NEAR(plant.true_state().q_rad[0], q_stop, 5e-8);
  const double q_rest = plant.true_state().q_rad[0];
  for (int n = 0; n < 500; ++n) plant.advance(1e-3);
  EXPECT_EQ(plant.true_state().q_rad[0], q_rest);
  EXPECT_EQ(plant.true_state().qd_rad_s[0], 0.0);
}

TEST(Brake, EngageAndReleaseDelaysAreExactInPeriods) {
  // Gravity off, the joint turning at 1 rad/s; a holding torque so large that an engaged
  // brake stops it within one sub-step. Engage delay 20 ms, release delay 30 ms.
  Plant plant(pendulum(1e5, false));
  plant.reset(one(0.0), one(1.0));
  plant.command_brakes(1u);  // at t = 0
  for (int k = 1; k <= 20; ++k) {
    EXPECT_EQ(plant.brakes_engaged(), 0u) << "before period " << k;
    EXPECT_NE(plant.true_state().qd_rad_s[0], 0.0);
    plant.advance(1e-3);
  }
  EXPECT_EQ(plant.brakes_engaged(), 1u);  // at t = 20 ms
  EXPECT_EQ(plant.true_state().brakes_engaged, 1u);
  plant.advance(1e-3);
  EXPECT_EQ(plant.true_state().qd_rad_s[0], 0.0);
  const double q_held = plant.true_state().q_rad[0];
  // Stopped at once: deceleration H / I = 27 800 rad/s², 18 µrad after 20 ms of 1 rad/s.
  EXPECT_NEAR(q_held, 0.020 + 1.0 / (2.0 * 1e5 / pendulum_inertia_kg_m2()), 1e-9);
  plant.command_brakes(1u);  // the same command again: nothing changes
  plant.command_brakes(0u);  // release at t = 21 ms: free at 51 ms
  JointVector v(1);
  v << 1.0;
  plant.set_command_voltages(v);  // the motor pulls
  for (int k = 1; k <= 30; ++k) {
    EXPECT_EQ(plant.brakes_engaged(), 1u) << "before period " << k;
    plant.advance(1e-3);
    EXPECT_EQ(plant.true_state().q_rad[0], q_held) << "period " << k;
  }
  EXPECT_EQ(plant.brakes_engaged(), 0u);
  plant.advance(1e-3);
  EXPECT_GT(plant.true_state().q_rad[0], q_held);
}

TEST(Brake, ACommandReversedBeforeItActsIsCancelled) {
  Plant plant(pendulum(1e5, false));
  plant.reset(one(0.0), one(1.0));
  plant.command_brakes(1u);
  for (int k = 0; k < 10; ++k) plant.advance(1e-3);
  plant.command_brakes(0u);  // back to the state in effect: the engage never happens
  for (int k = 0; k < 40; ++k) plant.advance(1e-3);
  EXPECT_EQ(plant.brakes_engaged(), 0u);
  EXPECT_NEAR(plant.true_state().qd_rad_s[0], 1.0, 1e-3);
}

// The worst |g_i(q)| over a grid of the joint range, with the payload.
std::vector<double> worst_gravity_Nm(ArmModel m, const Payload& payload, int points) {
  m.payload = payload;
  m.has_payload_change = false;
  const Dynamics dyn(m, RotorTerms::kIncluded);
  const int n = m.dof();
  std::vector<double> worst(static_cast<std::size_t>(n), 0.0);
  // Joint 1 never matters for gravity when its axis is vertical; it is gridded anyway for the
  // planar arm. Index over the grid, joints 1..n.
  std::vector<int> idx(static_cast<std::size_t>(n), 0);
  JointVector q(n), g(n);
  while (true) {
    for (int i = 0; i < n; ++i) {
      const Joint& j = m.joints[static_cast<std::size_t>(i)];
      q[i] = j.q_min_rad + (j.q_max_rad - j.q_min_rad) * idx[static_cast<std::size_t>(i)] /
                               (points - 1);
    }
    dyn.gravity(q, g);
    for (int i = 0; i < n; ++i) {
      worst[static_cast<std::size_t>(i)] = std::max(worst[static_cast<std::size_t>(i)], std::abs(g[i]));
    }
    int i = 0;
    while (i < n && ++idx[static_cast<std::size_t>(i)] == points) idx[static_cast<std::size_t>(i++)] = 0;
    if (i == n) break;
  }
  return worst;
}

// The holding torque of each braked joint exceeds the worst static gravity torque of the rated
// payload over its joint range by at least the stated margin (host_sim/README.md, "Brakes").
void check_margin(const std::string& file, const Payload& rated, int points, double margin) {
  const ArmModel m = load_model_file(test::model_path(file));
  const std::vector<double> worst = worst_gravity_Nm(m, rated, points);
  for (int i = 0; i < m.dof(); ++i) {
    const double H = m.joints[static_cast<std::size_t>(i)].brake.holding_torque_Nm;
    const double w = worst[static_cast<std::size_t>(i)];
    std::printf("%s joint %d: worst gravity %.3f N m, holding %.3f N m, ratio %.2f\n",
                file.c_str(), i + 1, w, H, w > 0.0 ? H / w : 0.0);
    EXPECT_GT(H, 0.0) << file << " joint " << i + 1 << " has no brake";
    EXPECT_GE(H, margin * w) << file << " joint " << i + 1;
  }
}

// The sizing rule of the shipped brakes: a brake holds twice what the motor can push (its peak
// torque), so that it holds a joint the motor no longer can (a payload beyond the rating); and
// at least twice the rated payload's worst static gravity torque. At the link:
//   H = max(2 |g_i|max with the rated payload, 2 k_t I_max |k_r|), rounded up to a multiple of 5 N m.
// The test computes the rule from the model and checks the file says exactly that.
void check_sizing_rule(const std::string& file, const Payload& rated, int points) {
  const ArmModel m = load_model_file(test::model_path(file));
  const std::vector<double> worst = worst_gravity_Nm(m, rated, points);
  for (int i = 0; i < m.dof(); ++i) {
    const Joint& j = m.joints[static_cast<std::size_t>(i)];
    const double peak = j.drive.k_t_Nm_A * j.drive.I_max_A * std::abs(j.drive.gear_ratio);
    const double rule = std::max(2.0 * worst[static_cast<std::size_t>(i)], 2.0 * peak);
    const double sized = 5.0 * std::ceil(rule / 5.0 - 1e-9);
    std::printf("%s joint %d: 2x worst gravity %.2f N m, 2x motor peak %.2f N m: holding %.0f N m (file %.1f)\n",
                file.c_str(), i + 1, 2.0 * worst[static_cast<std::size_t>(i)], 2.0 * peak, sized, j.brake.holding_torque_Nm);
    EXPECT_EQ(j.brake.holding_torque_Nm, sized) << file << " joint " << i + 1;
  }
}

TEST(BrakeDefaults, ShippedBrakesHoldTwiceTheMotorsPeakTorqueAndTheRatedPayload) {
  Payload p;
  p.mass_kg = 2.5;
  p.com_m = Vec3(0.0, 0.0, 0.1);
  check_sizing_rule("puma560.yaml", p, 9);
  const ArmModel loaded = load_model_file(test::model_path("textbook-2link-payload.yaml"));
  check_sizing_rule("textbook-2link.yaml", loaded.payload, 73);
  check_sizing_rule("textbook-2link-payload.yaml", loaded.payload, 73);
}

TEST(BrakeDefaults, PumaHoldsItsRatedPayloadWithMargin) {
  // Rated payload of the PUMA 560: 2.5 kg; its centre of mass taken 0.1 m out along z6 from
  // the wrist centre (the frame 6 origin), so that it loads the wrist too.
  Payload p;
  p.mass_kg = 2.5;
  p.com_m = Vec3(0.0, 0.0, 0.1);
  check_margin("puma560.yaml", p, 9, 2.0);
}

TEST(BrakeDefaults, TextbookArmHoldsItsPayloadWithMargin) {
  // The textbook's load case: 10 kg at the tip (the payload of textbook-2link-payload.yaml).
  const ArmModel loaded = load_model_file(test::model_path("textbook-2link-payload.yaml"));
  check_margin("textbook-2link.yaml", loaded.payload, 73, 2.0);
  check_margin("textbook-2link-payload.yaml", loaded.payload, 73, 2.0);
}

}  // namespace
}  // namespace dservo::sim

namespace dservo::sim {
namespace {

std::string error_of(const std::string& yaml) {
  try {
    load_model_string(yaml, "m.yaml");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

TEST(BrakeModelFile, BadBrakeKeysNameFileLineAndRule) {
  const std::string head = R"(name: one
gravity_m_s2: [0, 0, -9.81]
joints:
  - dh: {a_m: 1, alpha_rad: 0, d_m: 0}
    limits_rad: [-3, 3]
    link: {mass_kg: 1, com_m: [0.5, 0, 0], inertia_kg_m2: {xx: 0, yy: 0, zz: 0.1}}
    drive: {gear_ratio: 10, rotor_inertia_kg_m2: 0.01, viscous_Nm_s_rad: 0, R_a_ohm: 1,
            k_t_Nm_A: 1, k_v_V_s_rad: 1, G_v: 1, V_max_V: 10, I_max_A: 1, encoder_cpr: 1000,
            velocity_source: encoder)";
  const ArmModel ok = load_model_string(
      head + ", dynamic_braking: true}\n    brake: {holding_torque_Nm: 7, engage_delay_s: 0.02}\n",
      "m.yaml");
  EXPECT_EQ(ok.joints[0].brake.holding_torque_Nm, 7.0);
  EXPECT_EQ(ok.joints[0].brake.engage_delay_s, 0.02);
  EXPECT_EQ(ok.joints[0].brake.release_delay_s, 0.0);
  EXPECT_TRUE(ok.joints[0].drive.dynamic_braking);
  EXPECT_FALSE(load_model_string(head + "}\n", "m.yaml").joints[0].drive.dynamic_braking);
  EXPECT_EQ(error_of(head + "}\n    brake: {holding_torque_Nm: -1}\n"),
            "m.yaml:10: joints[0].brake.holding_torque_Nm = -1: must be in [0, 1000000]");
  EXPECT_EQ(error_of(head + "}\n    brake: {holding_torque_Nm: 1, release_delay_s: 11}\n"),
            "m.yaml:10: joints[0].brake.release_delay_s = 11: must be in [0, 10]");
  EXPECT_NE(error_of(head + "}\n    brake: {holding_Nm: 1}\n").find("unknown key"),
            std::string::npos);
  EXPECT_EQ(error_of(head + ", dynamic_braking: yes}\n"),
            "m.yaml:9: joints[0].drive.dynamic_braking = yes: must be true or false");
}

}  // namespace
}  // namespace dservo::sim
