// Recursive Newton-Euler dynamics in base coordinates, with spinning rotors as extra bodies.
#include "dservo/sim/dynamics.hpp"

#include <Eigen/Cholesky>
#include <cmath>

namespace dservo::sim {

Dynamics::Dynamics(const ArmModel& model, RotorTerms rotors)
    : n_(model.dof()), rotors_(rotors), gravity_m_s2_(model.gravity_m_s2) {
  if (n_ < 1 || n_ > kMaxJoints) throw ModelError("Dynamics: the model needs 1 to 6 joints");
  const bool with_rotors = rotors == RotorTerms::kIncluded;
  for (int i = 0; i < n_; ++i) {
    const Joint& j = model.joints[static_cast<std::size_t>(i)];
    dh_[static_cast<std::size_t>(i)] = j.dh;
    cos_alpha_[static_cast<std::size_t>(i)] = std::cos(j.dh.alpha_rad);
    sin_alpha_[static_cast<std::size_t>(i)] = std::sin(j.dh.alpha_rad);
    Body& link = bodies_[static_cast<std::size_t>(body_count_++)];
    link.carrier = i + 1;
    link.mass_kg = j.link.mass_kg;
    link.com_m = j.link.com_m;
    link.inertia_kg_m2 = j.link.inertia_kg_m2;
  }
  for (int i = 0; i < n_; ++i) {
    const Drive& d = model.joints[static_cast<std::size_t>(i)].drive;
    Body& motor = bodies_[static_cast<std::size_t>(body_count_++)];
    motor.carrier = d.carrier_link;
    motor.mass_kg = d.motor_mass_kg;
    motor.com_m = d.motor_position_m;
    motor.axis = d.motor_axis.normalized();
    if (with_rotors) {
      // An axisymmetric rotor: its inertia tensor is the same at every spin angle, so it is
      // constant in the carrier frame and the spin only adds k_r q̇_i to its angular velocity.
      const Mat3 aa = motor.axis * motor.axis.transpose();
      motor.inertia_kg_m2 =
          d.rotor_transverse_inertia_kg_m2 * (Mat3::Identity() - aa) + d.rotor_inertia_kg_m2 * aa;
      motor.spin_joint = i;
      motor.gear_ratio = d.gear_ratio;
      motor.axial_inertia_kg_m2 = d.rotor_inertia_kg_m2;
      motor.transverse_inertia_kg_m2 = d.rotor_transverse_inertia_kg_m2;
    }
  }
  payload_body_ = body_count_++;
  Body& payload = bodies_[static_cast<std::size_t>(payload_body_)];
  payload.carrier = n_;
  set_payload(model.payload);
}

void Dynamics::set_payload(const Payload& payload) {
  Body& b = bodies_[static_cast<std::size_t>(payload_body_)];
  b.mass_kg = payload.mass_kg;
  b.com_m = payload.com_m;
  b.inertia_kg_m2 = payload.inertia_kg_m2;
  build_aba_bodies();
}

void Dynamics::frames(const JointVector& q_rad, Frames& k) const {
  k.R[0].setIdentity();
  k.p_m[0].setZero();
  for (int l = 1; l <= n_; ++l) {
    const auto il = static_cast<std::size_t>(l);
    const DhParams& dh = dh_[il - 1];
    const double theta = q_rad[l - 1] + dh.theta_offset_rad;
    const double ct = std::cos(theta), st = std::sin(theta);
    const double ca = cos_alpha_[il - 1], sa = sin_alpha_[il - 1];
    // R_l = R_{l-1} Rz(θ) Rx(α), column by column: x_l = ct x + st y, then y and z of the
    // frame turned by θ are turned by α about x_l.
    const Mat3& P = k.R[il - 1];
    const Vec3 x = ct * P.col(0) + st * P.col(1);
    const Vec3 y = ct * P.col(1) - st * P.col(0);
    Mat3& R = k.R[il];
    R.col(0) = x;
    R.col(1) = ca * y + sa * P.col(2);
    R.col(2) = ca * P.col(2) - sa * y;
    k.p_m[il] = k.p_m[il - 1] + dh.a_m * x + dh.d_m * P.col(2);
  }
}

void Dynamics::kinematics(const JointVector& q_rad, Kinematics& k) const {
  frames(q_rad, k);
  for (int b = 0; b < body_count_; ++b) {
    const auto ib = static_cast<std::size_t>(b);
    const Body& body = bodies_[ib];
    const auto c = static_cast<std::size_t>(body.carrier);
    k.x_m[ib] = k.p_m[c] + k.R[c] * body.com_m;
    k.axis[ib] = k.R[c] * body.axis;
    k.inertia_kg_m2[ib] = k.R[c] * body.inertia_kg_m2 * k.R[c].transpose();
  }
}

// Forward pass: angular velocity / acceleration of each link and the linear acceleration of
// its frame origin (gravity enters as an upward acceleration of the base). Backward pass:
// the wrench each link transmits to its predecessor, moments about the joint axis point
// p_{l-1}; τ_l is its component along z_{l-1}. A rotor's spin adds k_r z_m·N_rotor to the
// torque of its own joint (virtual work: ∂ω_rotor/∂q̇_i = k_r z_m).
template <bool kVelocity, bool kGravity>
void Dynamics::newton_euler(const Kinematics& k, const JointVector& qd_rad_s,
                            const JointVector& qdd_rad_s2, JointVector& tau_Nm) const {
  std::array<Vec3, kMaxJoints + 1> w, wd, a, f, nm;
  w[0].setZero();
  wd[0].setZero();
  if constexpr (kGravity) {
    a[0] = -gravity_m_s2_;
  } else {
    a[0].setZero();
  }
  for (int l = 1; l <= n_; ++l) {
    const auto il = static_cast<std::size_t>(l);
    const Vec3 z = k.R[il - 1].col(2);
    const Vec3 r = k.p_m[il] - k.p_m[il - 1];
    if constexpr (kVelocity) {
      w[il] = w[il - 1] + qd_rad_s[l - 1] * z;
      wd[il] = wd[il - 1] + qdd_rad_s2[l - 1] * z + qd_rad_s[l - 1] * w[il - 1].cross(z);
      a[il] = a[il - 1] + wd[il].cross(r) + w[il].cross(w[il].cross(r));
    } else {
      w[il].setZero();
      wd[il] = wd[il - 1] + qdd_rad_s2[l - 1] * z;
      a[il] = a[il - 1] + wd[il].cross(r);
    }
    f[il].setZero();
    nm[il].setZero();
  }
  tau_Nm.setZero(n_);
  for (int b = 0; b < body_count_; ++b) {
    const auto ib = static_cast<std::size_t>(b);
    const Body& body = bodies_[ib];
    const auto c = static_cast<std::size_t>(body.carrier);
    const Vec3 r = k.x_m[ib] - k.p_m[c];
    Vec3 acc = a[c] + wd[c].cross(r);
    Vec3 wb = w[c];
    Vec3 wdb = wd[c];
    if constexpr (kVelocity) acc += w[c].cross(w[c].cross(r));
    if (body.spin_joint >= 0) {
      const Vec3& zb = k.axis[ib];
      wdb += body.gear_ratio * qdd_rad_s2[body.spin_joint] * zb;
      if constexpr (kVelocity) {
        const Vec3 spin = body.gear_ratio * qd_rad_s[body.spin_joint] * zb;
        wb += spin;
        wdb += w[c].cross(spin);
      }
    }
    const Mat3& I = k.inertia_kg_m2[ib];
    const Vec3 F = body.mass_kg * acc;
    Vec3 N = I * wdb;
    if constexpr (kVelocity) N += wb.cross(I * wb);
    if (body.spin_joint >= 0) tau_Nm[body.spin_joint] += body.gear_ratio * k.axis[ib].dot(N);
    if (c > 0) {
      f[c] += F;
      nm[c] += N + (k.x_m[ib] - k.p_m[c - 1]).cross(F);
    }
  }
  for (int l = n_; l >= 1; --l) {
    const auto il = static_cast<std::size_t>(l);
    tau_Nm[l - 1] += k.R[il - 1].col(2).dot(nm[il]);
    if (l > 1) {
      f[il - 1] += f[il];
      nm[il - 1] += nm[il] + (k.p_m[il - 1] - k.p_m[il - 2]).cross(f[il]);
    }
  }
}

void Dynamics::mass_matrix_from(const Kinematics& k, JointMatrix& B) const {
  B.resize(n_, n_);
  JointVector zero = JointVector::Zero(n_);
  JointVector e = JointVector::Zero(n_);
  JointVector col(n_);
  for (int j = 0; j < n_; ++j) {
    e.setZero();
    e[j] = 1.0;
    newton_euler<false, false>(k, zero, e, col);
    B.col(j) = col;
  }
  // Exactly symmetric (the columns agree with the rows to rounding).
  const JointMatrix Bt = B.transpose();
  B = 0.5 * (B + Bt);
}

void Dynamics::mass_matrix(const JointVector& q_rad, JointMatrix& B) const {
  Kinematics k;
  kinematics(q_rad, k);
  mass_matrix_from(k, B);
}

void Dynamics::coriolis_times_velocity(const JointVector& q_rad, const JointVector& qd_rad_s,
                                       JointVector& c_qd_Nm) const {
  Kinematics k;
  kinematics(q_rad, k);
  const JointVector zero = JointVector::Zero(n_);
  newton_euler<true, false>(k, qd_rad_s, zero, c_qd_Nm);
}

void Dynamics::gravity(const JointVector& q_rad, JointVector& g_Nm) const {
  Kinematics k;
  kinematics(q_rad, k);
  const JointVector zero = JointVector::Zero(n_);
  newton_euler<false, true>(k, zero, zero, g_Nm);
}

void Dynamics::inverse_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                                const JointVector& qdd_rad_s2, JointVector& tau_Nm) const {
  Kinematics k;
  kinematics(q_rad, k);
  newton_euler<true, true>(k, qd_rad_s, qdd_rad_s2, tau_Nm);
}

