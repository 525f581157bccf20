#include "dservo/sim/plant.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "dservo/sim/integrator.hpp"

namespace dservo::sim {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// Electromechanical state (q, q̇), stacked; inline storage for 2 kMaxJoints entries.
using StateVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, 2 * kMaxJoints, 1>;

double clamp_abs(double x, double limit) {
  return std::clamp(x, -limit, limit);
}

ArmModel validated(ArmModel m) {
  validate_model(m);
  return m;
}

}  // namespace

std::int64_t encoder_counts(double q_motor_rad, std::int64_t cpr) {
  return static_cast<std::int64_t>(std::floor(q_motor_rad * static_cast<double>(cpr) / kTwoPi));
}

Plant::Plant(ArmModel model, PlantConfig config)
    : model_(validated(std::move(model))),
      config_(config),
      n_(model_.dof()),
      dyn_(model_, RotorTerms::kIncluded),
      rng_(config.noise_seed) {
  if (config_.substeps < 1) throw ModelError("PlantConfig.substeps must be >= 1");
  b_bar_ = dservo::sim::average_inertia_kg_m2(model_, config_.average_inertia_grid);
  if (model_.has_payload_change) {
    schedule_payload_change(model_.payload_change.time_s, model_.payload_change.payload);
  }
  v_c_V_ = JointVector::Zero(n_);
  slip_sign_ = JointVector::Zero(n_);
  brake_torque_Nm_ = JointVector::Zero(n_);
  JointVector q0 = JointVector::Zero(n_);
  reset(q0, JointVector::Zero(n_));
}

void Plant::reset(const JointVector& q_rad, const JointVector& qd_rad_s) {
  q_rad_ = q_rad;
  qd_rad_s_ = qd_rad_s;
  for (int i = 0; i < n_; ++i) {
    if ((locked_mask_ >> i) & 1u) qd_rad_s_[i] = 0.0;  // a held joint does not move
  }
  time_s_ = 0.0;
  apply_limits();
  sample(0.0);
}

void Plant::set_command_voltages(const JointVector& v_c_V) {
  for (int i = 0; i < n_; ++i) v_c_V_[i] = std::isfinite(v_c_V[i]) ? v_c_V[i] : 0.0;
}

void Plant::set_payload(const Payload& payload) {
  dyn_.set_payload(payload);
}

void Plant::schedule_payload_change(double time_s, const Payload& payload) {
  pending_payload_ = true;
  payload_time_s_ = time_s;
  pending_ = payload;
}

void Plant::electrical(const JointVector& qd_rad_s, Electrical& e) const {
  e.v_a_V.resize(n_);
  e.current_A.resize(n_);
  e.tau_joint_Nm.resize(n_);
  for (int i = 0; i < n_; ++i) {
    const Drive& d = model_.joints[static_cast<std::size_t>(i)].drive;
    const double w_m = d.gear_ratio * qd_rad_s[i];
    const bool open = ((open_mask_ >> i) & 1u) != 0u;
    const double v_a = open ? 0.0 : clamp_abs(d.G_v * v_c_V_[i], d.V_max_V);
    const double current =
        open ? 0.0 : clamp_abs((v_a - d.k_v_V_s_rad * w_m) / d.R_a_ohm, d.I_max_A);
    const double coulomb = std::tanh(w_m / d.coulomb_smoothing_rad_s) *
                           (w_m > 0.0 ? d.coulomb_pos_Nm : d.coulomb_neg_Nm);
    const double friction = d.viscous_Nm_s_rad * w_m + coulomb;
    e.v_a_V[i] = v_a;
    e.current_A[i] = current;
    e.tau_joint_Nm[i] = d.gear_ratio * (d.k_t_Nm_A * current - friction);
  }
}

void Plant::set_locked_joints(std::uint32_t mask) {
  const std::uint32_t all = (1u << static_cast<unsigned>(n_)) - 1u;
  locked_mask_ = mask & all;
  hold_mask_ = locked_mask_;
  for (int i = 0; i < n_; ++i) {
    if ((locked_mask_ >> i) & 1u) qd_rad_s_[i] = 0.0;
  }
  sample(0.0);
}

