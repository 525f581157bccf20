// Rigid-body dynamics of a serial revolute chain with geared motors, eq. (1) of the paper:
//   B(q) q̈ + C(q, q̇) q̇ + g(q) = τ.
//
// Bodies: each link; each motor (mass lumped at its rotor centre, carried by `carrier_link`);
// the payload (fixed to the last link). With RotorTerms::kIncluded every rotor is a body that
// spins at ω_carrier + k_r q̇_i about its axis, which gives, exactly and nothing more:
//   - k_r² I_m on the diagonal of joint i,
//   - k_r I_m (z_m · z_j) coupling in B_ij for every joint j that moves the carrier,
//   - the rotor's own inertia turning rigidly with its carrier (I_m2 in B_11 of the 2-link arm),
//   - the gyroscopic torques of the spinning rotors (in C q̇).
// With RotorTerms::kExcluded the rotors are absent (the motor masses stay): B, C q̇, g are
// those of the links alone, the convention of the paper's (1), where I_m sits in (3).
//
// Algorithms: recursive Newton-Euler in base coordinates (inverse dynamics, C q̇, g), B by
// Newton-Euler columns (q̇ = 0, g = 0, q̈ = e_j), forward dynamics two ways: by LLT of B
// (`forward_dynamics`, for analysis and as the reference) and by the articulated-body
// algorithm (`forward_dynamics_aba`, src/aba.cpp, what the plant integrates; its derivation
// with the geared rotors is in that file and in host_sim/README.md). No heap allocation in
// any member function except the constructor (fixed-capacity Eigen types, stack storage).
#pragma once

#include <array>
#include <cstdint>

#include "dservo/sim/model.hpp"
#include "dservo/sim/types.hpp"

namespace dservo::sim {

enum class RotorTerms { kExcluded, kIncluded };

/// How q̈ is computed from τ: the same equations (1), two algorithms that agree to rounding.
enum class ForwardDynamics {
  kArticulatedBody,  ///< Featherstone's articulated-body algorithm, O(n), no B
  kMassMatrix,       ///< B by Newton-Euler columns, C q̇ + g, LLT of B, O(n³)
};

class Dynamics {
 public:
  /// Copies what it needs from `model` (validated by the caller or the loader).
  Dynamics(const ArmModel& model, RotorTerms rotors);

  int dof() const { return n_; }
  RotorTerms rotors() const { return rotors_; }

  /// Replaces the payload fixed to the last link (mass 0 removes it).
  void set_payload(const Payload& payload);

