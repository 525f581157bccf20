// B(q), C(q,q̇)q̇, g(q) and τ of every shipped arm against Orocos KDL (independent code), at
// 200 random states each (q uniform within the joint limits, q̇, q̈ uniform in ±2 rad/s(²)).
// Tolerance: relative error below 1e-9 in the max norm (max|ours − KDL| / max|KDL|).
//
// KDL can express only the diagonal k_r² I_m of the rotors (its joint inertia). The rotor
// terms beyond it (coupling k_r I_m z_m·z_j, the rotor turning with its carrier, gyroscopic
// torques) are checked separately against a Jacobian model of the rotor bodies built on KDL's
// forward kinematics: B_rotor = Σ J_rᵀ I_r J_r with J_r = J_ω(carrier) + k_r z_m e_iᵀ.
#include <gtest/gtest.h>

#include <kdl/chainidsolver_recursive_newton_euler.hpp>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "kdl_reference.hpp"

namespace dservo::sim {
namespace {

using test::from_kdl;
using test::rel_err;
using test::to_kdl;

constexpr int kStates = 200;
constexpr double kTol = 1e-9;

class KdlAgreement : public ::testing::TestWithParam<const char*> {
 protected:
  // "puma560+transverse": the PUMA 560 with rotors of transverse inertia 0.5 I_m, so that the
  // carrier-rotation terms of the rotor tensor (zero for a thin disc) are exercised too.
  void SetUp() override {
    const std::string p = GetParam();
    if (p == "puma560+transverse") {
      model = load_model_file(test::model_path("puma560.yaml"));
      for (Joint& j : model.joints) {
        j.drive.rotor_transverse_inertia_kg_m2 = 0.5 * j.drive.rotor_inertia_kg_m2;
      }
    } else {
      model = load_model_file(test::model_path(p));
    }
  }
  ArmModel model;
};

KDL::Vector gravity_of(const ArmModel& m) {
  return KDL::Vector(m.gravity_m_s2.x(), m.gravity_m_s2.y(), m.gravity_m_s2.z());
}

TEST_P(KdlAgreement, MassMatrixCoriolisAndGravityMatchKdlWithoutRotors) {
  const Dynamics dyn(model, RotorTerms::kExcluded);
  const KDL::Chain chain = test::kdl_chain(model, false);
  KDL::ChainDynParam kdl(chain, gravity_of(model));
  test::StateSampler s(model);
  const unsigned n = chain.getNrOfJoints();
  double worst_B = 0, worst_c = 0, worst_g = 0;
  for (int k = 0; k < kStates; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0);
    JointMatrix B;
    JointVector c_qd, g;
    dyn.terms(q, qd, B, c_qd, g);
    KDL::JntSpaceInertiaMatrix Mk(static_cast<int>(n));
    KDL::JntArray ck(n), gk(n);
    ASSERT_EQ(kdl.JntToMass(to_kdl(q), Mk), 0);
    ASSERT_EQ(kdl.JntToCoriolis(to_kdl(q), to_kdl(qd), ck), 0);
    ASSERT_EQ(kdl.JntToGravity(to_kdl(q), gk), 0);
    worst_B = std::max(worst_B, rel_err(B, from_kdl(Mk)));
    worst_c = std::max(worst_c, rel_err(c_qd, from_kdl(ck)));
    worst_g = std::max(worst_g, rel_err(g, from_kdl(gk)));
  }
  EXPECT_LT(worst_B, kTol);
  EXPECT_LT(worst_c, kTol);
  EXPECT_LT(worst_g, kTol);
  RecordProperty("worst_rel_err_B", std::to_string(worst_B));
}

TEST_P(KdlAgreement, InverseDynamicsMatchesKdlRecursiveNewtonEuler) {
  const Dynamics dyn(model, RotorTerms::kExcluded);
  const KDL::Chain chain = test::kdl_chain(model, false);
  KDL::ChainIdSolver_RNE rne(chain, gravity_of(model));
  test::StateSampler s(model, 777);
  const unsigned n = chain.getNrOfJoints();
  KDL::Wrenches no_wrench(chain.getNrOfSegments(), KDL::Wrench::Zero());
  double worst = 0;
  for (int k = 0; k < kStates; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0), qdd = s.uniform(2.0);
    JointVector tau;
    dyn.inverse_dynamics(q, qd, qdd, tau);
    KDL::JntArray tk(n);
    ASSERT_GE(rne.CartToJnt(to_kdl(q), to_kdl(qd), to_kdl(qdd), no_wrench, tk), 0);
    worst = std::max(worst, rel_err(tau, from_kdl(tk)));
  }
  EXPECT_LT(worst, kTol);
}