void Plant::command_brakes(std::uint32_t engaged_mask) {
  const std::uint32_t all = (1u << static_cast<unsigned>(n_)) - 1u;
  engaged_mask &= all;
  for (int i = 0; i < n_; ++i) {
    const std::uint32_t bit = 1u << static_cast<unsigned>(i);
    if ((engaged_mask & bit) == (brake_commanded_ & bit)) continue;  // no new command
    const Brake& b = model_.joints[static_cast<std::size_t>(i)].brake;
    const bool engage = (engaged_mask & bit) != 0u;
    brake_change_time_s_[static_cast<std::size_t>(i)] =
        time_s_ + (engage ? b.engage_delay_s : b.release_delay_s);
  }
  brake_commanded_ = engaged_mask;
  update_brakes(time_s_);
}

void Plant::set_power_stage_open(std::uint32_t open_mask) {
  const std::uint32_t all = (1u << static_cast<unsigned>(n_)) - 1u;
  open_mask_ = open_mask & all;
}

void Plant::set_brakes(std::uint32_t engaged_mask) {
  const std::uint32_t all = (1u << static_cast<unsigned>(n_)) - 1u;
  brake_commanded_ = engaged_mask & all;
  brake_engaged_ = brake_commanded_;
  sample(0.0);
}

void Plant::update_brakes(double t_s) {
  // A pending change acts at the first sub-step boundary at or after its time (the boundaries
  // are sums of sub-steps: 1e-9 s absorbs their rounding, far below a sub-step).
  const std::uint32_t pending = brake_commanded_ ^ brake_engaged_;
  if (pending == 0u) return;
  for (int i = 0; i < n_; ++i) {
    const std::uint32_t bit = 1u << static_cast<unsigned>(i);
    if ((pending & bit) != 0u && t_s >= brake_change_time_s_[static_cast<std::size_t>(i)] - 1e-9) {
      brake_engaged_ = (brake_engaged_ & ~bit) | (brake_commanded_ & bit);
    }
  }
}

void Plant::classify_brakes(const JointVector& q_rad, const JointVector& qd_rad_s,
                            const JointVector& tau_Nm) {
  hold_mask_ = locked_mask_;
  slip_sign_.setZero(n_);
  brake_torque_Nm_.setZero(n_);
  const std::uint32_t active = brake_engaged_ & ~locked_mask_;
  if (active == 0u) return;  // the free arm (and the held joints): nothing to decide
  std::uint32_t at_rest = 0;
  for (int i = 0; i < n_; ++i) {
    const std::uint32_t bit = 1u << static_cast<unsigned>(i);
    if ((active & bit) == 0u) continue;
    if (qd_rad_s[i] != 0.0) {
      slip_sign_[i] = qd_rad_s[i] > 0.0 ? 1.0 : -1.0;
    } else {
      at_rest |= bit;
    }
  }
  if (at_rest != 0u) {
    // Stick first: the joints at rest held, the others under their torques; the torque each
    // brake must supply is then row i of (1) minus the joint torque, ID(q, q̇, q̈)_i − τ_i.
    JointVector tau = tau_Nm;
    for (int i = 0; i < n_; ++i) {
      if (slip_sign_[i] != 0.0) {
        tau[i] -= model_.joints[static_cast<std::size_t>(i)].brake.holding_torque_Nm *
                  slip_sign_[i];
      }
    }
    JointVector qdd(n_);
    dyn_.forward_dynamics(config_.forward_dynamics, q_rad, qd_rad_s, tau, locked_mask_ | at_rest,
                          qdd);
    JointVector id(n_);
    dyn_.inverse_dynamics(q_rad, qd_rad_s, qdd, id);
    for (int i = 0; i < n_; ++i) {
      const std::uint32_t bit = 1u << static_cast<unsigned>(i);
      if ((at_rest & bit) == 0u) continue;
      const double need = id[i] - tau[i];
      const double h = model_.joints[static_cast<std::size_t>(i)].brake.holding_torque_Nm;
      if (std::fabs(need) <= h) {
        hold_mask_ |= bit;  // static friction: stays put
        brake_torque_Nm_[i] = need;
      } else {
        slip_sign_[i] = need > 0.0 ? -1.0 : 1.0;  // moves the way the net torque pushes
      }
    }
  }
  for (int i = 0; i < n_; ++i) {
    if (slip_sign_[i] != 0.0) {
      brake_torque_Nm_[i] =
          -model_.joints[static_cast<std::size_t>(i)].brake.holding_torque_Nm * slip_sign_[i];
    }
  }
}

