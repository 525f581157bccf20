// Forward dynamics of (1) by Featherstone's articulated-body algorithm (ABA), geared rotors
// included exactly as dynamics.hpp defines them.
//
// Coordinates. Spatial vectors [angular; linear] in base coordinates about the base origin
// (Plücker): a motion v = (ω, v_O) with v_O the velocity of the body point at the origin, a
// force f = (n_O, f). One frame for every body, so no transforms between links; the links'
// inertias are turned into it once per call. Gravity is the base accelerating upwards,
// a_0 = (0, −g).
//
// Bodies. Link l lumps what is rigidly fixed to it (the link, the motor masses it carries, the
// payload on the last link): spatial inertia I_l. Rotor i (joint i, carried by link c < i) is
// a massless axisymmetric inertia I_r = I_t (1 − a aᵀ) + I_m a aᵀ about its centre (its mass
// is a point mass of the carrier), turning at ω_c + k_r q̇_i a. Since I_r a = I_m a and the
// spin does not move the centre, only its angular motion counts:
//   ω_r = ω_c + k_r q̇_i a,  ω̇_r = ω̇_c + k_r q̈_i a + k_r q̇_i ω_c × a,
//   N_r = I_r ω̇_r + ω_r × I_r ω_r,
//   kinetic energy ½ ω_cᵀ I_r ω_c + k_r I_m (a·ω_c) q̇_i + ½ k_r² I_m q̇_i²,
// i.e. the rotor turning with its carrier, the coupling k_r I_m a·z_j with every joint j that
// moves the carrier, and k_r² I_m on the diagonal: the same terms as B and C q̇ of the
// Newton-Euler code (dynamics.cpp), so the same q̈.
//
// Equations. By virtual power, τ_i = Σ_b J_{b,i}ᵀ f_b over every body b, with
// f_b = I_b a_b + v_b ×* I_b v_b and J_{b,i} = ∂v_b/∂q̇_i: S_i = (z_{i−1}, p_{i−1} × z_{i−1})
// for the bodies beyond joint i, R_i = (k_r a, 0) for rotor i.
//
// One joint per step (rotor i on link i − 1, the default placement). Everything beyond joint
// i, the articulated body of links i..n (IA_i, pA_i) and rotor i, hangs from link i − 1 and
// moves with a_{i−1} and q̈_i alone:
//   a_i = a_{i−1} + S_i q̈_i + c_i,  c_i = q̇_i v_{i−1} ×m S_i,
//   α_r = α_{i−1} + k_r a q̈_i + ĉ_r,  ĉ_r = k_r q̇_i ω_{i−1} × a.
// Hence τ_i = Uᵀ a_{i−1} + D q̈_i + S_iᵀ (IA_i c_i + pA_i) + k_r aᵀ b_r, b_r = I_r ĉ_r + ω_r × I_r ω_r,
//   U = IA_i S_i + (k_r I_m a, 0),  D = S_iᵀ IA_i S_i + k_r² I_m,
//   q̈_i = (u − Uᵀ a_{i−1}) / D,  u = τ_i − S_iᵀ (IA_i c_i + pA_i),
// where k_r aᵀ b_r has gone because it is zero: I_r ĉ_r = I_t ĉ_r and
// ω_r × I_r ω_r = (I_m − I_t)(a·ω_r) ω_r × a are both perpendicular to a,
// and the force on link i − 1 is
//   (IA_i + I_r − U Uᵀ/D) a_{i−1} + IA_i c_i + pA_i + (b_r, 0) + U u/D,
// which is the articulated inertia and bias passed to link i − 1: Featherstone's step with the
// rotor as a second body driven by the same joint variable.
//
// A rotor carried further back (c < i − 1, e.g. a wrist motor in the forearm) ties joint i to
// link c, a loop in the tree. Joints c + 1..i are then taken as one group, a multi-DoF step of
// the same recursion (the group's bodies with Jacobian columns J_b in the group's joints:
// M_g = Σ J_bᵀ I_b J_b, U_g = Σ I_b J_b, constraint embedding). A held joint has q̈ = 0
// prescribed: it passes its subtree up rigidly (no U Uᵀ/D), which solves exactly the driven
// rows and columns of (1), as Dynamics::forward_dynamics with a mask does by LLT.
#include <Eigen/Cholesky>

#include "dservo/sim/dynamics.hpp"