  /// B(q) of (1).
  void mass_matrix(const JointVector& q_rad, JointMatrix& B) const;
  /// C(q, q̇) q̇ of (1): Coriolis, centrifugal (and gyroscopic with rotors).
  void coriolis_times_velocity(const JointVector& q_rad, const JointVector& qd_rad_s,
                               JointVector& c_qd_Nm) const;
  /// g(q) of (1).
  void gravity(const JointVector& q_rad, JointVector& g_Nm) const;
  /// τ = B q̈ + C q̇ + g (inverse dynamics, one Newton-Euler pass).
  void inverse_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                        const JointVector& qdd_rad_s2, JointVector& tau_Nm) const;
  /// B, C q̇ and g at one state, sharing the kinematics.
  void terms(const JointVector& q_rad, const JointVector& qd_rad_s, JointMatrix& B,
             JointVector& c_qd_Nm, JointVector& g_Nm) const;
  /// q̈ = B⁻¹ (τ − C q̇ − g) (LLT; B is positive definite for a valid model).
  void forward_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                        const JointVector& tau_Nm, JointVector& qdd_rad_s2) const;
  /// With held joints (bit i = joint i + 1 held: q̈_i = 0): the driven joints d from their
  /// rows and columns of (1), B_dd q̈_d = τ_d − (C q̇ + g)_d, by LLT of B_dd. Mask 0 is the
  /// call above, bit for bit; bits at or above dof() are ignored.
  void forward_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                        const JointVector& tau_Nm, std::uint32_t held_mask,
                        JointVector& qdd_rad_s2) const;
  /// q̈ of the same model by the articulated-body algorithm (rotors exactly as in B and
  /// C q̇, held joints as above); equal to forward_dynamics to rounding (tested to 1e-9).
  void forward_dynamics_aba(const JointVector& q_rad, const JointVector& qd_rad_s,
                            const JointVector& tau_Nm, JointVector& qdd_rad_s2) const;
  void forward_dynamics_aba(const JointVector& q_rad, const JointVector& qd_rad_s,
                            const JointVector& tau_Nm, std::uint32_t held_mask,
                            JointVector& qdd_rad_s2) const;
  /// The same, choosing the algorithm.
  void forward_dynamics(ForwardDynamics method, const JointVector& q_rad,
                        const JointVector& qd_rad_s, const JointVector& tau_Nm,
                        std::uint32_t held_mask, JointVector& qdd_rad_s2) const;

  /// The matrix C(q, q̇) built from the Christoffel symbols of B,
  ///   c_ij = Σ_k ½ (∂b_ij/∂q_k + ∂b_ik/∂q_j − ∂b_jk/∂q_i) q̇_k,
  /// the choice for which Ḃ − 2C is skew-symmetric. ∂B/∂q by fourth-order central differences
  /// (step 1e-3 rad; error about 1e-11 relative). Analysis and tests only, not the step.
  void coriolis_matrix(const JointVector& q_rad, const JointVector& qd_rad_s, JointMatrix& C) const;

  /// ½ q̇ᵀ B q̇.
  double kinetic_energy_J(const JointVector& q_rad, const JointVector& qd_rad_s) const;
  /// −Σ m g·x over all bodies (zero at the base origin).
  double potential_energy_J(const JointVector& q_rad) const;

  /// Pose of frame `link` (0 = base .. n) at q.
  Eigen::Isometry3d frame_pose(const JointVector& q_rad, int link) const;

 private:
  static constexpr int kMaxBodies = 2 * kMaxJoints + 1;  // links, motors, payload

  struct Body {
    int carrier = 0;  // link the body is fixed to (0 = base)
    double mass_kg = 0.0;
    Vec3 com_m = Vec3::Zero();          // in the carrier frame
    Mat3 inertia_kg_m2 = Mat3::Zero();  // about the CoM, carrier frame
    int spin_joint = -1;                // rotor: joint index (0-based) that spins it
    double gear_ratio = 0.0;
    Vec3 axis = Vec3::UnitZ();         // spin axis, carrier frame
    double axial_inertia_kg_m2 = 0.0;  // rotor: I_m (inertia_kg_m2 = I_t (1 − aaᵀ) + I_m aaᵀ)
    double transverse_inertia_kg_m2 = 0.0;  // rotor: I_t
  };

  // Articulated-body algorithm data (src/aba.cpp), rebuilt by the constructor and set_payload.
  // Each link's rigid bodies (link, motor masses it carries, payload) lumped into one, in the
  // link's frame about the frame's origin; each rotor a massless axisymmetric inertia on its
  // carrier; joints grouped so that every rotor's carrier and spin joint meet in one group.
  struct AbaLink {
    double mass_kg = 0.0;
    Vec3 first_moment_kg_m = Vec3::Zero();  // Σ m c
    Mat3 inertia_kg_m2 = Mat3::Zero();      // about the frame origin
  };
  struct AbaRotor {
    bool present = false;
    bool in_group = false;  // its joint is in a group of several joints
    int carrier = 0;        // link that carries it (0 = base), < its joint
    double gear_ratio = 0.0;
    double axial_kg_m2 = 0.0, transverse_kg_m2 = 0.0;
    Vec3 axis = Vec3::UnitZ();  // carrier frame, unit
  };
  void build_aba_bodies();

  // Per-configuration quantities in base coordinates.
  struct Frames {
    std::array<Mat3, kMaxJoints + 1> R;
    std::array<Vec3, kMaxJoints + 1> p_m;
  };
  struct Kinematics : Frames {
    std::array<Vec3, kMaxBodies> x_m;            // body CoM
    std::array<Vec3, kMaxBodies> axis;           // body spin axis
    std::array<Mat3, kMaxBodies> inertia_kg_m2;  // about CoM
  };

  // Frame poses only; kinematics() adds the bodies.
  void frames(const JointVector& q_rad, Frames& f) const;
  void kinematics(const JointVector& q_rad, Kinematics& k) const;
  // One Newton-Euler pass; kVelocity / kGravity switch off terms known to vanish.
  template <bool kVelocity, bool kGravity>
  void newton_euler(const Kinematics& k, const JointVector& qd_rad_s, const JointVector& qdd_rad_s2,
                    JointVector& tau_Nm) const;
  void mass_matrix_from(const Kinematics& k, JointMatrix& B) const;

  int n_ = 0;
  RotorTerms rotors_;
  Vec3 gravity_m_s2_;
  std::array<DhParams, kMaxJoints> dh_{};
  std::array<double, kMaxJoints> cos_alpha_{}, sin_alpha_{};
  std::array<Body, kMaxBodies> bodies_{};
  int body_count_ = 0;
  int payload_body_ = -1;
  std::array<AbaLink, kMaxJoints + 1> aba_links_{};  // [l], l = 1..n
  std::array<AbaRotor, kMaxJoints> aba_rotors_{};    // [joint index]
  std::array<int, kMaxJoints + 1> group_first_{};    // joint index where group g starts
  int group_count_ = 0;                              // group_first_[group_count_] = n
};

}  // namespace dservo::sim
