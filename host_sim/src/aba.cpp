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
// Hence τ_i = Uᵀ a_{i−1} + D q̈_i + S_iᵀ (IA_i c_i + pA_i) + k_r aᵀ b_r,
//   b_r = I_r ĉ_r + ω_r × I_r ω_r,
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

// The one-joint steps work on plain arrays (a spatial vector is 6 doubles, a 6x6 matrix 36 in
// column-major order) with small forced-inline kernels, and build vectors in locals before
// storing them: GCC 12 called many small Eigen expressions on 3- and 6-vectors out of line,
// and a vector stored in halves and read back whole stalls on store forwarding. Together with
// -O3 for this file (host_sim/CMakeLists.txt) that took the PUMA 560 with rotors from 13 700
// to 10 100 instructions per call (callgrind) and about 1.8 µs to 0.65-0.85 µs CPU time
// (tests/bench/dynamics_bench.cpp, 2026-12-14, shared 2-core AMD EPYC).
#define DSERVO_ABA_INLINE [[gnu::always_inline]] inline

DSERVO_ABA_INLINE void cross(const double* a, const double* b, double* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}
DSERVO_ABA_INLINE double dot6(const double* a, const double* b) {
  double s = 0.0;
  for (int i = 0; i < 6; ++i) s += a[i] * b[i];
  return s;
}
// out = s (v ×m m)
DSERVO_ABA_INLINE void cross_motion(const double* v, const double* m, double s, double* out) {
  double t0[3], t1[3], t2[3];
  cross(v, m, t0);
  cross(v, m + 3, t1);
  cross(v + 3, m, t2);
  for (int i = 0; i < 3; ++i) {
    out[i] = s * t0[i];
    out[3 + i] = s * (t1[i] + t2[i]);
  }
}
// y = A x, z = A w in one pass over A's columns.
DSERVO_ABA_INLINE void mul2(const double* A, const double* x, const double* w, double* y,
                            double* z) {
  for (int i = 0; i < 6; ++i) {
    y[i] = 0.0;
    z[i] = 0.0;
  }
  for (int j = 0; j < 6; ++j) {
    const double xj = x[j], wj = w[j];
    for (int i = 0; i < 6; ++i) {
      y[i] += A[i + 6 * j] * xj;
      z[i] += A[i + 6 * j] * wj;
    }
  }
}

// Per-call storage, all on the stack.
struct Rotor {
  Vec3 axis;     // world
  Vec3 bias_Nm;  // b_r = I_r ĉ_r + ω_r × I_r ω_r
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
  for (int grp = 0; grp < group_count_; ++grp) {
    const int first = group_first_[static_cast<std::size_t>(grp)];
    const int last = group_first_[static_cast<std::size_t>(grp + 1)] - 1;
    for (int i = first; i <= last; ++i)
      aba_rotors_[static_cast<std::size_t>(i)].in_group = last > first;
  }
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
  std::array<Mat6, kMaxJoints + 1> IA;  // articulated inertia of link l's subtree
  std::array<Vec6, kMaxJoints + 1> pA;  // its bias force
  std::array<Vec6, kMaxJoints + 1> v;   // link velocity
  std::array<Vec6, kMaxJoints + 1> S;   // joint l's motion axis (joint l moves link l)
  std::array<Vec6, kMaxJoints + 1> c;   // velocity-product acceleration of joint l
  std::array<Vec6, kMaxJoints + 1> a;   // link acceleration
  std::array<Rotor, kMaxJoints> rotor;  // [joint index]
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
    // Computed in locals and stored once: reading back a vector freshly stored in halves stalls
    // the loads on store forwarding (before, the rotors' steps cost 43 % more time for 12 %
    // more instructions).
    const double* z = k.R[il - 1].data() + 6;  // z_{l-1}: column 2
    const double* o = k.p_m[il - 1].data();
    const double Sl[6] = {z[0],
                          z[1],
                          z[2],
                          o[1] * z[2] - o[2] * z[1],
                          o[2] * z[0] - o[0] * z[2],
                          o[0] * z[1] - o[1] * z[0]};
    const double qd = qd_rad_s[l - 1];
    const double* vp = v[il - 1].data();
    double vl[6], cl[6];
    for (int i = 0; i < 6; ++i) vl[i] = vp[i] + qd * Sl[i];
    cross_motion(vp, Sl, qd, cl);
    for (int i = 0; i < 6; ++i) {
      S[il][i] = Sl[i];
      v[il][i] = vl[i];
      c[il][i] = cl[i];
    }