namespace dservo::sim {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

Mat3 skew(const Vec3& v) {
  Mat3 m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// v ×m m (motion cross product).
Vec6 cross_motion(const Vec6& v, const Vec6& m) {
  const Vec3 w = v.head<3>();
  Vec6 r;
  r.head<3>() = w.cross(m.head<3>());
  r.tail<3>() = w.cross(m.tail<3>()) + v.tail<3>().cross(m.head<3>());
  return r;
}

// v ×* f (force cross product).
Vec6 cross_force(const Vec6& v, const Vec6& f) {
  const Vec3 w = v.head<3>();
  Vec6 r;
  r.head<3>() = w.cross(f.head<3>()) + v.tail<3>().cross(f.tail<3>());
  r.tail<3>() = w.cross(f.tail<3>());
  return r;
}

// Per-call storage, all on the stack.
struct Rotor {
  Vec3 axis;      // world
  Mat3 inertia;   // I_r, world, about its centre
  Vec3 bias_Nm;   // b_r = I_r ĉ_r + ω_r × I_r ω_r
};
using GroupJacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxJoints>;
using RotorJacobian = Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxJoints>;
using GroupGain = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::ColMajor, kMaxJoints, 6>;

}  // namespace

void Dynamics::build_aba_bodies() {
  for (AbaLink& l : aba_links_) l = AbaLink{};
  for (AbaRotor& r : aba_rotors_) r = AbaRotor{};
  for (int b = 0; b < body_count_; ++b) {
    const Body& body = bodies_[static_cast<std::size_t>(b)];
    if (body.spin_joint >= 0) {
      AbaRotor& r = aba_rotors_[static_cast<std::size_t>(body.spin_joint)];
      r.present = true;
      r.carrier = body.carrier;
      r.gear_ratio = body.gear_ratio;
      r.axial_kg_m2 = body.axial_inertia_kg_m2;
      r.transverse_kg_m2 = body.transverse_inertia_kg_m2;
      r.axis = body.axis;
    }
    if (body.carrier == 0) continue;  // on the base: does not move
    AbaLink& l = aba_links_[static_cast<std::size_t>(body.carrier)];
    const Vec3& c = body.com_m;
    l.mass_kg += body.mass_kg;
    l.first_moment_kg_m += body.mass_kg * c;
    l.inertia_kg_m2 += body.mass_kg * (c.squaredNorm() * Mat3::Identity() - c * c.transpose());
    // A rotor's own inertia is its separate body; everything else is rigid on the link.
    if (body.spin_joint < 0) l.inertia_kg_m2 += body.inertia_kg_m2;
  }
  // A group may start at joint k only if no rotor of a later joint rides on a link before k
  // (its carrier and its joint would fall into different groups).
  group_count_ = 0;
  for (int k = 0; k < n_; ++k) {
    bool may_start = true;
    for (int j = k; j < n_; ++j) {
      const AbaRotor& r = aba_rotors_[static_cast<std::size_t>(j)];
      if (r.present && r.carrier < k) may_start = false;
    }
    if (k == 0 || may_start) group_first_[static_cast<std::size_t>(group_count_++)] = k;
  }
  group_first_[static_cast<std::size_t>(group_count_)] = n_;
}

void Dynamics::forward_dynamics_aba(const JointVector& q_rad, const JointVector& qd_rad_s,
                                    const JointVector& tau_Nm, JointVector& qdd_rad_s2) const {
  forward_dynamics_aba(q_rad, qd_rad_s, tau_Nm, 0u, qdd_rad_s2);
}

void Dynamics::forward_dynamics_aba(const JointVector& q_rad, const JointVector& qd_rad_s,
                                    const JointVector& tau_Nm, std::uint32_t held_mask,
                                    JointVector& qdd_rad_s2) const {
  Frames k;
  frames(q_rad, k);
  std::array<Mat6, kMaxJoints + 1> IA;   // articulated inertia of link l's subtree
  std::array<Vec6, kMaxJoints + 1> pA;   // its bias force
  std::array<Vec6, kMaxJoints + 1> v;    // link velocity
  std::array<Vec6, kMaxJoints + 1> S;    // joint l's motion axis (joint l moves link l)
  std::array<Vec6, kMaxJoints + 1> c;    // velocity-product acceleration of joint l
  std::array<Vec6, kMaxJoints + 1> a;    // link acceleration
  std::array<Rotor, kMaxJoints> rotor;   // [joint index]
  // One-joint steps: U, D, u; group steps: q̈_free = y − X a_parent.
  std::array<Vec6, kMaxJoints> U;
  std::array<double, kMaxJoints> D{}, u{};
  std::array<GroupGain, kMaxJoints> X;
  std::array<JointVector, kMaxJoints> y;

  // Outward pass: velocities, velocity-product terms, rigid inertias in base coordinates.
  v[0].setZero();
  IA[0].setZero();
  pA[0].setZero();
  for (int l = 1; l <= n_; ++l) {
    const auto il = static_cast<std::size_t>(l);
    const Vec3 z = k.R[il - 1].col(2);
    const Vec3& o = k.p_m[il - 1];
    S[il].head<3>() = z;
    S[il].tail<3>() = o.cross(z);
    const double qd = qd_rad_s[l - 1];
    v[il] = v[il - 1] + qd * S[il];
    c[il] = qd * cross_motion(v[il - 1], S[il]);

    const AbaLink& body = aba_links_[il];
    const Mat3& R = k.R[il];
    const Vec3& p = k.p_m[il];
    const Vec3 g = R * body.first_moment_kg_m;  // Σ m (R c) about the frame origin
    const Vec3 h = body.mass_kg * p + g;         // about the base origin
    Mat3 I = R * body.inertia_kg_m2 * R.transpose();
    I += (body.mass_kg * p.squaredNorm() + 2.0 * p.dot(g)) * Mat3::Identity() -
         body.mass_kg * p * p.transpose() - p * g.transpose() - g * p.transpose();
    Mat6& M = IA[il];
    M.topLeftCorner<3, 3>() = I;
    M.topRightCorner<3, 3>() = skew(h);
    M.bottomLeftCorner<3, 3>() = -skew(h);
    M.bottomRightCorner<3, 3>() = body.mass_kg * Mat3::Identity();
    pA[il] = cross_force(v[il], M * v[il]);
  }
  for (int i = 0; i < n_; ++i) {
    const AbaRotor& r = aba_rotors_[static_cast<std::size_t>(i)];
    if (!r.present) continue;
    Rotor& x = rotor[static_cast<std::size_t>(i)];
    const auto cr = static_cast<std::size_t>(r.carrier);
    x.axis = k.R[cr] * r.axis;
    x.inertia = r.transverse_kg_m2 * Mat3::Identity() +
                (r.axial_kg_m2 - r.transverse_kg_m2) * x.axis * x.axis.transpose();
    const Vec3 w_c = v[cr].head<3>();
    const double spin = r.gear_ratio * qd_rad_s[i];
    const Vec3 w_r = w_c + spin * x.axis;
    x.bias_Nm = x.inertia * (spin * w_c.cross(x.axis)) + w_r.cross(x.inertia * w_r);
  }

  // Inward pass, group by group from the tip.
  for (int grp = group_count_ - 1; grp >= 0; --grp) {
    const int first = group_first_[static_cast<std::size_t>(grp)];
    const int last = group_first_[static_cast<std::size_t>(grp + 1)] - 1;
    const auto parent = static_cast<std::size_t>(first);  // link before the group's first joint
    if (first == last) {
      const int i = first;
      const auto ii = static_cast<std::size_t>(i);
      const auto l = ii + 1;
      const Vec6 IS = IA[l] * S[l];
      const Vec6 bias = IA[l] * c[l] + pA[l];
      Vec6 Ui = IS;
      double Di = S[l].dot(IS);
      const double ui = tau_Nm[i] - S[l].dot(bias);
      const AbaRotor& r = aba_rotors_[ii];
      if (r.present) {
        const Rotor& x = rotor[ii];
        Ui.head<3>() += (r.gear_ratio * r.axial_kg_m2) * x.axis;
        Di += r.gear_ratio * r.gear_ratio * r.axial_kg_m2;
        // u has no rotor term: k_r aᵀ b_r = 0 (see the top of the file).
      }
      U[ii] = Ui;
      D[ii] = Di;
      u[ii] = ui;
      if (parent == 0) continue;  // the base takes any force
      const bool held = ((held_mask >> i) & 1u) != 0u;
      if (held) {
        IA[parent] += IA[l];
        pA[parent] += bias;
      } else {
        const Vec6 Ud = Ui / Di;
        IA[parent] += IA[l];
        IA[parent].noalias() -= Ud * Ui.transpose();
        pA[parent] += bias + Ud * ui;
      }
      if (r.present) {
        IA[parent].topLeftCorner<3, 3>() += rotor[ii].inertia;
        pA[parent].head<3>() += rotor[ii].bias_Nm;
      }
      continue;
    }

    // A group of m joints first..last (links first+1..last+1), parent link `first`.
    const int m = last - first + 1;
    GroupJacobian J = GroupJacobian::Zero(6, m);
    for (int col = 0; col < m; ++col) J.col(col) = S[static_cast<std::size_t>(first + 1 + col)];
    GroupJacobian Ug = GroupJacobian::Zero(6, m);
    JointMatrix Mg = JointMatrix::Zero(m, m);
    JointVector ub = JointVector::Zero(m);
    Vec6 beta = Vec6::Zero();
    Mat6 I_total = Mat6::Zero();
    std::array<Vec6, kMaxJoints + 1> kappa;  // Σ c over the group's joints up to link l
    Vec6 kap = Vec6::Zero();
    for (int col = 0; col < m; ++col) {
      const auto l = static_cast<std::size_t>(first + 1 + col);
      kap += c[l];
      kappa[l] = kap;
      const int cols = col + 1;
      const GroupJacobian F = IA[l] * J.leftCols(cols);
      Ug.leftCols(cols) += F;
      Mg.topLeftCorner(cols, cols) += J.leftCols(cols).transpose() * F;
      const Vec6 b = IA[l] * kap + pA[l];
      beta += b;
      ub.head(cols) += J.leftCols(cols).transpose() * b;
      I_total += IA[l];
    }
    for (int i = first; i <= last; ++i) {
      const AbaRotor& r = aba_rotors_[static_cast<std::size_t>(i)];
      if (!r.present) continue;
      const Rotor& x = rotor[static_cast<std::size_t>(i)];
      RotorJacobian Jr = RotorJacobian::Zero(3, m);
      for (int col = 0; first + 1 + col <= r.carrier; ++col) Jr.col(col) = J.col(col).head<3>();
      Jr.col(i - first) += r.gear_ratio * x.axis;
      const RotorJacobian Fr = x.inertia * Jr;
      Ug.topRows<3>() += Fr;
      Mg += Jr.transpose() * Fr;
      Vec3 b = x.bias_Nm;
      if (r.carrier > first) b += x.inertia * kappa[static_cast<std::size_t>(r.carrier)].head<3>();
      beta.head<3>() += b;
      ub += Jr.transpose() * b;
      I_total.topLeftCorner<3, 3>() += x.inertia;
    }
    std::array<int, kMaxJoints> free_col{};
    int nf = 0;
    for (int col = 0; col < m; ++col) {
      if (((held_mask >> (first + col)) & 1u) == 0u) free_col[static_cast<std::size_t>(nf++)] = col;
    }
    GroupGain& Xg = X[static_cast<std::size_t>(grp)];
    JointVector& yg = y[static_cast<std::size_t>(grp)];
    Xg.resize(nf, 6);
    yg.resize(nf);
    if (nf > 0) {
      JointMatrix Mf(nf, nf);
      GroupJacobian Uf(6, nf);
      JointVector uf(nf);
      for (int r = 0; r < nf; ++r) {
        const int cr = free_col[static_cast<std::size_t>(r)];
        Uf.col(r) = Ug.col(cr);
        uf[r] = tau_Nm[first + cr] - ub[cr];
        for (int s = 0; s < nf; ++s) Mf(r, s) = Mg(cr, free_col[static_cast<std::size_t>(s)]);
      }
      const Eigen::LLT<JointMatrix> llt(Mf);
      Xg = llt.solve(Uf.transpose());
      yg = llt.solve(uf);
      if (parent != 0) {
        I_total.noalias() -= Uf * Xg;
        beta.noalias() += Uf * yg;
      }
    }
    if (parent != 0) {
      IA[parent] += I_total;
      pA[parent] += beta;
    }
  }

  // Outward pass: accelerations.
  qdd_rad_s2.resize(n_);
  a[0].head<3>().setZero();
  a[0].tail<3>() = -gravity_m_s2_;
  for (int grp = 0; grp < group_count_; ++grp) {
    const int first = group_first_[static_cast<std::size_t>(grp)];
    const int last = group_first_[static_cast<std::size_t>(grp + 1)] - 1;
    if (first == last) {
      const auto ii = static_cast<std::size_t>(first);
      const bool held = ((held_mask >> first) & 1u) != 0u;
      const double qdd = held ? 0.0 : (u[ii] - U[ii].dot(a[ii])) / D[ii];
      qdd_rad_s2[first] = qdd;
      a[ii + 1] = a[ii] + qdd * S[ii + 1] + c[ii + 1];
      continue;
    }
    const GroupGain& Xg = X[static_cast<std::size_t>(grp)];
    const JointVector& yg = y[static_cast<std::size_t>(grp)];
    const Vec6& a_parent = a[static_cast<std::size_t>(first)];
    for (int i = first; i <= last; ++i) qdd_rad_s2[i] = 0.0;
    int r = 0;
    for (int i = first; i <= last; ++i) {
      if (((held_mask >> i) & 1u) != 0u) continue;
      qdd_rad_s2[i] = yg[r] - Xg.row(r).transpose().dot(a_parent);
      ++r;
    }
    for (int i = first; i <= last; ++i) {
      const auto l = static_cast<std::size_t>(i + 1);
      a[l] = a[l - 1] + qdd_rad_s2[i] * S[l] + c[l];
    }
  }
}

}  // namespace dservo::sim
