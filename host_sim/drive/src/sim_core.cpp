#include "dservo/sim/sim_core.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "dservo/buslink/lockstep.hpp"
#include "dservo/protocol/nmt.hpp"

namespace dservo::sim {

namespace dp = dservo::protocol;

SimCore::SimCore(const SimCoreConfig& c)
    : period_s_(c.period_s),
      joints_(c.joints),
      hold_back_(c.hold_back),
      plant_(c.model),
      router_(c.joints) {
  const int n = plant_.dof();
  std::uint32_t driven_mask = 0;
  for (int j : joints_) driven_mask |= 1u << static_cast<unsigned>(j - 1);
  const std::uint32_t all = (1u << static_cast<unsigned>(n)) - 1u;
  plant_.set_locked_joints(all & ~driven_mask);
  for (int i = 0; i < n; ++i) {
    if (((driven_mask >> i) & 1u) == 0u) held_joints_.push_back(i + 1);
  }
  if (c.payload_change)
    plant_.schedule_payload_change(c.payload_change->time_s, c.payload_change->payload);
  const JointVector q0 = c.initial_q_rad ? *c.initial_q_rad : JointVector::Zero(n);
  plant_.reset(q0, JointVector::Zero(n));
  // Power-on: every driven joint's brake engaged, its power stage open (or shorted).
  plant_.set_brakes(driven_mask);
  std::uint32_t open_mask = 0;
  for (int j : joints_) {
    if (!c.model.joints[static_cast<std::size_t>(j - 1)].drive.dynamic_braking) {
      open_mask |= 1u << static_cast<unsigned>(j - 1);
    }
  }
  plant_.set_power_stage_open(open_mask);
  v_c_V_ = JointVector::Zero(n);

  for (const SimFault& f : c.faults) {
    std::size_t k = joints_.size();
    for (std::size_t d = 0; d < joints_.size(); ++d) {
      if (joints_[d] == f.joint) k = d;
    }
    if (k == joints_.size()) {
      throw std::invalid_argument("injected fault " + describe(f) + ": joint " +
                                  std::to_string(f.joint) + " is not a driven joint");
    }
    faults_.push_back(f);
    fault_drive_.push_back(k);
  }
  last_counts_.assign(joints_.size(), 0);
  for (const InjectedFrame& f : c.injected_frames) {
    if (router_.is_own(f.frame.id)) {
      throw std::invalid_argument("injected frame " + describe(f) +
                                  ": the identifier is one the simulator sends itself (SYNC, or "
                                  "a drive's EMCY, TPDO, SDO answer or heartbeat)");
    }
    injected_.push_back(f);
  }

  const auto period_us = static_cast<std::uint32_t>(std::llround(period_s_ * 1e6));
  for (int j : joints_) {
    const Drive& d = c.model.joints[static_cast<std::size_t>(j - 1)].drive;
    DriveNodeConfig dc;
    dc.joint = static_cast<std::uint8_t>(j);
    dc.period_us = period_us;
    dc.motor = {d.encoder_cpr, d.R_a_ohm, d.k_t_Nm_A, d.k_v_V_s_rad, d.G_v};
    dc.hold_stale_cycles = c.hold_stale_cycles;
    dc.rpdo_timeout_cycles = c.rpdo_timeout_cycles;
    dc.brake_release_cycles = brake_release_cycles(
        c.model.joints[static_cast<std::size_t>(j - 1)].brake.release_delay_s, period_s_);
    dc.brake_engage_cycles = brake_release_cycles(
        c.model.joints[static_cast<std::size_t>(j - 1)].brake.engage_delay_s, period_s_);
    dc.dynamic_braking = d.dynamic_braking;
    drives_.emplace_back(dc);
  }
  controller_seen_.assign(drives_.size(), false);
}

void SimCore::take_outputs(DriveNode& d, Frames& into) {
  for (std::size_t i = 0; i < d.output_count(); ++i) into.push(d.outputs()[i]);
  d.clear_outputs();
}

template <class F>
const SimCore::Frames& SimCore::each_drive(F&& f) {
  out_.clear();
  for (DriveNode& d : drives_) {
    f(d);
    take_outputs(d, out_);
  }
  return out_;
}

const SimCore::Frames& SimCore::boot() {
  return each_drive([](DriveNode& d) { d.boot(); });
}

const SimCore::Frames& SimCore::announce() {
  out_.clear();
  for (const DriveNode& d : drives_) {
    dp::Frame f;
    if (dp::nmt::encode_heartbeat(d.node_id(), d.nmt_state(), f)) out_.push(f);
  }
  return out_;
}

bool SimCore::controllers_seen() const {
  for (bool b : controller_seen_) {
    if (!b) return false;
  }
  return true;
}

void SimCore::deliver(std::size_t k, const dp::Frame& f) {
  if (drives_[k].on_frame(f, cycle32())) router_.end_cycle(k);
  take_outputs(drives_[k], out_);  // SDO answers go out at once
}

void SimCore::deliver_or_hold(std::size_t k, const dp::Frame& f) {
  if (hold_back_ && in_cycles_ && !router_.admit(k, f)) return;
  deliver(k, f);
}

const SimCore::Frames& SimCore::on_frame(const dp::Frame& f) {
  out_.clear();
  route(f);
  return out_;
}

void SimCore::route(const dp::Frame& f) {
  const Route r = router_.route(f);
  if (r.kind == Route::Kind::kAllDrives) {
    for (std::size_t k = 0; k < drives_.size(); ++k) deliver_or_hold(k, f);
  } else if (r.kind == Route::Kind::kDrive) {
    dp::nmt::Heartbeat hb;
    if (!in_cycles_ && dp::nmt::decode_heartbeat(f, hb)) controller_seen_[r.drive] = true;
    deliver_or_hold(r.drive, f);
  }
}

const SimCore::Frames& SimCore::begin_cycle() {
  out_.clear();
  in_cycles_ = true;
  // Every drive's frames of this cycle are made at once (sensors at t_k) and go out in the
  // order of rule 1.
  // The SYNC counter s_k first: the cycle's TPDO1 and RPDO1 are bound to it.
  sync_counter_ = dp::sync::next_counter(sync_counter_, dp::sync::kMaxOverflow);
  start_faults();
  const Measurement& m = plant_.measure();
  std::array<buslink::DriveBurst, kMaxJoints> bursts{};
  for (std::size_t k = 0; k < drives_.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(joints_[k] - 1);
    const DriveSensors sensors{reported_counts(k, m.encoder_counts[i]), m.motor_velocity_rad_s[i],
                               m.current_A[i]};
    drives_[k].on_sync(cycle32(), sync_counter_, sensors);
    router_.open_cycle(k);
    bursts[k] = {drives_[k].outputs(), drives_[k].output_count()};
  }
  dp::Frame sync;
  dp::sync::encode_sync(dp::sync::Sync{true, sync_counter_}, sync);
  std::array<dp::Frame, kMaxFrames> ordered;
  const std::size_t n =
      buslink::order_cycle_start(bursts.data(), drives_.size(), &sync, ordered.data(), kMaxFrames);
  for (std::size_t i = 0; i < n; ++i) out_.push(ordered[i]);
  for (DriveNode& d : drives_) d.clear_outputs();
  // Frames held back from the previous cycle come first, in their order (rule 4).
  if (hold_back_) {
    Router::Held held;
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      router_.release(k, held);
      for (const dp::Frame& f : held) deliver_or_hold(k, f);
    }
  }
  // Another node's frames of this cycle: on the bus after the SYNC burst, and to the drives
  // they address as to every node (in lockstep they are of this cycle, never held back).
  for (const InjectedFrame& f : injected_) {
    if (f.cycle != cycle_) continue;
    out_.push(f.frame);
    const Route r = router_.route(f.frame);
    if (r.kind == Route::Kind::kAllDrives) {
      for (std::size_t k = 0; k < drives_.size(); ++k) deliver(k, f.frame);
    } else if (r.kind == Route::Kind::kDrive) {
      deliver(r.drive, f.frame);
    }
  }
  return out_;
}

