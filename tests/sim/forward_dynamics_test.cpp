// Forward dynamics by the articulated-body algorithm (Dynamics::forward_dynamics_aba) against
// the mass matrix (B by Newton-Euler columns, LLT) and against inverse dynamics:
//   q̈_ABA = q̈_LLT              relative error max|q̈_ABA − q̈_LLT| / max|q̈_LLT| < 1e-9,
//   ID(q, q̇, q̈_ABA) = τ          relative error max|τ' − τ| / max|τ| < 1e-9
// (max norm over the joints), at 200 random states per arm: q uniform within the joint limits,
// q̇ uniform in ±2 rad/s, τ uniform in ± each joint's peak motor torque |k_r| k_t I_max, with the
// rotor terms included and excluded. Arms: every model file in host_sim/models, plus three
// variants: the PUMA 560 with a transverse rotor inertia, and two whose motors ride further
// back than the preceding link (which makes the ABA group joints): the PUMA 560 with wrist
// motors moved back (5 in the forearm, 6 on link 4), the two-link arm with the elbow motor on
// the base. Without rotors the ABA is also checked against KDL's ChainFdSolver_RNE.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <kdl/chainfdsolver_recursive_newton_euler.hpp>
#include <string>
#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "kdl_reference.hpp"

namespace dservo::sim {
namespace {

using test::rel_err;

constexpr int kStates = 200;
constexpr double kTol = 1e-9;

// Every shipped model file, by name, and the variants (suffix after '+').
std::vector<std::string> arms() {
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(DSERVO_SIM_MODELS_DIR)) {
    if (e.path().extension() == ".yaml") names.push_back(e.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  names.emplace_back("puma560.yaml+transverse");
  names.emplace_back("puma560.yaml+wrist-motors-moved");
  names.emplace_back("textbook-2link.yaml+elbow-motor-on-base");
  return names;
}

ArmModel arm(const std::string& name) {
  const std::string file = name.substr(0, name.find('+'));
  ArmModel m = load_model_file(test::model_path(file));
  if (name.find("+transverse") != std::string::npos) {
    // Rotors with a transverse inertia of 0.5 I_m (the shipped file has none): the rotor
    // turning with its carrier counts in every direction, not only along its axis.
    for (Joint& j : m.joints)
      j.drive.rotor_transverse_inertia_kg_m2 = 0.5 * j.drive.rotor_inertia_kg_m2;
  } else if (name.find("+wrist-motors-moved") != std::string::npos) {
    // Motor 5 in the forearm (link 3), motor 6 on link 4, both off-axis, tilted, with mass and
    // a transverse rotor inertia: joints 4..6 form one group whose rotors ride on its parent
    // link (5) and on a link inside it (6); every gyroscopic term is nonzero.
    const int carrier[3] = {3, 3, 4};
    const Vec3 pos[3] = {Vec3(0.02, -0.05, 0.20), Vec3(-0.03, 0.04, 0.25), Vec3(0.01, 0.03, -0.02)};
    const Vec3 axis[3] = {Vec3(0.0, 0.0, 1.0), Vec3(0.3, 1.0, 0.1).normalized(),
                          Vec3(1.0, -0.2, 0.4).normalized()};
    for (int i = 3; i < 6; ++i) {
      Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
      d.carrier_link = carrier[i - 3];
      d.motor_position_m = pos[i - 3];
      d.motor_axis = axis[i - 3];
      d.motor_mass_kg = 0.4;
      d.rotor_transverse_inertia_kg_m2 = 0.6 * d.rotor_inertia_kg_m2;
    }
  } else if (name.find("+elbow-motor-on-base") != std::string::npos) {
    Drive& d = m.joints[1].drive;
    d.carrier_link = 0;
    d.motor_position_m = Vec3(0.0, 0.0, 0.1);
  }
  validate_model(m);
  return m;
}

JointVector random_torque(test::StateSampler& s) {
  JointVector tau(s.m.dof());
  for (int i = 0; i < s.m.dof(); ++i) {
    const Drive& d = s.m.joints[static_cast<std::size_t>(i)].drive;
    const double peak = std::abs(d.gear_ratio) * d.k_t_Nm_A * d.I_max_A;
    tau[i] = std::uniform_real_distribution<double>(-peak, peak)(s.rng);
  }
  return tau;
}

struct Case {
  std::string arm;
  RotorTerms rotors;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  for (const std::string& a : arms()) {
    out.push_back({a, RotorTerms::kIncluded});
    out.push_back({a, RotorTerms::kExcluded});
  }
  return out;
}

class Aba : public ::testing::TestWithParam<Case> {};

TEST_P(Aba, AgreesWithMassMatrixLltAndClosesInverseDynamics) {
  const ArmModel m = arm(GetParam().arm);
  const Dynamics dyn(m, GetParam().rotors);
  test::StateSampler s(m, 31337);
  double worst_fd = 0, worst_id = 0;
  for (int k = 0; k < kStates; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0), tau = random_torque(s);
    JointVector qdd_aba, qdd_llt, tau_back;
    dyn.forward_dynamics_aba(q, qd, tau, qdd_aba);
    dyn.forward_dynamics(q, qd, tau, qdd_llt);
    dyn.inverse_dynamics(q, qd, qdd_aba, tau_back);
    ASSERT_EQ(qdd_aba.size(), m.dof());
    worst_fd = std::max(worst_fd, rel_err(qdd_aba, qdd_llt));
    worst_id = std::max(worst_id, rel_err(tau_back, tau));
  }
  std::printf(
      "%s, rotors %s: worst relative |qdd_ABA - qdd_LLT| = %.2e, |ID(FD(tau)) - tau| = %.2e\n",
      GetParam().arm.c_str(), GetParam().rotors == RotorTerms::kIncluded ? "on" : "off", worst_fd,
      worst_id);
  RecordProperty("worst_rel_err_fd", std::to_string(worst_fd));
  RecordProperty("worst_rel_err_id", std::to_string(worst_id));
  EXPECT_LT(worst_fd, kTol);
  EXPECT_LT(worst_id, kTol);
}

// Held joints (q̈_h = 0 prescribed): the ABA against the LLT of the driven rows and columns,
// every mask for up to 3 joints, 24 random masks otherwise, 20 states each.
TEST_P(Aba, HeldJointsAgreeWithReducedMassMatrixLlt) {
  const ArmModel m = arm(GetParam().arm);
  const Dynamics dyn(m, GetParam().rotors);
  test::StateSampler s(m, 4711);
  const int n = m.dof();
  const std::uint32_t all = (1u << static_cast<unsigned>(n)) - 1u;
  std::vector<std::uint32_t> masks;
  if (n <= 3) {
    for (std::uint32_t k = 1; k <= all; ++k) masks.push_back(k);
  } else {
    std::uniform_int_distribution<std::uint32_t> pick(1u, all);
    for (int k = 0; k < 24; ++k) masks.push_back(pick(s.rng));
  }
  double worst = 0;
  for (const std::uint32_t mask : masks) {
    for (int k = 0; k < 20; ++k) {
      const JointVector q = s.q(), tau = random_torque(s);
      JointVector qd = s.uniform(2.0);
      JointVector qdd_aba, qdd_llt;
      dyn.forward_dynamics_aba(q, qd, tau, mask, qdd_aba);
      dyn.forward_dynamics(q, qd, tau, mask, qdd_llt);
      for (int i = 0; i < n; ++i) {
        if ((mask >> i) & 1u) {
          ASSERT_EQ(qdd_aba[i], 0.0) << "mask " << mask;
        }
      }
      if (mask != all) worst = std::max(worst, rel_err(qdd_aba, qdd_llt));
    }
  }
  EXPECT_LT(worst, kTol);
}

// A payload change reaches the ABA's lumped bodies (set_payload rebuilds them).
TEST_P(Aba, FollowsPayloadChanges) {
  const ArmModel m = arm(GetParam().arm);
  Dynamics dyn(m, GetParam().rotors);
  Payload p;
  p.mass_kg = 7.5;
  p.com_m = Vec3(0.05, -0.02, 0.1);
  p.inertia_kg_m2 = Vec3(0.02, 0.03, 0.01).asDiagonal();
  test::StateSampler s(m, 2);
  const JointVector q = s.q(), qd = s.uniform(2.0), tau = random_torque(s);
  JointVector before, after, reference;
  dyn.forward_dynamics_aba(q, qd, tau, before);
  dyn.set_payload(p);
  dyn.forward_dynamics_aba(q, qd, tau, after);
  dyn.forward_dynamics(q, qd, tau, reference);
  EXPECT_LT(rel_err(after, reference), kTol);
  EXPECT_GT(rel_err(before, after), 1e-4);  // the payload does change the motion
}

INSTANTIATE_TEST_SUITE_P(Arms, Aba, ::testing::ValuesIn(cases()), [](const auto& p) {
  std::string s = p.param.arm;
  for (char& ch : s)
    if (ch == '-' || ch == '+' || ch == '.') ch = '_';
  return s + (p.param.rotors == RotorTerms::kIncluded ? "_rotors" : "_no_rotors");
});

// The rotor terms matter at this tolerance: leaving them out changes q̈ by far more than 1e-9,
// so the agreement above would catch an ABA that ignored them.
TEST(AbaRotors, RotorTermsChangeTheAccelerationFarBeyondTheTolerance) {
  const ArmModel m = arm("puma560.yaml");
  const Dynamics with(m, RotorTerms::kIncluded), without(m, RotorTerms::kExcluded);
  test::StateSampler s(m, 8);
  double smallest = 1e300;
  for (int k = 0; k < 50; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0), tau = random_torque(s);
    JointVector a, b;
    with.forward_dynamics_aba(q, qd, tau, a);
    without.forward_dynamics_aba(q, qd, tau, b);
    smallest = std::min(smallest, rel_err(a, b));
  }
  EXPECT_GT(smallest, 1e-6);
}

// Without rotors (what KDL can express exactly), the ABA against Orocos KDL's forward dynamics.
TEST(AbaKdl, MatchesKdlChainFdSolverRneWithoutRotors) {
  for (const std::string& name : arms()) {
    const ArmModel m = arm(name);
    const Dynamics dyn(m, RotorTerms::kExcluded);
    const KDL::Chain chain = test::kdl_chain(m, false);
    KDL::ChainFdSolver_RNE fd(
        chain, KDL::Vector(m.gravity_m_s2.x(), m.gravity_m_s2.y(), m.gravity_m_s2.z()));
    const KDL::Wrenches no_wrench(chain.getNrOfSegments(), KDL::Wrench::Zero());
    test::StateSampler s(m, 99);
    double worst = 0;
    for (int k = 0; k < kStates; ++k) {
      const JointVector q = s.q(), qd = s.uniform(2.0), tau = random_torque(s);
      JointVector ours;
      dyn.forward_dynamics_aba(q, qd, tau, ours);
      KDL::JntArray out(static_cast<unsigned>(m.dof()));
      ASSERT_GE(fd.CartToJnt(test::to_kdl(q), test::to_kdl(qd), test::to_kdl(tau), no_wrench, out),
                0);
      worst = std::max(worst, rel_err(ours, test::from_kdl(out)));
    }
    EXPECT_LT(worst, kTol) << name;
  }
}

}  // namespace
}  // namespace dservo::sim