    // Link l's rigid body about the base origin: mass m, first moment h = m p + R h_l,
    // rotational inertia R I_l Rᵀ + (p·(h + g)) 1 − h pᵀ − p gᵀ with g = R h_l (parallel
    // axes from the frame origin p); spatial inertia [[I, h×], [h×ᵀ, m 1]].
    const AbaLink& body = aba_links_[il];
    const double* R = k.R[il].data();  // column-major: R[r + 3 c]
    const double* p = k.p_m[il].data();
    const double* Il = body.inertia_kg_m2.data();
    const double* hl = body.first_moment_kg_m.data();
    const double m = body.mass_kg;
    double g[3], h[3], RI[9];
    for (int r = 0; r < 3; ++r) {
      g[r] = R[r] * hl[0] + R[r + 3] * hl[1] + R[r + 6] * hl[2];
      h[r] = m * p[r] + g[r];
      for (int col = 0; col < 3; ++col) {
        RI[r + 3 * col] =
            R[r] * Il[3 * col] + R[r + 3] * Il[1 + 3 * col] + R[r + 6] * Il[2 + 3 * col];
      }
    }
    const double diag = p[0] * (h[0] + g[0]) + p[1] * (h[1] + g[1]) + p[2] * (h[2] + g[2]);
    double I[9];
    for (int col = 0; col < 3; ++col) {
      for (int r = 0; r < 3; ++r) {
        I[r + 3 * col] = RI[r] * R[col] + RI[r + 3] * R[col + 3] + RI[r + 6] * R[col + 6] -
                         h[r] * p[col] - p[r] * g[col];
      }
      I[4 * col] += diag;
    }
    double* M = IA[il].data();  // M[row + 6 col]
    for (int col = 0; col < 3; ++col) {
      for (int r = 0; r < 3; ++r) {
        M[r + 6 * col] = I[r + 3 * col];
        M[3 + r + 6 * (3 + col)] = r == col ? m : 0.0;
      }
    }
    M[3] = 0.0, M[4] = -h[2], M[5] = h[1];     // col 0, rows 3-5: h×ᵀ
    M[9] = h[2], M[10] = 0.0, M[11] = -h[0];   // col 1
    M[15] = -h[1], M[16] = h[0], M[17] = 0.0;  // col 2
    M[18] = 0.0, M[19] = h[2], M[20] = -h[1];  // col 3, rows 0-2: h×
    M[24] = -h[2], M[25] = 0.0, M[26] = h[0];  // col 4
    M[30] = h[1], M[31] = -h[0], M[32] = 0.0;  // col 5
    // p = v ×* (I v), with I v = (I ω + h × v_O, m v_O − h × ω).
    const double* w = vl;
    const double* vo = vl + 3;
    double hv[3], hw[3], n[3], f[3];
    cross(h, vo, hv);
    cross(h, w, hw);
    for (int r = 0; r < 3; ++r) {
      n[r] = I[r] * w[0] + I[r + 3] * w[1] + I[r + 6] * w[2] + hv[r];
      f[r] = m * vo[r] - hw[r];
    }
    double wn[3], vf[3], wf[3];
    cross(w, n, wn);
    cross(vo, f, vf);
    cross(w, f, wf);
    for (int r = 0; r < 3; ++r) {
      pA[il][r] = wn[r] + vf[r];
      pA[il][3 + r] = wf[r];
    }
  }
  for (int i = 0; i < n_; ++i) {
    const AbaRotor& r = aba_rotors_[static_cast<std::size_t>(i)];
    if (!r.present) continue;
    Rotor& x = rotor[static_cast<std::size_t>(i)];
    const auto cr = static_cast<std::size_t>(r.carrier);
    const double* Rc = k.R[cr].data();
    const double* al = r.axis.data();
    double aw[3];
    for (int row = 0; row < 3; ++row) {
      aw[row] = Rc[row] * al[0] + Rc[row + 3] * al[1] + Rc[row + 6] * al[2];
    }
    // b_r = I_r ĉ_r + ω_r × I_r ω_r = (ω_c × a) (I_m s + (I_m − I_t) a·ω_c), s = k_r q̇_i:
    // I_r ĉ_r = I_t ĉ_r and ω_r × I_r ω_r = (I_m − I_t)(a·ω_r) ω_r × a, with ω_r × a = ω_c × a.
    const double* w_c = v[cr].data();
    const double spin = r.gear_ratio * qd_rad_s[i];
    const double dI = r.axial_kg_m2 - r.transverse_kg_m2;
    double wa[3];
    cross(w_c, aw, wa);
    const double scale =
        r.axial_kg_m2 * spin + dI * (aw[0] * w_c[0] + aw[1] * w_c[1] + aw[2] * w_c[2]);
    x.axis = Vec3(aw[0], aw[1], aw[2]);
    x.bias_Nm = Vec3(scale * wa[0], scale * wa[1], scale * wa[2]);
    if (r.in_group || cr == 0) continue;
    // A one-joint step passes the rotor up to its carrier rigidly (the I_r and b_r of the
    // derivation above): added to the carrier's own body here, once.
    double* P = IA[cr].data();
    double* pp = pA[cr].data();
    for (int col = 0; col < 3; ++col) {
      for (int row = 0; row < 3; ++row) P[row + 6 * col] += dI * aw[row] * aw[col];
      P[7 * col] += r.transverse_kg_m2;
      pp[col] += x.bias_Nm[col];
    }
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
      const double* A = IA[l].data();
      const double* Sl = S[l].data();
      double* Ui = U[ii].data();
      double bias[6];
      mul2(A, Sl, c[l].data(), Ui, bias);  // IA S, IA c
      const double* pl = pA[l].data();
      for (int r = 0; r < 6; ++r) bias[r] += pl[r];
      double Di = dot6(Sl, Ui);
      const double ui = tau_Nm[i] - dot6(Sl, bias);
      const AbaRotor& r = aba_rotors_[ii];
      if (r.present) {
        // U += (k_r I_m a, 0), D += k_r² I_m; u has no rotor term (k_r aᵀ b_r = 0, above); the
        // rotor's I_r and b_r are already in the carrier's body (outward pass).
        const double kI = r.gear_ratio * r.axial_kg_m2;
        const double* axis = rotor[ii].axis.data();
        const double add[6] = {kI * axis[0], kI * axis[1], kI * axis[2], 0.0, 0.0, 0.0};
        for (int row = 0; row < 6; ++row) Ui[row] += add[row];
        Di += r.gear_ratio * kI;
      }
      D[ii] = Di;
      u[ii] = ui;
      if (parent == 0) continue;  // the base takes any force
      double* P = IA[parent].data();
      double* pp = pA[parent].data();
      const bool held = ((held_mask >> i) & 1u) != 0u;
      if (held) {
        for (int e = 0; e < 36; ++e) P[e] += A[e];
        for (int row = 0; row < 6; ++row) pp[row] += bias[row];
      } else {
        const double inv = 1.0 / Di;
        double Ud[6];
        for (int row = 0; row < 6; ++row) Ud[row] = Ui[row] * inv;
        for (int col = 0; col < 6; ++col) {
          for (int row = 0; row < 6; ++row)
            P[row + 6 * col] += A[row + 6 * col] - Ud[row] * Ui[col];
        }
        for (int row = 0; row < 6; ++row) pp[row] += bias[row] + ui * Ud[row];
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
      const Mat3 I_r = r.transverse_kg_m2 * Mat3::Identity() +
                       (r.axial_kg_m2 - r.transverse_kg_m2) * x.axis * x.axis.transpose();
      RotorJacobian Jr = RotorJacobian::Zero(3, m);
      for (int col = 0; first + 1 + col <= r.carrier; ++col) Jr.col(col) = J.col(col).head<3>();
      Jr.col(i - first) += r.gear_ratio * x.axis;
      const RotorJacobian Fr = I_r * Jr;
      Ug.topRows<3>() += Fr;
      Mg += Jr.transpose() * Fr;
      Vec3 b = x.bias_Nm;
      if (r.carrier > first) b += I_r * kappa[static_cast<std::size_t>(r.carrier)].head<3>();
      beta.head<3>() += b;
      ub += Jr.transpose() * b;
      I_total.topLeftCorner<3, 3>() += I_r;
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
      const double* ap = a[ii].data();
      const double qdd = held ? 0.0 : (u[ii] - dot6(U[ii].data(), ap)) / D[ii];
      qdd_rad_s2[first] = qdd;
      const double* Sl = S[ii + 1].data();
      const double* cl = c[ii + 1].data();
      double* al = a[ii + 1].data();
      for (int row = 0; row < 6; ++row) al[row] = ap[row] + qdd * Sl[row] + cl[row];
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
