// Structural properties of the dynamics that hold for any correct model:
// B symmetric positive definite; Ḃ − 2C skew-symmetric; C(q,q̇) q̇ (Christoffel matrix from
// B) equal to the Newton-Euler C q̇; energy conserved in free motion.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/integrator.hpp"
#include "dservo/sim/model.hpp"
#include "kdl_reference.hpp"

namespace dservo::sim {
namespace {

using test::rel_err;

class Properties : public ::testing::TestWithParam<std::tuple<const char*, RotorTerms>> {
 protected:
  void SetUp() override { model = load_model_file(test::model_path(std::get<0>(GetParam()))); }
  RotorTerms rotors() const { return std::get<1>(GetParam()); }
  ArmModel model;
};

TEST_P(Properties, MassMatrixIsSymmetricPositiveDefinite) {
  const Dynamics dyn(model, rotors());
  test::StateSampler s(model, 1);
  for (int k = 0; k < 200; ++k) {
    JointMatrix B;
    dyn.mass_matrix(s.q(), B);
    EXPECT_EQ((B - B.transpose()).cwiseAbs().maxCoeff(), 0.0);
    const Eigen::SelfAdjointEigenSolver<JointMatrix> eig(B);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  }
}

// C by Christoffel symbols (fourth-order differences of B): C q̇ must equal the Newton-Euler
// C q̇ (relative 1e-8), which ties B and the velocity terms together.
TEST_P(Properties, ChristoffelMatrixTimesVelocityEqualsNewtonEuler) {
  const Dynamics dyn(model, rotors());
  test::StateSampler s(model, 2);
  for (int k = 0; k < 50; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0);
    JointMatrix C;
    JointVector c_qd;
    dyn.coriolis_matrix(q, qd, C);
    dyn.coriolis_times_velocity(q, qd, c_qd);
    EXPECT_LT(rel_err(C * qd, c_qd, 1e-6), 1e-8);
  }
}

// Ḃ by central differences along q̇ (h = 1e-6 s: B(q + h q̇) − B(q − h q̇) over 2h).
// Tolerance: 1e-7 of max|B| (the difference quotient's error ~ h² |B'''| + eps |B| / h).
TEST_P(Properties, BdotMinusTwoCIsSkewSymmetric) {
  const Dynamics dyn(model, rotors());
  test::StateSampler s(model, 3);
  for (int k = 0; k < 50; ++k) {
    const JointVector q = s.q(), qd = s.uniform(2.0);
    const double h = 1e-6;
    JointMatrix Bp, Bm, C;
    dyn.mass_matrix(q + h * qd, Bp);
    dyn.mass_matrix(q - h * qd, Bm);
    dyn.coriolis_matrix(q, qd, C);
    const JointMatrix N = (Bp - Bm) / (2 * h) - 2.0 * C;
    const double scale = std::max(1.0, Bp.cwiseAbs().maxCoeff());
    EXPECT_LT((N + N.transpose()).cwiseAbs().maxCoeff() / scale, 1e-7);
    // and the test has teeth: N itself is not zero in general
    if (k == 0 && model.dof() > 1) {
      EXPECT_GT(N.cwiseAbs().maxCoeff(), 1e-6);
    }
  }
}

// Free motion (τ = 0, no friction, no motors driving) from q̇0 = 1 rad/s per joint for 10 s,
// RK4 with h = 1e-4 s: |E(t) − E(0)| / E_kin(0) < 1e-6 at every step.
TEST_P(Properties, FreeMotionConservesEnergy) {
  const Dynamics dyn(model, rotors());
  const int n = model.dof();
  using State = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxJoints, 1>;
  State x(2 * n);
  JointVector q0(n);
  for (int i = 0; i < n; ++i) {
    const Joint& j = model.joints[static_cast<std::size_t>(i)];
    q0[i] = 0.5 * (j.q_min_rad + j.q_max_rad) + 0.1 * (i + 1);
  }
  x.head(n) = q0;
  x.tail(n).setOnes();
  const JointVector zero = JointVector::Zero(n);
  auto energy = [&](const State& s) {
    return dyn.kinetic_energy_J(s.head(n), s.tail(n)) + dyn.potential_energy_J(s.head(n));
  };
  const double e0 = energy(x);
  const double ek0 = dyn.kinetic_energy_J(x.head(n), x.tail(n));
  double worst = 0;
  const double h = 1e-4;
  for (int k = 0; k < 100000; ++k) {
    rk4_step(x, h, [&](const State& s, State& d) {
      JointVector qdd(n);
      dyn.forward_dynamics(s.head(n), s.tail(n), zero, qdd);
      d.resize(2 * n);
      d.head(n) = s.tail(n);
      d.tail(n) = qdd;
    });
    if (k % 100 == 0) worst = std::max(worst, std::abs(energy(x) - e0) / ek0);
  }
  worst = std::max(worst, std::abs(energy(x) - e0) / ek0);
  EXPECT_LT(worst, 1e-6);
  RecordProperty("energy_drift", std::to_string(worst));
}

INSTANTIATE_TEST_SUITE_P(ShippedArms, Properties,
                         ::testing::Combine(::testing::Values("puma560.yaml", "textbook-2link.yaml",
                                                              "textbook-2link-payload.yaml"),
                                            ::testing::Values(RotorTerms::kExcluded,
                                                              RotorTerms::kIncluded)),
                         [](const auto& p) {
                           std::string s = std::get<0>(p.param);
                           s = s.substr(0, s.find('.'));
                           for (char& ch : s)
                             if (ch == '-') ch = '_';
                           return s + (std::get<1>(p.param) == RotorTerms::kIncluded ? "_rotors"
                                                                                     : "_links");
                         });

}  // namespace
}  // namespace dservo::sim
