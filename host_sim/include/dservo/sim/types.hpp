// Fixed-capacity linear-algebra types of the plant simulator.
//
// Every joint-space vector and matrix has a compile-time maximum size (kMaxJoints), so Eigen
// keeps its storage inline: nothing on the simulation step allocates from the heap (tested with
// EIGEN_RUNTIME_NO_MALLOC and a counting global operator new, tests/sim/alloc_test.cpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dservo::sim {

/// Largest serial chain the simulator handles (a six-axis industrial arm).
inline constexpr int kMaxJoints = 6;

/// Joint-space vector, 1..kMaxJoints entries, inline storage.
using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1>;
/// Joint-space square matrix, up to kMaxJoints x kMaxJoints, inline storage.
using JointMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxJoints, kMaxJoints>;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

}  // namespace dservo::sim
