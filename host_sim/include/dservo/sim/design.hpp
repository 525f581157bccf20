// Quantities of the paper's decentralized view of the arm: the average inertia b̄_ii of (4),
// the coupling torque d of (7) and the per-joint motor data that a gain design (15)-(16),
// (24)-(26) or a feedforward planner (27)-(29) needs.
#pragma once

#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::sim {

/// Link-side inertia seen by joint i, without the joint's own rotor k_ri² I_mi (which the paper
/// keeps on the motor side, in (3)); the rotor coupling of later motors stays in, as part of
/// the arm. This is the B of (4) and (7). Rotor terms are those of `dyn`.
void arm_inertia(const Dynamics& dyn, const ArmModel& model, const JointVector& q_rad,
                 JointMatrix& B_arm);

/// b̄_ii: mean of the arm inertia B_ii (above) over the box of joint limits of joints 2..n,
/// by the midpoint rule with `grid_points` points per joint (B_ii does not depend on q_1..q_i,
/// so this is the mean over joints i+1..n). Rotors included. Cost: grid_points^(n-1) B's.
JointVector average_inertia_kg_m2(const ArmModel& model, int grid_points = 7);

/// d of (7) on the motor side [N m]:
///   d_i = k_ri⁻¹ [ (B q̈)_i − b̄_ii q̈_i + (C q̇)_i + g_i ],
/// B = arm_inertia (rotor coupling included), C q̇ and g with rotors as `dyn`. Then the motor
/// obeys k_t i − F_m q̇_m − friction = I_T q̈_m + d with I_T = I_m + b̄_ii/k_r², q_m = k_r q.
void coupling_torque_Nm(const Dynamics& dyn, const ArmModel& model, const JointVector& q_rad,
                        const JointVector& qd_rad_s, const JointVector& qdd_rad_s2,
                        const JointVector& b_bar_kg_m2, JointVector& d_Nm);

/// What a gain design needs of one joint (Fig. 2 of the paper).
struct DriveDesignData {
  double R_a_ohm;
  double k_t_Nm_A;
  double k_v_V_s_rad;
  double G_v;
  double I_m_kg_m2;
  double k_r;  ///< signed gear ratio
  double F_m_Nm_s_rad;
  double b_bar_kg_m2;  ///< average link-side inertia b̄_ii
  double I_T_kg_m2;    ///< I_m + b̄_ii / k_r²
  double T_m_s;        ///< R_a I_T / (k_v k_t), (8)
  double k_m_rad_V_s;  ///< 1 / k_v, (8) (v_a input; multiply by G_v for v_c input)
};

std::vector<DriveDesignData> drive_design_data(const ArmModel& model, int grid_points = 7);

}  // namespace dservo::sim
