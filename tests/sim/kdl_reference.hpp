// Builds an Orocos KDL chain from a model (test-only reference dynamics).
#pragma once

#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <random>
#include <string>

#include "dservo/sim/model.hpp"
#include "dservo/sim/types.hpp"

namespace dservo::sim::test {

inline std::string model_path(const std::string& name) {
  return std::string(DSERVO_SIM_MODELS_DIR) + "/" + name;
}

inline KDL::RigidBodyInertia kdl_inertia(const MassProperties& mp) {
  const Mat3& I = mp.inertia_kg_m2;
  return KDL::RigidBodyInertia(
      mp.mass_kg, KDL::Vector(mp.com_m.x(), mp.com_m.y(), mp.com_m.z()),
      KDL::RotationalInertia(I(0, 0), I(1, 1), I(2, 2), I(0, 1), I(0, 2), I(1, 2)));
}

/// KDL chain of the model: links, motor masses as point masses on their carrier links, the
/// payload on the last link; with `rotor_diagonal` the joint inertia k_r² I_m (what KDL can
/// express of the rotors: the diagonal only). Motors carried by the base are left out (they
/// do not move).
inline KDL::Chain kdl_chain(const ArmModel& m, bool rotor_diagonal) {
  KDL::Chain chain;
  for (int l = 1; l <= m.dof(); ++l) {
    const Joint& j = m.joints[static_cast<std::size_t>(l - 1)];
    KDL::RigidBodyInertia rbi = kdl_inertia(j.link);
    for (const Joint& other : m.joints) {
      if (other.drive.carrier_link == l) {
        MassProperties motor;
        motor.mass_kg = other.drive.motor_mass_kg;
        motor.com_m = other.drive.motor_position_m;
        rbi = rbi + kdl_inertia(motor);
      }
    }
    if (l == m.dof()) rbi = rbi + kdl_inertia(m.payload);
    const double kr = j.drive.gear_ratio;
    const double joint_inertia = rotor_diagonal ? kr * kr * j.drive.rotor_inertia_kg_m2 : 0.0;
    chain.addSegment(KDL::Segment(
        KDL::Joint(KDL::Joint::RotZ, 1.0, 0.0, joint_inertia),
        KDL::Frame::DH(j.dh.a_m, j.dh.alpha_rad, j.dh.d_m, j.dh.theta_offset_rad), rbi));
  }
  return chain;
}

inline KDL::JntArray to_kdl(const JointVector& v) {
  KDL::JntArray a(static_cast<unsigned>(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) a(static_cast<unsigned>(i)) = v[i];
  return a;
}

inline JointVector from_kdl(const KDL::JntArray& a) {
  JointVector v(a.rows());
  for (unsigned i = 0; i < a.rows(); ++i) v[i] = a(i);
  return v;
}

inline JointMatrix from_kdl(const KDL::JntSpaceInertiaMatrix& M) {
  JointMatrix B(M.rows(), M.columns());
  for (unsigned i = 0; i < M.rows(); ++i) {
    for (unsigned k = 0; k < M.columns(); ++k) B(i, k) = M(i, k);
  }
  return B;
}

/// Uniform random state within the joint limits, velocities in ±qd_max.
struct StateSampler {
  explicit StateSampler(const ArmModel& model, unsigned seed = 12345) : m(model), rng(seed) {}
  JointVector q() {
    JointVector v(m.dof());
    for (int i = 0; i < m.dof(); ++i) {
      const Joint& j = m.joints[static_cast<std::size_t>(i)];
      v[i] = std::uniform_real_distribution<double>(j.q_min_rad, j.q_max_rad)(rng);
    }
    return v;
  }
  JointVector uniform(double lim) {
    JointVector v(m.dof());
    for (int i = 0; i < m.dof(); ++i) v[i] = std::uniform_real_distribution<double>(-lim, lim)(rng);
    return v;
  }
  const ArmModel& m;
  std::mt19937 rng;
};

/// Relative error in the max norm: max|a − b| / max(max|b|, floor).
template <typename A, typename B>
double rel_err(const A& a, const B& b, double floor = 1e-12) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), floor);
}

}  // namespace dservo::sim::test
