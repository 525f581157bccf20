// The plant the firmware is tested against: the arm (1) with gears (2), DC motors and
// amplifiers (3)-(6) / Fig. 2 of the paper, and encoders, advanced one control period at a
// time with the amplifier input voltages held (zero-order hold) and RK4 sub-steps.
//
// Per joint i (motor side: q_m = k_r q, ω_m = k_r q̇):
//   v_a = sat(G_v v_c, ±V_max)
//   i   = sat((v_a − k_v ω_m) / R_a, ±I_max)          (armature inductance neglected)
//   τ_f = F_m ω_m + tanh(ω_m/ω_s) · (Tc+ if ω_m > 0 else Tc−)
//   τ_i = k_r (k_t i − τ_f)                            (joint side, through the gear)
//   B(q) q̈ + C(q,q̇) q̇ + g(q) = τ                       (rotor terms included in B, C)
// The electromechanical state is (q, q̇): with no inductance the current is algebraic.
//
// Holding brakes (joint side, model file `brake:`), commanded by command_brakes(): a command
// takes effect at the first sub-step boundary at or after its time + the engage / release
// delay. An engaged brake sticks a joint at rest while the torque it must supply to keep it
// there is at most the holding torque H (static friction); otherwise the joint slips against
// a kinetic torque −H sign(q̇) until q̇ reaches 0, where it sticks again. The decision is
// taken at the start of each RK4 sub-step (the sub-step then integrates a smooth right-hand
// side): a stuck joint is a held joint of the reduced dynamics for that sub-step (q̇ = q̈ = 0
// exactly), a slipping one carries −H s with the slip direction s fixed over the sub-step,
// and a slipping joint whose q̇ reaches or crosses 0 in a sub-step is put at rest where a
// constant deceleration over the sub-step would have stopped it (exact for a constant net
// torque; the other joints keep the sub-step's RK4 result).
// Costs nothing while every brake is released.
#pragma once

#include <array>
#include <cstdint>
#include <random>

#include "dservo/sim/design.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::sim {

struct PlantConfig {
  /// RK4 steps per advance() call (>= 1). 5 (200 µs in a 1 ms period) is chosen from the
  /// measured error against a fine-step reference and the cost (host_sim/README.md).
  int substeps = 5;
  int average_inertia_grid = 7;  ///< grid for b̄ (average_inertia_kg_m2), used for d of (7)
  std::uint64_t noise_seed = 1;  ///< tachometer noise generator seed (deterministic runs)
  /// Algorithm for q̈ on the step; both solve the same equations (agree to 1e-9, tested).
  ForwardDynamics forward_dynamics = ForwardDynamics::kArticulatedBody;
};

/// What the drives measure at the end of a period, per joint.
struct Measurement {
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1> encoder_counts;
  JointVector motor_velocity_rad_s;  ///< as configured: tachometer or differentiated encoder
  JointVector current_A;             ///< armature current
};

/// The true state for telemetry, at the end of a period.
struct TrueState {
  double time_s = 0.0;
  JointVector q_rad, qd_rad_s, qdd_rad_s2;
  JointVector q_motor_rad, qd_motor_rad_s;
  JointVector v_a_V;  ///< amplifier output (after saturation)
  JointVector current_A;
  JointVector tau_joint_Nm;   ///< k_r (k_t i − friction)
  JointVector coupling_d_Nm;  ///< d of (7), motor side, with b̄ of the nominal model
  /// Torque of the brakes on the joints (joint side): while stuck the holding torque needed,
  /// while slipping −H sign(q̇), released 0. Held joints (set_locked_joints) report 0.
  JointVector brake_torque_Nm;
  std::uint32_t brakes_engaged = 0;  ///< bit i: joint i + 1's brake holds (after its delay)
  std::uint32_t power_stage_open = 0;  ///< bit i: joint i + 1's amplifier is open (i = 0)
  bool payload_changed = false;
};

class Plant {
 public:
  /// Validates `model` (ModelError) and starts at rest at q = 0 clamped into the limits.
  Plant(ArmModel model, PlantConfig config = {});

  int dof() const { return n_; }
  const ArmModel& model() const { return model_; }
  const JointVector& average_inertia_kg_m2() const { return b_bar_; }

  /// Sets time 0 and the state; the encoders are re-read (no velocity jump at the next period).
  void reset(const JointVector& q_rad, const JointVector& qd_rad_s);
  /// Amplifier input voltages v_c, held until the next call. Non-finite values are taken as 0.
  void set_command_voltages(const JointVector& v_c_V);
  /// Advances by one period (period_s > 0) in config.substeps RK4 steps; no heap allocation.
  void advance(double period_s);
  /// Sensors sampled at the end of the last advance() (or at reset()).
  const Measurement& measure() const { return measurement_; }
  /// True state at the same instant.
  const TrueState& true_state() const { return truth_; }
  double time_s() const { return time_s_; }

