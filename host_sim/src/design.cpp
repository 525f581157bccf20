#include "dservo/sim/design.hpp"

#include <cmath>
#include <cstring>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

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

namespace {

void put(std::string& k, double v) {
  char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  k.append(b, sizeof v);
}
void put(std::string& k, const Vec3& v) {
  for (int i = 0; i < 3; ++i) put(k, v[i]);
}
void put(std::string& k, const MassProperties& m) {
  put(k, m.mass_kg);
  put(k, m.com_m);
  for (int r = 0; r < 3; ++r) put(k, Vec3(m.inertia_kg_m2.row(r).transpose()));
}

// Every number of the model that the mass matrix or the grid depends on (and some more: a key
// too wide costs a recomputation, one too narrow a wrong result), as bytes.
std::string inertia_key(const ArmModel& m, int grid_points) {
  std::string k;
  put(k, static_cast<double>(grid_points));
  put(k, m.payload);
  for (const Joint& j : m.joints) {
    put(k, j.dh.a_m);
    put(k, j.dh.alpha_rad);
    put(k, j.dh.d_m);
    put(k, j.dh.theta_offset_rad);
    put(k, j.q_min_rad);
    put(k, j.q_max_rad);
    put(k, j.link);
    const Drive& d = j.drive;
    put(k, d.gear_ratio);
    put(k, d.rotor_inertia_kg_m2);
    put(k, d.rotor_transverse_inertia_kg_m2);
    put(k, d.motor_mass_kg);
    put(k, static_cast<double>(d.carrier_link));
    put(k, d.motor_position_m);
    put(k, d.motor_axis);
  }
  return k;
}

JointVector compute_average_inertia(const ArmModel& model, int grid_points);

}  // namespace

// The mean costs grid_points^(n-1) mass matrices (16807 for the PUMA at 7 points: about 0.04 s),
// and one run asks for it up to three times with the same model (the drives' data, the
// planner, the plant): the result is kept per model, bit for bit what the computation gives.
JointVector average_inertia_kg_m2(const ArmModel& model, int grid_points) {
  if (grid_points < 1) throw ModelError("average_inertia_kg_m2: grid_points must be >= 1");
  static std::mutex mu;
  static std::vector<std::pair<std::string, JointVector>> memo;
  const std::string key = inertia_key(model, grid_points);
  const std::lock_guard<std::mutex> lock(mu);
  for (const auto& [k, v] : memo) {
    if (k == key) return v;
  }
  const JointVector b = compute_average_inertia(model, grid_points);
  if (memo.size() >= 8) memo.erase(memo.begin());
  memo.emplace_back(key, b);
  return b;
}

namespace {

JointVector compute_average_inertia(const ArmModel& model, int grid_points) {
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

}  // namespace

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