void SimCore::start_faults() {
  for (std::size_t n = 0; n < faults_.size(); ++n) {
    const SimFault& f = faults_[n];
    if (f.cycle != cycle_) continue;
    DriveNode& d = drives_[fault_drive_[n]];
    switch (f.kind) {
      case SimFaultKind::kStall:
        // Blocked mechanically: the joint keeps its angle from now on (the plant's held-joint
        // model), the motor draws its stall current.
        plant_.set_locked_joints(plant_.locked_joints() |
                                 (1u << static_cast<unsigned>(f.joint - 1)));
        break;
      case SimFaultKind::kDriveFault:
        d.inject_fault(f.error_code);  // its EMCY goes out before this SYNC (rule 1)
        break;
      case SimFaultKind::kDriveReset:
        d.boot();  // its boot-up goes out before this SYNC; Pre-operational: no PDOs
        break;
      case SimFaultKind::kFrozenEncoder:
      case SimFaultKind::kJumpEncoder:
        break;  // in reported_counts
    }
  }
}

std::int64_t SimCore::reported_counts(std::size_t k, std::int64_t true_counts) {
  std::int64_t c = true_counts;
  bool frozen = false;
  for (std::size_t n = 0; n < faults_.size(); ++n) {
    if (fault_drive_[n] != k) continue;
    const SimFault& f = faults_[n];
    if (f.kind == SimFaultKind::kJumpEncoder && cycle_ >= f.cycle) {
      const Drive& d = plant_.model().joints[static_cast<std::size_t>(f.joint - 1)].drive;
      c += std::llround(f.jump_rad * d.gear_ratio * static_cast<double>(d.encoder_cpr) /
                        6.283185307179586);
    }
    if (f.kind == SimFaultKind::kFrozenEncoder && cycle_ >= f.cycle &&
        cycle_ - f.cycle < f.cycles && cycle_ > 0) {
      frozen = true;
    }
  }
  if (frozen) c = last_counts_[k];  // the count of the cycle before the window
  last_counts_[k] = c;
  return c;
}