void Plant::solve_acceleration(const JointVector& q_rad, const JointVector& qd_rad_s,
                               const JointVector& tau_Nm, JointVector& qdd_rad_s2) const {
  if (hold_mask_ == locked_mask_ && (brake_engaged_ & ~locked_mask_) == 0u) {
    dyn_.forward_dynamics(config_.forward_dynamics, q_rad, qd_rad_s, tau_Nm, locked_mask_,
                          qdd_rad_s2);
    return;
  }
  JointVector tau = tau_Nm;
  for (int i = 0; i < n_; ++i) {
    if (slip_sign_[i] != 0.0) tau[i] += brake_torque_Nm_[i];  // kinetic: −H s
  }
  dyn_.forward_dynamics(config_.forward_dynamics, q_rad, qd_rad_s, tau, hold_mask_, qdd_rad_s2);
}

void Plant::acceleration(const JointVector& q_rad, const JointVector& qd_rad_s,
                         JointVector& qdd_rad_s2) const {
  Electrical e;
  electrical(qd_rad_s, e);
  solve_acceleration(q_rad, qd_rad_s, e.tau_joint_Nm, qdd_rad_s2);
}

void Plant::apply_limits() {
  // Hard stops are inelastic: the joint stops at its limit (no bounce, no stiff spring that
  // would force tiny steps on RK4).
  for (int i = 0; i < n_; ++i) {
    const Joint& j = model_.joints[static_cast<std::size_t>(i)];
    if (q_rad_[i] < j.q_min_rad) {
      q_rad_[i] = j.q_min_rad;
      qd_rad_s_[i] = std::max(qd_rad_s_[i], 0.0);
    } else if (q_rad_[i] > j.q_max_rad) {
      q_rad_[i] = j.q_max_rad;
      qd_rad_s_[i] = std::min(qd_rad_s_[i], 0.0);
    }
  }
}

void Plant::advance(double period_s) {
  if (!(period_s > 0.0) || !std::isfinite(period_s)) return;
  const double h = period_s / config_.substeps;
  const double t0 = time_s_;
  StateVector x(2 * n_);
  auto deriv = [this](const StateVector& s, StateVector& dsdt) {
    const JointVector q = s.head(n_);
    const JointVector qd = s.tail(n_);
    JointVector qdd(n_);
    acceleration(q, qd, qdd);
    dsdt.resize(2 * n_);
    dsdt.head(n_) = qd;
    dsdt.tail(n_) = qdd;
  };
  payload_changed_ = false;
  for (int s = 0; s < config_.substeps; ++s) {
    if (pending_payload_ && time_s_ >= payload_time_s_ - 1e-12) {
      dyn_.set_payload(pending_);
      pending_payload_ = false;
      payload_changed_ = true;
    }
    update_brakes(time_s_);
    if ((brake_engaged_ & ~locked_mask_) != 0u) {
      Electrical e;
      electrical(qd_rad_s_, e);
      classify_brakes(q_rad_, qd_rad_s_, e.tau_joint_Nm);
    } else {
      hold_mask_ = locked_mask_;  // every brake released: the arm (and its held joints) free
      slip_sign_.setZero(n_);
      brake_torque_Nm_.setZero(n_);
    }
    x.head(n_) = q_rad_;
    x.tail(n_) = qd_rad_s_;
    rk4_step(x, h, deriv);
    for (int i = 0; i < n_; ++i) {
      // A slipping joint that reaches or passes rest within the sub-step stops there, at the
      // point where a constant deceleration from q̇ to the step's end velocity stops it
      // (t_c = h q̇0 / (q̇0 − q̇1), q = q0 + q̇0 t_c / 2): exact for a constant net torque.
      const double v1 = x[n_ + i];
      if (slip_sign_[i] != 0.0 && v1 * slip_sign_[i] <= 0.0) {
        const double v0 = qd_rad_s_[i];
        x[i] = v0 == 0.0 ? q_rad_[i] : q_rad_[i] + 0.5 * v0 * (h * v0 / (v0 - v1));
        x[n_ + i] = 0.0;
      }
    }
    q_rad_ = x.head(n_);
    qd_rad_s_ = x.tail(n_);
    apply_limits();
    time_s_ = t0 + (s + 1) * h;
  }
  sample(period_s);
}