// The rotor bodies by Jacobians on KDL's kinematics (independent of the Newton-Euler code).
JointMatrix rotor_mass_matrix(const ArmModel& m, const JointVector& q) {
  const KDL::Chain chain = test::kdl_chain(m, false);
  KDL::ChainFkSolverPos_recursive fk(chain);
  const int n = m.dof();
  std::vector<KDL::Frame> frames(static_cast<std::size_t>(n + 1));
  for (int l = 1; l <= n; ++l) fk.JntToCart(to_kdl(q), frames[static_cast<std::size_t>(l)], l);
  auto rot = [&](int l) {
    Mat3 R;
    const KDL::Rotation& M = frames[static_cast<std::size_t>(l)].M;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = M(r, c);
    return R;
  };
  JointMatrix B = JointMatrix::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    const Drive& d = m.joints[static_cast<std::size_t>(i)].drive;
    const int c = d.carrier_link;
    const Mat3 Rc = rot(c);
    const Vec3 a = d.motor_axis.normalized();
    const Mat3 I_local = d.rotor_transverse_inertia_kg_m2 * (Mat3::Identity() - a * a.transpose()) +
                         d.rotor_inertia_kg_m2 * a * a.transpose();
    const Mat3 I = Rc * I_local * Rc.transpose();
    Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxJoints> J =
        Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxJoints>::Zero(3, n);
    for (int j = 1; j <= c; ++j) J.col(j - 1) = rot(j - 1).col(2);
    J.col(i) += d.gear_ratio * (Rc * a);
    B += J.transpose() * I * J;
  }
  return B;
}

TEST_P(KdlAgreement, WithRotorsMassMatrixIsKdlDiagonalPlusJacobianRotorCoupling) {
  const Dynamics dyn(model, RotorTerms::kIncluded);
  const KDL::Chain chain = test::kdl_chain(model, true);  // joint inertia k_r² I_m
  KDL::ChainDynParam kdl(chain, gravity_of(model));
  test::StateSampler s(model, 99);
  const unsigned n = chain.getNrOfJoints();
  double worst = 0, worst_without_coupling = 0;
  for (int k = 0; k < kStates; ++k) {
    const JointVector q = s.q();
    JointMatrix B;
    dyn.mass_matrix(q, B);
    KDL::JntSpaceInertiaMatrix Mk(static_cast<int>(n));
    ASSERT_EQ(kdl.JntToMass(to_kdl(q), Mk), 0);
    JointMatrix coupling = rotor_mass_matrix(model, q);
    for (int i = 0; i < model.dof(); ++i) {
      const Drive& d = model.joints[static_cast<std::size_t>(i)].drive;
      coupling(i, i) -= d.gear_ratio * d.gear_ratio * d.rotor_inertia_kg_m2;
    }
    worst = std::max(worst, rel_err(B, from_kdl(Mk) + coupling));
    worst_without_coupling = std::max(worst_without_coupling, rel_err(B, from_kdl(Mk)));
  }
  EXPECT_LT(worst, kTol);
  // The coupling is real: without it the two disagree by far more than rounding.
  EXPECT_GT(worst_without_coupling, 1e-6);
}

// C_rotor q̇ = Ḃ_r q̇ − ½ ∂(q̇ᵀ B_r q̇)/∂q (Lagrange), ∂B_r/∂q by 4th-order differences
// (h = 1e-3 rad, truncation ~1e-12): tolerance 1e-8 relative to |C q̇|.
TEST_P(KdlAgreement, WithRotorsCoriolisIsKdlPlusLagrangianOfRotorBodies) {
  const Dynamics dyn(model, RotorTerms::kIncluded);
  const KDL::Chain chain = test::kdl_chain(model, true);
  KDL::ChainDynParam kdl(chain, gravity_of(model));
  test::StateSampler s(model, 4242);
  const int n = model.dof();
  double worst = 0;
  for (int k = 0; k < 50; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0);
    JointVector c_qd;
    dyn.coriolis_times_velocity(q, qd, c_qd);
    KDL::JntArray ck(static_cast<unsigned>(n));
    ASSERT_EQ(kdl.JntToCoriolis(to_kdl(q), to_kdl(qd), ck), 0);
    const double h = 1e-3;
    JointMatrix Bdot = JointMatrix::Zero(n, n);
    JointVector grad = JointVector::Zero(n);
    for (int j = 0; j < n; ++j) {
      auto at = [&](double dq) {
        JointVector qq = q;
        qq[j] += dq;
        return rotor_mass_matrix(model, qq);
      };
      const JointMatrix dB = (8.0 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12.0 * h);
      Bdot += dB * qd[j];
      grad[j] = qd.dot(dB * qd);
    }
    const JointVector c_rotor = Bdot * qd - 0.5 * grad;
    worst = std::max(worst, rel_err(c_qd, from_kdl(ck) + c_rotor, 1e-6));
  }
  EXPECT_LT(worst, 1e-8);
}