const SimCore::CycleEnd& SimCore::end_cycle() {
  end_.cycle = cycle_;
  end_.frames.clear();
  v_c_V_.setZero();  // held joints: 0 V (their brakes hold them anyway)
  std::uint32_t engaged = 0, open = 0;
  for (std::size_t k = 0; k < drives_.size(); ++k) {
    v_c_V_[joints_[k] - 1] = drives_[k].end_cycle(cycle32());
    take_outputs(drives_[k], end_.frames);
    const std::uint32_t bit = 1u << static_cast<unsigned>(joints_[k] - 1);
    if (drives_[k].brake_engaged()) engaged |= bit;
    if (drives_[k].power_stage() == PowerStage::kOpen) open |= bit;
  }
  // The drives' brake commands act after each brake's delay (the plant keeps the time).
  plant_.command_brakes(engaged);
  plant_.set_power_stage_open(open);
  plant_.set_command_voltages(v_c_V_);
  plant_.advance(period_s_);
  const TrueState& t = plant_.true_state();
  end_.row_count = drives_.size();
  for (std::size_t k = 0; k < drives_.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(joints_[k] - 1);
    TelemetryRow& r = end_.rows[k];
    r.cycle = cycle32();
    // (k + 1) period from the cycle number: the plant's own clock sums sub-steps and drifts
    // by rounding; the row's time is the exact end of the cycle.
    r.t_s = static_cast<double>(cycle_ + 1) * period_s_;
    r.joint = joints_[k];
    r.q_rad = t.q_rad[i];
    r.qd_rad_s = t.qd_rad_s[i];
    r.q_motor_rad = t.q_motor_rad[i];
    r.v_c_V = v_c_V_[i];
    r.v_a_V = t.v_a_V[i];
    r.current_A = t.current_A[i];
    r.d_Nm = t.coupling_d_Nm[i];
    r.drive_state = static_cast<int>(drives_[k].state());
    r.brake_engaged = static_cast<int>((t.brakes_engaged >> (joints_[k] - 1)) & 1u);
    r.power_stage = static_cast<int>(drives_[k].power_stage());
  }
  ++cycle_;
  return end_;
}

const SimCore::Frames& SimCore::shut_down() {
  return each_drive([](DriveNode& d) { d.shut_down(); });
}

}  // namespace dservo::sim