void Dynamics::terms(const JointVector& q_rad, const JointVector& qd_rad_s, JointMatrix& B,
                     JointVector& c_qd_Nm, JointVector& g_Nm) const {
  Kinematics k;
  kinematics(q_rad, k);
  mass_matrix_from(k, B);
  const JointVector zero = JointVector::Zero(n_);
  newton_euler<true, false>(k, qd_rad_s, zero, c_qd_Nm);
  newton_euler<false, true>(k, zero, zero, g_Nm);
}

void Dynamics::forward_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                                const JointVector& tau_Nm, JointVector& qdd_rad_s2) const {
  Kinematics k;
  kinematics(q_rad, k);
  JointMatrix B;
  mass_matrix_from(k, B);
  const JointVector zero = JointVector::Zero(n_);
  JointVector h(n_);  // C q̇ + g in one pass
  newton_euler<true, true>(k, qd_rad_s, zero, h);
  const JointVector rhs = tau_Nm - h;
  Eigen::LLT<JointMatrix> llt(B);
  qdd_rad_s2 = llt.solve(rhs);
}

void Dynamics::forward_dynamics(const JointVector& q_rad, const JointVector& qd_rad_s,
                                const JointVector& tau_Nm, std::uint32_t held_mask,
                                JointVector& qdd_rad_s2) const {
  const std::uint32_t held = held_mask & ((1u << static_cast<unsigned>(n_)) - 1u);
  if (held == 0u) {
    forward_dynamics(q_rad, qd_rad_s, tau_Nm, qdd_rad_s2);
    return;
  }
  JointMatrix B;
  JointVector c_qd(n_), g(n_);
  terms(q_rad, qd_rad_s, B, c_qd, g);
  // Gather the driven joints' rows and columns; the held joints' q̈ is zero, so their columns
  // drop out of the driven rows.
  std::array<int, kMaxJoints> driven{};
  int nd = 0;
  for (int i = 0; i < n_; ++i) {
    if (((held >> i) & 1u) == 0u) driven[static_cast<std::size_t>(nd++)] = i;
  }
  qdd_rad_s2 = JointVector::Zero(n_);
  if (nd == 0) return;
  JointMatrix Bdd(nd, nd);
  JointVector rhs(nd);
  for (int r = 0; r < nd; ++r) {
    const int i = driven[static_cast<std::size_t>(r)];
    rhs[r] = tau_Nm[i] - c_qd[i] - g[i];
    for (int c = 0; c < nd; ++c) Bdd(r, c) = B(i, driven[static_cast<std::size_t>(c)]);
  }
  Eigen::LLT<JointMatrix> llt(Bdd);  // a principal submatrix of a positive definite B
  const JointVector x = llt.solve(rhs);
  for (int r = 0; r < nd; ++r) qdd_rad_s2[driven[static_cast<std::size_t>(r)]] = x[r];
}