  /// Payload now (takes effect at once; q̇ is kept).
  void set_payload(const Payload& payload);
  /// Payload change at a given time, applied at the first sub-step boundary at or after it.
  void schedule_payload_change(double time_s, const Payload& payload);

  /// Joints held by their brakes (bit i = joint i + 1): a held joint keeps its present angle,
  /// q̇_h = q̈_h = 0 from now on, whatever its motor does (the brake takes the torque). The
  /// other joints d move with the held ones fixed: B_dd q̈_d = τ_d − (C q̇ + g)_d, the rows
  /// and columns of (1) of the driven joints (the held joints' rows are the brake torques).
  /// Bits at or above dof() are ignored. 0 (the default) is the free arm, bit for bit the
  /// same as before the call. Locking all joints freezes the arm.
  /// They are the joints whose brake is engaged and never released, with a holding torque
  /// no torque exceeds (the wrist of a run that does not drive it, a mechanical block).
  void set_locked_joints(std::uint32_t mask);
  std::uint32_t locked_joints() const { return locked_mask_; }

  /// Brake commands (bit i = joint i + 1 engaged), from now: each change takes effect after
  /// that joint's engage or release delay (model file); a command equal to the pending one
  /// does not restart its delay, one that returns to the present state cancels it.
  void command_brakes(std::uint32_t engaged_mask);
  /// The brake state at once, without delay (power-on state).
  void set_brakes(std::uint32_t engaged_mask);
  std::uint32_t brakes_engaged() const { return brake_engaged_; }
  std::uint32_t brakes_commanded() const { return brake_commanded_; }

  /// Open amplifiers (bit i = joint i + 1): no armature current at all (i = 0 at once, the
  /// inductance being neglected) whatever v_c; the motor's friction still acts. 0: every
  /// amplifier drives v_a = sat(G_v v_c) (v_c = 0 then shorts the armature: dynamic braking).
  void set_power_stage_open(std::uint32_t open_mask);
  std::uint32_t power_stage_open() const { return open_mask_; }

  /// q̈ at (q, q̇) with the held voltages (for tests and analysis); held joints give 0.
  void acceleration(const JointVector& q_rad, const JointVector& qd_rad_s,
                    JointVector& qdd_rad_s2) const;

 private:
  struct Electrical {
    JointVector v_a_V, current_A, tau_joint_Nm;
  };
  void electrical(const JointVector& qd_rad_s, Electrical& e) const;
  // q̈ for the joint torques tau: the full forward dynamics, or the reduced one with held
  // joints (see set_locked_joints). No heap allocation.
  void solve_acceleration(const JointVector& q_rad, const JointVector& qd_rad_s,
                          const JointVector& tau_Nm, JointVector& qdd_rad_s2) const;
  void sample(double period_s);
  void apply_limits();
  // Applies the brake commands whose delay has passed at time t.
  void update_brakes(double t_s);
  // Stick or slip of every engaged brake at the state (q, q̇) with joint torques tau: sets
  // hold_mask_ (held + stuck), slip_sign_ and brake_torque_Nm_. No heap allocation.
  void classify_brakes(const JointVector& q_rad, const JointVector& qd_rad_s,
                       const JointVector& tau_Nm);

  ArmModel model_;
  PlantConfig config_;
  int n_;
  Dynamics dyn_;
  JointVector b_bar_;
  JointVector q_rad_, qd_rad_s_, v_c_V_;
  std::uint32_t locked_mask_ = 0;
  std::uint32_t brake_engaged_ = 0;    // in effect
  std::uint32_t brake_commanded_ = 0;  // last command
  std::array<double, kMaxJoints> brake_change_time_s_{};  // when a pending command acts
  std::uint32_t open_mask_ = 0;        // open amplifiers
  std::uint32_t hold_mask_ = 0;        // locked | stuck: held joints of the reduced dynamics
  JointVector slip_sign_;              // ±1 slipping against an engaged brake, 0 otherwise
  JointVector brake_torque_Nm_;
  double time_s_ = 0.0;
  bool pending_payload_ = false;
  double payload_time_s_ = 0.0;
  Payload pending_;
  bool payload_changed_ = false;
  Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxJoints, 1> prev_counts_;
  Measurement measurement_;
  TrueState truth_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

/// Encoder reading of a motor angle: floor(q_m cpr / 2π), multi-turn, no wrap (int64).
std::int64_t encoder_counts(double q_motor_rad, std::int64_t cpr);

}  // namespace dservo::sim