void Plant::sample(double period_s) {
  Measurement& m = measurement_;
  m.encoder_counts.resize(n_);
  m.motor_velocity_rad_s.resize(n_);
  Electrical e;
  electrical(qd_rad_s_, e);
  m.current_A = e.current_A;
  if (prev_counts_.size() != n_ || period_s <= 0.0) prev_counts_.resize(n_);
  for (int i = 0; i < n_; ++i) {
    const Drive& d = model_.joints[static_cast<std::size_t>(i)].drive;
    const double q_m = d.gear_ratio * q_rad_[i];
    const double w_m = d.gear_ratio * qd_rad_s_[i];
    const std::int64_t counts = encoder_counts(q_m, d.encoder_cpr);
    if (period_s <= 0.0) prev_counts_[i] = counts;
    if (d.velocity_source == VelocitySource::kEncoder) {
      m.motor_velocity_rad_s[i] = period_s > 0.0
                                      ? static_cast<double>(counts - prev_counts_[i]) * kTwoPi /
                                            static_cast<double>(d.encoder_cpr) / period_s
                                      : 0.0;
    } else {
      double w = w_m;
      if (d.tacho_resolution_rad_s > 0.0) {
        w = d.tacho_resolution_rad_s * std::round(w / d.tacho_resolution_rad_s);
      }
      if (d.tacho_noise_rad_s > 0.0) w += d.tacho_noise_rad_s * normal_(rng_);
      m.motor_velocity_rad_s[i] = w;
    }
    m.encoder_counts[i] = counts;
    prev_counts_[i] = counts;
  }

  update_brakes(time_s_);
  classify_brakes(q_rad_, qd_rad_s_, e.tau_joint_Nm);
  TrueState& t = truth_;
  t.time_s = time_s_;
  t.q_rad = q_rad_;
  t.qd_rad_s = qd_rad_s_;
  solve_acceleration(q_rad_, qd_rad_s_, e.tau_joint_Nm, t.qdd_rad_s2);
  t.q_motor_rad.resize(n_);
  t.qd_motor_rad_s.resize(n_);
  for (int i = 0; i < n_; ++i) {
    const double kr = model_.joints[static_cast<std::size_t>(i)].drive.gear_ratio;
    t.q_motor_rad[i] = kr * q_rad_[i];
    t.qd_motor_rad_s[i] = kr * qd_rad_s_[i];
  }
  t.v_a_V = e.v_a_V;
  t.current_A = e.current_A;
  t.tau_joint_Nm = e.tau_joint_Nm;
  coupling_torque_Nm(dyn_, model_, q_rad_, qd_rad_s_, t.qdd_rad_s2, b_bar_, t.coupling_d_Nm);
  t.brake_torque_Nm = brake_torque_Nm_;
  t.brakes_engaged = brake_engaged_;
  t.power_stage_open = open_mask_;
  t.payload_changed = payload_changed_;
}

}  // namespace dservo::sim