void Dynamics::forward_dynamics(ForwardDynamics method, const JointVector& q_rad,
                                const JointVector& qd_rad_s, const JointVector& tau_Nm,
                                std::uint32_t held_mask, JointVector& qdd_rad_s2) const {
  if (method == ForwardDynamics::kArticulatedBody) {
    forward_dynamics_aba(q_rad, qd_rad_s, tau_Nm, held_mask, qdd_rad_s2);
  } else {
    forward_dynamics(q_rad, qd_rad_s, tau_Nm, held_mask, qdd_rad_s2);
  }
}

void Dynamics::coriolis_matrix(const JointVector& q_rad, const JointVector& qd_rad_s,
                               JointMatrix& C) const {
  constexpr double h = 1e-3;
  std::array<JointMatrix, kMaxJoints> dB;
  JointMatrix Bp1, Bm1, Bp2, Bm2;
  for (int k = 0; k < n_; ++k) {
    JointVector q = q_rad;
    q[k] = q_rad[k] + h;
    mass_matrix(q, Bp1);
    q[k] = q_rad[k] - h;
    mass_matrix(q, Bm1);
    q[k] = q_rad[k] + 2.0 * h;
    mass_matrix(q, Bp2);
    q[k] = q_rad[k] - 2.0 * h;
    mass_matrix(q, Bm2);
    dB[static_cast<std::size_t>(k)] = (8.0 * (Bp1 - Bm1) - (Bp2 - Bm2)) / (12.0 * h);
  }
  C.setZero(n_, n_);
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < n_; ++j) {
      double c = 0.0;
      for (int k = 0; k < n_; ++k) {
        c += 0.5 *
             (dB[static_cast<std::size_t>(k)](i, j) + dB[static_cast<std::size_t>(j)](i, k) -
              dB[static_cast<std::size_t>(i)](j, k)) *
             qd_rad_s[k];
      }
      C(i, j) = c;
    }
  }
}

double Dynamics::kinetic_energy_J(const JointVector& q_rad, const JointVector& qd_rad_s) const {
  JointMatrix B;
  mass_matrix(q_rad, B);
  return 0.5 * qd_rad_s.dot(B * qd_rad_s);
}

double Dynamics::potential_energy_J(const JointVector& q_rad) const {
  Kinematics k;
  kinematics(q_rad, k);
  double u = 0.0;
  for (int b = 0; b < body_count_; ++b) {
    const auto ib = static_cast<std::size_t>(b);
    u -= bodies_[ib].mass_kg * gravity_m_s2_.dot(k.x_m[ib]);
  }
  return u;
}

Eigen::Isometry3d Dynamics::frame_pose(const JointVector& q_rad, int link) const {
  Kinematics k;
  kinematics(q_rad, k);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const auto il = static_cast<std::size_t>(link);
  T.linear() = k.R[il];
  T.translation() = k.p_m[il];
  return T;
}

}  // namespace dservo::sim
