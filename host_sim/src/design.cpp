#include "dservo/sim/design.hpp"

#include <cmath>

namespace dservo::sim {

void arm_inertia(const Dynamics& dyn, const ArmModel& model, const JointVector& q_rad,
                 JointMatrix& B_arm) {
  dyn.mass_matrix(q_rad, B_arm);
  if (dyn.rotors() == RotorTerms::kIncluded) {
    for (int i = 0; i < dyn.dof(); ++i) {
      const Drive& d = model.joints[static_cast<std::size_t>(i)].drive;
      B_arm(i, i) -= d.gear_ratio * d.gear_ratio * d.rotor_inertia_kg_m2;
    }
  }
}

JointVector average_inertia_kg_m2(const ArmModel& model, int grid_points) {
  if (grid_points < 1) throw ModelError("average_inertia_kg_m2: grid_points must be >= 1");
  const Dynamics dyn(model, RotorTerms::kIncluded);
  const int n = dyn.dof();
  JointVector q = JointVector::Zero(n);
  JointVector sum = JointVector::Zero(n);
  JointMatrix B;
  // Odometer over joints 2..n; joint 1 does not enter any B_ii.
  std::array<int, kMaxJoints> idx{};
  long count = 0;
  for (;;) {
    for (int j = 1; j < n; ++j) {
      const Joint& jt = model.joints[static_cast<std::size_t>(j)];
      const double step = (jt.q_max_rad - jt.q_min_rad) / grid_points;
      q[j] = jt.q_min_rad + (idx[static_cast<std::size_t>(j)] + 0.5) * step;
    }
    arm_inertia(dyn, model, q, B);
    sum += B.diagonal();
    ++count;
    int j = 1;
    while (j < n && ++idx[static_cast<std::size_t>(j)] == grid_points) {
      idx[static_cast<std::size_t>(j)] = 0;
      ++j;
    }
    if (j >= n) break;
  }
  return sum / static_cast<double>(count);
}

void coupling_torque_Nm(const Dynamics& dyn, const ArmModel& model, const JointVector& q_rad,
                        const JointVector& qd_rad_s, const JointVector& qdd_rad_s2,
                        const JointVector& b_bar_kg_m2, JointVector& d_Nm) {
  const int n = dyn.dof();
  JointMatrix B;
  JointVector c_qd(n), g(n);
  dyn.terms(q_rad, qd_rad_s, B, c_qd, g);
  if (dyn.rotors() == RotorTerms::kIncluded) {
    for (int i = 0; i < n; ++i) {
      const Drive& d = model.joints[static_cast<std::size_t>(i)].drive;
      B(i, i) -= d.gear_ratio * d.gear_ratio * d.rotor_inertia_kg_m2;
    }
  }
  d_Nm = B * qdd_rad_s2 + c_qd + g;
  for (int i = 0; i < n; ++i) {
    d_Nm[i] -= b_bar_kg_m2[i] * qdd_rad_s2[i];
    d_Nm[i] /= model.joints[static_cast<std::size_t>(i)].drive.gear_ratio;
  }
}

std::vector<DriveDesignData> drive_design_data(const ArmModel& model, int grid_points) {
  const JointVector b_bar = average_inertia_kg_m2(model, grid_points);
  std::vector<DriveDesignData> out;
  for (int i = 0; i < model.dof(); ++i) {
    const Drive& d = model.joints[static_cast<std::size_t>(i)].drive;
    DriveDesignData x{};
    x.R_a_ohm = d.R_a_ohm;
    x.k_t_Nm_A = d.k_t_Nm_A;
    x.k_v_V_s_rad = d.k_v_V_s_rad;
    x.G_v = d.G_v;
    x.I_m_kg_m2 = d.rotor_inertia_kg_m2;
    x.k_r = d.gear_ratio;
    x.F_m_Nm_s_rad = d.viscous_Nm_s_rad;
    x.b_bar_kg_m2 = b_bar[i];
    x.I_T_kg_m2 = d.rotor_inertia_kg_m2 + b_bar[i] / (d.gear_ratio * d.gear_ratio);
    x.T_m_s = d.R_a_ohm * x.I_T_kg_m2 / (d.k_v_V_s_rad * d.k_t_Nm_A);
    x.k_m_rad_V_s = 1.0 / d.k_v_V_s_rad;
    out.push_back(x);
  }
  return out;
}

}  // namespace dservo::sim