INSTANTIATE_TEST_SUITE_P(ShippedArms, KdlAgreement,
                         ::testing::Values("puma560.yaml", "puma560+transverse",
                                           "textbook-2link.yaml", "textbook-2link-payload.yaml"),
                         [](const auto& p) {
                           std::string s = p.param;
                           s = s.substr(0, s.find('.'));
                           for (char& ch : s)
                             if (ch == '-' || ch == '+') ch = '_';
                           return s;
                         });

// The textbook's closed form (Siciliano et al. 2009, eq. 7.83 ff., with the rotor terms):
//   b11 = I_l1 + m_l1 l1² + k_r1² I_m1 + I_l2 + m_l2 (a1² + l2² + 2 a1 l2 c2) + I_m2 + m_m2 a1²
//   b12 = I_l2 + m_l2 (l2² + a1 l2 c2) + k_r2 I_m2
//   b22 = I_l2 + m_l2 l2² + k_r2² I_m2
//   C q̇ = [h (2 q̇1 q̇2 + q̇2²), −h q̇1²],  h = −m_l2 a1 l2 s2
//   g1 = (m_l1 l1 + m_m2 a1 + m_l2 a1) g c1 + m_l2 l2 g c12,  g2 = m_l2 l2 g c12
TEST(TextbookTwoLink, DynamicsWithRotorsMatchTheTextbookClosedForm) {
  const ArmModel m = load_model_file(test::model_path("textbook-2link.yaml"));
  const Dynamics dyn(m, RotorTerms::kIncluded);
  const double a1 = 1, l1 = 0.5, l2 = 0.5, ml1 = 50, ml2 = 50, Il1 = 10, Il2 = 10, mm2 = 5;
  const double kr1 = 100, kr2 = 100, Im1 = 0.01, Im2 = 0.01, g0 = 9.81;
  test::StateSampler s(m, 5);
  for (int k = 0; k < 100; ++k) {
    const JointVector q = s.q(), qd = s.uniform(3.0);
    const double c1 = std::cos(q[0]), c2 = std::cos(q[1]), s2 = std::sin(q[1]);
    const double c12 = std::cos(q[0] + q[1]);
    JointMatrix Bx(2, 2);
    Bx(0, 0) = Il1 + ml1 * l1 * l1 + kr1 * kr1 * Im1 + Il2 +
               ml2 * (a1 * a1 + l2 * l2 + 2 * a1 * l2 * c2) + Im2 + mm2 * a1 * a1;
    Bx(0, 1) = Bx(1, 0) = Il2 + ml2 * (l2 * l2 + a1 * l2 * c2) + kr2 * Im2;
    Bx(1, 1) = Il2 + ml2 * l2 * l2 + kr2 * kr2 * Im2;
    const double h = -ml2 * a1 * l2 * s2;
    JointVector cx(2), gx(2);
    cx << h * (2 * qd[0] * qd[1] + qd[1] * qd[1]), -h * qd[0] * qd[0];
    gx << (ml1 * l1 + mm2 * a1 + ml2 * a1) * g0 * c1 + ml2 * l2 * g0 * c12, ml2 * l2 * g0 * c12;
    JointMatrix B;
    JointVector c_qd, g;
    dyn.terms(q, qd, B, c_qd, g);
    EXPECT_LT(rel_err(B, Bx), 1e-12);
    EXPECT_LT(rel_err(c_qd, cx, 1.0), 1e-12);
    EXPECT_LT(rel_err(g, gx), 1e-12);
  }
}

}  // namespace
}  // namespace dservo::sim
