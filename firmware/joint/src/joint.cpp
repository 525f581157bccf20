#include "dservo/joint/joint.hpp"

#include "dservo/protocol/arith.hpp"

namespace dservo::joint {

namespace cia402 = proto::cia402;
namespace nmt = proto::nmt;
namespace emcy = proto::emcy;
using proto::Frame;
using proto::sat_add;

template <class S>
ConfigCheck Joint<S>::init(const JointConfig& c) {
  ok_ = false;
  ConfigCheck chk = check_config(c);
  if (!chk.ok()) return chk;
  const Encoder enc = Encoder::make(c.encoder_cpr, c.k_r);
  const ConfigCheck cc = control_.init(c, enc);
  if (!cc.ok()) return cc;
  cfg_ = c;
  encoder_ = enc;
  period_us_ = static_cast<uint32_t>(c.servo.period_s * 1e6 + 0.5);
  supervisor_.configure(SupervisorConfig::from(c, enc));
  motion_.configure(MotionSupervisorConfig::from(c, enc));
  stop_.configure(SafeStopConfig::from(c));
  stop_.clear_log();
  bringup_.configure(BringupConfig::from(c));
  if (c.commanded) {
    CommandPortConfig pc = c.command;
    pc.node_id = c.controller_node_id;
    pc.period_us = static_cast<uint32_t>(c.servo.period_s * 1e6 + 0.5);
    port_.configure(pc);
  }
  commanded_stop_ = false;
  nmt_ = nmt::NodeMachine{};
  phase_ = Phase::kIdle;
  fault_ = FaultKind::kNone;
  nmt_pending_ = false;
  hold_on_enable_ = false;
  counters_ = Counters{};
  supervisor_.clear_counters();
  bringup_.clear_counters();
  control_.clear_counters();
  ok_ = true;
  return chk;
}

template <class S>
void Joint<S>::emit(StepOutputs& out, const Frame& f) {
  if (out.count < out.frames.size()) out.frames[out.count++] = f;
}

template <class S>
void Joint<S>::announce(StepOutputs& out, const Frame& f) {
  emit(out, f);
  if (cfg_.commanded) port_.queue_event(f);
}

template <class S>
void Joint<S>::emit_emcy(StepOutputs& out, uint16_t code, FaultKind k, uint16_t detail) {
  if (!nmt::emcy_allowed(nmt_.state)) return;
  emcy::Emergency e;
  e.error_code = code;
  e.error_register = emcy::error_register_bits(code);
  // Manufacturer field: the fault kind and its detail (the drive's 0x603F error code, the
  // refused SDO index, or the last E2E status).
  emcy::set_controller_fault(e, static_cast<uint8_t>(k), detail);
  Frame f;
  if (emcy::encode_emcy(cfg_.controller_node_id, e, f)) announce(out, f);
}

template <class S>
void Joint<S>::begin_startup(uint32_t cycle, bool hold) {
  phase_ = Phase::kWaitDrive;
  hold_on_enable_ = hold;
  bringup_.begin(cycle);
  cmd_.zero();
  cmd_.saturated = false;
  supervisor_.reset_streams();
}

// The fault latches: counted, its first cycle kept, one EMCY.
template <class S>
void Joint<S>::record_fault(FaultKind k, uint16_t detail, StepOutputs& out) {
  if (fault_ == FaultKind::kNone) fault_ = k;  // the first one is the cause the node shows
  counters_.faults = sat_add(counters_.faults, 1);
  const std::size_t i = static_cast<std::size_t>(k);
  if (i < kFaultKinds) {
    if (counters_.faults_by_kind[i] == 0) counters_.fault_first_cycle[i] = cycle_;
    counters_.faults_by_kind[i] = sat_add(counters_.faults_by_kind[i], 1);
  }
  emit_emcy(out, emcy_code(k), k, detail);
}

// One finding. Torque off (or shutting down): the latch holds, nothing more to do. In a
// controlled stop: the ramp not followed (following error, saturation) escalates to STO; a
// fault without valid feedback latches and escalates; the limits are what the stop is for.
// Otherwise the fault latches and takes its configured reaction: SS1 while the loop is closed
// on valid feedback (the ramp starts in this cycle), STO in every other case.
template <class S>
void Joint<S>::enter_fault(FaultKind k, uint16_t detail, StepOutputs& out) {
  if (phase_ == Phase::kFault || phase_ == Phase::kShutdown) return;
  if (phase_ == Phase::kStopping) {
    if (!stop_.active()) return;  // a requested stop already torque off: the NMT command is next
    if (k == FaultKind::kFollowingError || k == FaultKind::kSaturation) {
      escalate(k);
    } else if (!ss1_allowed(k)) {
      record_fault(k, detail, out);
      escalate(k);
    }
    return;
  }
  record_fault(k, detail, out);
  const std::size_t i = static_cast<std::size_t>(k);
  const FaultReaction r = i < kFaultKinds ? cfg_.reactions[i] : FaultReaction::kSto;
  if (r == FaultReaction::kSs1 && ss1_allowed(k) && phase_ == Phase::kRunning &&
      supervisor_.fresh() && begin_ss1(k, 0)) {
    return;
  }
  torque_off_now(k, 0);
}

// SS1 from this cycle's measured state; false if the loop cannot ramp (then: STO).
template <class S>
bool Joint<S>::begin_ss1(FaultKind cause, uint8_t nmt_command) {
  if (!supervisor_.valid()) return false;
  const trajectory::StopLimits<R> lim{static_cast<R>(cfg_.stop.deceleration_rad_s2),
                                      static_cast<R>(cfg_.stop.jerk_rad_s3)};
  const proto::Feedback& fb = supervisor_.feedback();
  if (!control_.begin_stop(cycle_, fb, lim)) return false;
  StopRecord r;
  r.cycle = cycle_;
  r.fault = cause;
  r.nmt_command = nmt_command;
  r.reaction = FaultReaction::kSs1;
  r.start_q_rad = encoder_.joint_rad(fb.position_counts);
  r.start_qdot_rad_s = encoder_.joint_rad_s(fb.velocity_raw);
  r.ramp_distance_rad = static_cast<double>(control_.source().ramp().distance());
  r.ramp_time_s = static_cast<double>(control_.source().ramp().duration_s());
  stop_.begin(r);
  motion_.restart(fb.position_counts, cycle_, static_cast<double>(control_.reference(cycle_).q));
  phase_ = Phase::kStopping;
  counters_.ss1_stops = sat_add(counters_.ss1_stops, 1);
  return true;
}

// STO: controlword disable voltage in this cycle; the drive opens its power stage and engages
// its brake.
template <class S>
void Joint<S>::torque_off_now(FaultKind cause, uint8_t nmt_command) {
  StopRecord r;
  r.cycle = cycle_;
  r.end_cycle = cycle_;
  r.fault = cause;
  r.nmt_command = nmt_command;
  r.reaction = FaultReaction::kSto;
  r.outcome = StopOutcome::kImmediate;
  stop_.record(r);
  counters_.sto_stops = sat_add(counters_.sto_stops, 1);
  cmd_.zero();
  cmd_.saturated = false;
  // A requested stop (no fault) stays in kStopping, torque off, until its NMT command applies.
  phase_ = fault_ != FaultKind::kNone ? Phase::kFault : Phase::kStopping;
}

// The controlled stop ends in STO: the ramp was not followed (`by`), a fault without valid
// feedback (`by`), or the stop timed out (kNone).
template <class S>
void Joint<S>::escalate(FaultKind by) {
  stop_.finish(by == FaultKind::kNone ? StopOutcome::kTimeout : StopOutcome::kEscalated, by,
               cycle_, encoder_.joint_rad(supervisor_.feedback().position_counts));
  counters_.escalations = sat_add(counters_.escalations, 1);
  cmd_.zero();
  cmd_.saturated = false;
  phase_ = fault_ != FaultKind::kNone ? Phase::kFault : Phase::kStopping;
}

// The controlled stop reached rest: brake and torque off by leaving Operation enabled
// (controlword disable operation: the drive goes to Switched on and engages its brake).
template <class S>
void Joint<S>::end_stop(StopOutcome o) {
  stop_.finish(o, FaultKind::kNone, cycle_,
               encoder_.joint_rad(supervisor_.feedback().position_counts));
  counters_.stops_at_rest = sat_add(counters_.stops_at_rest, 1);
  cmd_.controlword = cia402::cw::kCmdDisableOperation;
  cmd_.setpoint_raw = 0;
  cmd_.v_c_V = 0;
  cmd_.saturated = false;
  phase_ = fault_ != FaultKind::kNone ? Phase::kFault : Phase::kStopping;
}

// Leaving Operational (NMT stop, pre-operational, reset): this node may send no PDO, so the
// drive is told by NMT to leave Operational too; a drive leaving Operational disables its power
// stage (contract of the drive profile here, CiA 402 0x6007 "abort connection": disable
// voltage), and its RPDO timeout would do the same a few cycles later anyway.
template <class S>
void Joint<S>::quiesce_drive(StepOutputs& out) {
  if (bringup_.revoke_start()) {
    Frame f;
    if (nmt::encode_nmt({nmt::Command::kEnterPreOperational, cfg_.drive_node_id}, f)) emit(out, f);
  }
  cmd_.zero();
}

template <class S>
void Joint<S>::start(StepOutputs& out) {
  out.count = 0;
  out.system_count = 0;
  if (!ok_) return;
  nmt::node_boot(nmt_);
  Frame f;
  if (nmt::encode_boot_up(cfg_.controller_node_id, f)) announce(out, f);
  counters_.boot_ups = sat_add(counters_.boot_ups, 1);
  hb_ = nmt::HeartbeatProducerState{};
  supervisor_.reset_heartbeat();
  phase_ = Phase::kIdle;
  if (cfg_.autostart) {
    nmt::node_apply(nmt_, nmt::Command::kStart);
    begin_startup(0, false);  // power-on: the only start-up that follows the trajectory
  }
}

// NMT stop, pre-operational or reset while the loop is closed: a controlled stop first (the
// command waits, the latest one wins), then the command (apply_nmt, in the cycle after the
// stop ended). Everything else takes effect at once.
template <class S>
void Joint<S>::handle_nmt(nmt::Command c, StepOutputs& out, uint32_t cycle) {
  counters_.nmt_commands = sat_add(counters_.nmt_commands, 1);
  const bool leaves = c != nmt::Command::kStart;
  if (leaves && (phase_ == Phase::kRunning || phase_ == Phase::kStopping)) {
    nmt_pending_ = true;
    nmt_pending_command_ = c;
    if (phase_ == Phase::kRunning) {
      counters_.nmt_stops = sat_add(counters_.nmt_stops, 1);
      if (!begin_ss1(FaultKind::kNone, static_cast<uint8_t>(c))) {
        torque_off_now(FaultKind::kNone, static_cast<uint8_t>(c));
      }
    }
    return;
  }
  if (nmt_pending_ && phase_ == Phase::kFault && leaves) {
    nmt_pending_command_ = c;  // the stop ended in a fault: the latest command applies next
    return;
  }
  apply_nmt(c, out, cycle);
}

template <class S>
void Joint<S>::apply_nmt(nmt::Command c, StepOutputs& out, uint32_t cycle) {
  nmt_pending_ = false;
  const nmt::NodeState before = nmt_.state;
  const bool is_reset = c == nmt::Command::kResetNode || c == nmt::Command::kResetCommunication;
  if (before == nmt::NodeState::kOperational && c != nmt::Command::kStart) quiesce_drive(out);
  const nmt::NodeEvent ev = nmt::node_apply(nmt_, c);
  if (is_reset) {
    counters_.nmt_resets = sat_add(counters_.nmt_resets, 1);
    if (c == nmt::Command::kResetNode) {
      // Reset node restores the application: the fault latch is cleared.
      fault_ = FaultKind::kNone;
    }
    Frame f;
    if (ev.send_boot_up && nmt::encode_boot_up(cfg_.controller_node_id, f)) announce(out, f);
    counters_.boot_ups = sat_add(counters_.boot_ups, 1);
    hb_ = nmt::HeartbeatProducerState{};
    supervisor_.reset_heartbeat();
    supervisor_.reset_streams();
    phase_ = Phase::kIdle;
    if (cfg_.autostart) nmt::node_apply(nmt_, nmt::Command::kStart);
  }
  const bool entered_operational = nmt_.state == nmt::NodeState::kOperational &&
                                   (before != nmt::NodeState::kOperational || is_reset);
  if (entered_operational) {
    if (cfg_.commanded) port_.restart();  // the system-bus PDO streams start afresh
    if (fault_ != FaultKind::kNone) {
      phase_ = Phase::kFault;  // a latched fault survives stop/start and reset communication
    } else {
      begin_startup(cycle, true);  // never back onto a moving trajectory: hold
    }
  } else if (nmt_.state != nmt::NodeState::kOperational) {
    phase_ = fault_ != FaultKind::kNone ? Phase::kFault : Phase::kIdle;
  }
}

template <class S>
void Joint<S>::handle_frame(const Frame& f, StepOutputs& out, uint32_t cycle) {
  const uint8_t drive = cfg_.drive_node_id;
  if (f.id == proto::kNmtCobId) {
    nmt::NmtRequest r;
    if (nmt::decode_nmt(f, r) && nmt::nmt_addresses(r.node_id, cfg_.controller_node_id)) {
      handle_nmt(r.command, out, cycle);
    }
    return;
  }
  if (cfg_.commanded) {
    namespace sys = proto::system;
    const uint8_t n = cfg_.controller_node_id;
    const uint32_t supervisor_hb = proto::cob_id(proto::FunctionCode::kHeartbeat, sys::kSupervisorNodeId);
    if (f.id == sys::system_cob_id(sys::kCobCommand, n) || f.id == sys::system_cob_id(sys::kCobSetpoint, n) ||
        f.id == sys::system_cob_id(sys::kCobKnotPosition, n) ||
        f.id == sys::system_cob_id(sys::kCobKnotVelocity, n) || f.id == supervisor_hb) {
      // PDOs only in Operational (CiA 301); the heartbeat in every state.
      if (nmt::pdo_allowed(nmt_.state) || f.id == supervisor_hb) port_.receive(f);
      return;
    }
    if (f.id == proto::cob_id(proto::FunctionCode::kSdoRx, n)) {  // the controller's SDO server
      if (nmt::sdo_allowed(nmt_.state)) port_.receive_sdo(f, nmt_.state);
      return;
    }
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kTpdo1, drive)) {
    // Before NMT Start a drive PDO is not expected: not ours to use.
    if (bringup_.drive_started()) supervisor_.on_feedback(f, sync_counter_);
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kTpdo2, drive)) {
    if (bringup_.drive_started()) supervisor_.on_status(f);
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kHeartbeat, drive)) {
    nmt::Heartbeat hb;
    if (!nmt::decode_heartbeat(f, hb)) return;
    supervisor_.on_drive_heartbeat(hb, now_us(cycle));
    if (hb.state == nmt::NodeState::kInitialising &&
        (phase_ == Phase::kConfigure || phase_ == Phase::kStartDrive ||
         phase_ == Phase::kEnabling || phase_ == Phase::kRunning)) {
      enter_fault(FaultKind::kDriveReset, 0, out);  // the drive lost its configuration
      return;
    }
    bringup_.on_drive_seen();
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kSdoTx, drive)) {
    bringup_.on_sdo_response(f, phase_);
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kEmcy, drive)) {
    uint8_t node = 0;
    emcy::Emergency e;
    if (emcy::decode_emcy(f, node, e)) counters_.drive_emcy = sat_add(counters_.drive_emcy, 1);
    return;
  }
  // Anything else (SYNC, other joints' frames) is not this joint's business.
}

template <class S>
void Joint<S>::begin_cycle(const StepInputs& in) {
  cycle_ = in.cycle;
  sync_counter_ = in.sync_counter;
  counters_.deadline_misses = sat_add(counters_.deadline_misses, in.deadline_misses);
  supervisor_.begin_cycle();
  bringup_.begin_cycle();
  control_.begin_cycle();
}

// The cycle's frames in bus order, then the operator's requests.
// The NMT command a controlled stop held back (now that the stop has ended), the cycle's frames
// in bus order, the runner's findings, then the operator's requests.
template <class S>
void Joint<S>::ingest(const StepInputs& in, StepOutputs& out) {
  if (nmt_pending_ && !loop_closed()) apply_nmt(nmt_pending_command_, out, in.cycle);
  for (std::size_t i = 0; i < in.frame_count && in.frames != nullptr; ++i) {
    handle_frame(in.frames[i], out, in.cycle);
  }
  if (in.sync_lost) enter_fault(FaultKind::kSyncLost, 0, out);
  if (in.bus_lost) enter_fault(FaultKind::kBusLost, 0, out);
  // A fault reset clears a latched fault once the joint is torque off (not during its stop),
  // and starts up again holding where the joint is.
  if (in.fault_reset && phase_ == Phase::kFault) reset_fault(in.cycle, out);
  if (in.shutdown && phase_ != Phase::kShutdown) {
    phase_ = Phase::kShutdown;
    cmd_.zero();
  }
}

template <class S>
void Joint<S>::reset_fault(uint32_t cycle, StepOutputs& out) {
  fault_ = FaultKind::kNone;
  counters_.fault_resets = sat_add(counters_.fault_resets, 1);
  emit_emcy(out, emcy::code::kNoError, FaultKind::kNone, 0);  // CiA 301: error reset
  if (nmt_pending_) {
    apply_nmt(nmt_pending_command_, out, cycle);
  } else if (nmt_.state == nmt::NodeState::kOperational) {
    begin_startup(cycle, true);
  } else {
    phase_ = Phase::kIdle;
  }
}

// A commanded joint at its SYNC: what the supervisor's frames of the last window ask
// (command_port.hpp), applied to the phases and the control step. The drive is enabled only
// while the controller is in a power-stage state (sequence() holds the bring-up before
// enabling otherwise); leaving it stops the joint (controlled, from the measured state) and
// turns the torque off; coming back enables the drive again, holding where the joint is.
template <class S>
void Joint<S>::command(uint32_t cycle, StepOutputs& out) {
  if (sync_counter_ == 0 || !nmt::pdo_allowed(nmt_.state)) return;
  JointSituation js;
  js.drive_ready = phase_ == Phase::kRunning;
  js.fault = fault_ != FaultKind::kNone;
  js.fault_active = js.fault && phase_ != Phase::kFault;
  js.q_rad = supervisor_.valid() ? encoder_.joint_rad(supervisor_.feedback().position_counts) : 0.0;
  js.q_d_rad = js.drive_ready ? static_cast<double>(control_.reference(cycle).q) : js.q_rad;
  js.at_rest = !js.drive_ready || control_.source().at_rest(static_cast<R>(control_.time_s(cycle)));
  js.internal_limit = cmd_.saturated;
  js.error_code = js.fault ? emcy_code(fault_) : 0;
  PortOutputs po;
  const CommandIntent in = port_.at_sync(cycle, sync_counter_, js, po);
  for (std::size_t i = 0; i < po.count && out.system_count < out.system_frames.size(); ++i) {
    out.system_frames[out.system_count++] = po.frames[i];
  }
  if (po.emcy_supervisor_lost) emit_emcy(out, emcy::code::kHeartbeat, FaultKind::kNone, 0);
  apply_intent(in, cycle, out);
}

template <class S>
void Joint<S>::apply_intent(const CommandIntent& in, uint32_t cycle, StepOutputs& out) {
  if (in.fault_reset && phase_ == Phase::kFault) reset_fault(cycle, out);
  const bool power = port_.power_requested();
  if (!power && phase_ == Phase::kRunning) {
    // Disable operation, shutdown, disable voltage, a quick stop that ends disabled: stop
    // with the loop closed, then brake and torque off.
    commanded_stop_ = false;
    if (!begin_ss1(FaultKind::kNone, 0)) torque_off_now(FaultKind::kNone, 0);
    return;
  }
  if (power && phase_ == Phase::kStopping && !stop_.active() && fault_ == FaultKind::kNone &&
      !nmt_pending_ && bringup_.drive_started()) {
    phase_ = Phase::kEnabling;  // the drive is configured and started: enable it again
    hold_on_enable_ = true;
    bringup_.begin_enabling(cycle);
    return;
  }
  if (phase_ != Phase::kRunning) {
    // The port commands motion only in Operation enabled, which needs the loop closed: a
    // command that finds it otherwise is counted, never silently lost.
    if (in.move || in.segment || in.stop != StopReason::kNone) {
      counters_.commands_refused = sat_add(counters_.commands_refused, 1);
    }
    return;
  }
  trajectory::Status st = trajectory::Status::kOk;
  if (in.stop != StopReason::kNone) {
    st = control_.begin_commanded_stop(cycle, {static_cast<R>(in.stop_deceleration_rad_s2),
                                               static_cast<R>(in.stop_jerk_rad_s3)});
    commanded_stop_ = st == trajectory::Status::kOk;
  }
  if (in.move) {
    const CommandPortConfig& pc = port_.config();  // with the supervisor's SDO writes
    const trajectory::ProfileLimits<R> lim{static_cast<R>(pc.profile_velocity_rad_s),
                                           static_cast<R>(pc.profile_acceleration_rad_s2),
                                           static_cast<R>(pc.profile_deceleration_rad_s2)};
    const R q1 = static_cast<R>(in.target_rad);
    const uint32_t from = cycle - in.move_late_cycles;  // the start SYNC's cycle
    st = in.quintic ? control_.begin_move_quintic(from, q1, static_cast<R>(in.duration_s))
                    : control_.begin_move_trapezoid(from, q1, lim);
    commanded_stop_ = false;
  }
  if (in.segment) {
    trajectory::Sample<R> k;
    k.q = static_cast<R>(in.knot_q_rad);
    k.qd = static_cast<R>(in.knot_qd_rad_s);
    k.qdd = static_cast<R>(in.knot_qdd_rad_s2);
    st = control_.stream_to(cycle, cycle + in.knot_in_cycles, k, static_cast<R>(in.knot_torque_Nm));
    commanded_stop_ = false;
  }
  if (st != trajectory::Status::kOk) counters_.commands_refused = sat_add(counters_.commands_refused, 1);
}

// The drive's heartbeat, then from the first expected feedback on the watchdog, the limits on
// every valid feedback, and the drive's own state while the loop is closed.
// The drive's heartbeat, then from the first expected feedback on the watchdog; on every
// valid feedback with the loop closed the plausibility of the position first (a bogus reading
// must not pass for a limit), then the limits, the drive's own state, and the tracking.
template <class S>
void Joint<S>::supervise(uint32_t cycle, StepOutputs& out) {
  if (supervisor_.heartbeat_timed_out(now_us(cycle)) && phase_ != Phase::kIdle &&
      phase_ != Phase::kShutdown) {
    enter_fault(FaultKind::kDriveHeartbeat, 0, out);
  }
  const auto watched = [this] { return phase_ == Phase::kEnabling || loop_closed(); };
  if (watched()) latch(supervisor_.watchdog(), out);
  if (!watched() || !supervisor_.fresh()) return;
  if (loop_closed()) supervise_motion(cycle, out);
  if (!watched()) return;
  const Verdict limits = supervisor_.limits();
  latch(limits, out);
  if (limits.ok() && loop_closed()) latch(supervisor_.drive_state(), out);
}

template <class S>
void Joint<S>::supervise_motion(uint32_t cycle, StepOutputs& out) {
  const proto::Feedback& fb = supervisor_.feedback();
  MotionSample m;
  m.cycle = cycle;
  m.position_counts = fb.position_counts;
  m.qdot_rad_s = encoder_.joint_rad_s(fb.velocity_raw);
  m.q_d_rad = static_cast<double>(control_.reference(cycle).q);
  m.command_clipped = cmd_.saturated;
  m.drive_limit = fb.warning_or_limit;
  latch(motion_.check_feedback(m), out);
  if (loop_closed()) latch(motion_.check_tracking(m), out);
}

// The start-up phases (wait drive .. enabling): what to send, what to latch.
template <class S>
void Joint<S>::sequence(uint32_t cycle, StepOutputs& out) {
  BringupFeedback fb;
  fb.fresh = supervisor_.fresh();
  fb.valid = supervisor_.valid();
  fb.state = supervisor_.feedback().state;
  fb.limits = supervisor_.limits();
  const bool enable_allowed = !cfg_.commanded || port_.power_requested();
  const BringupStep s = bringup_.apply(phase_, cycle, fb, cmd_.controlword, enable_allowed);
  if (s.send) emit(out, s.frame);
  phase_ = s.phase;
  switch (s.event) {
    case BringupEvent::kDriveStarted:
      supervisor_.reset_streams();  // the drive's PDO streams start with NMT Start
      break;
    case BringupEvent::kFeedbackArrived:
      supervisor_.restart_watchdog();
      break;
    case BringupEvent::kEnabled:
      control_.start(cycle, supervisor_.feedback().position_counts,
                     hold_on_enable_ || cfg_.commanded);
      commanded_stop_ = false;
      motion_.restart(supervisor_.feedback().position_counts, cycle,
                      static_cast<double>(control_.reference(cycle).q));
      if (hold_on_enable_) counters_.holds = sat_add(counters_.holds, 1);
      break;
    case BringupEvent::kNone:
      break;
  }
  latch(s.fault, out);
}

// The closed loop, in every cycle of kRunning (the first one included).
// The closed loop, in every cycle of kRunning (the first one included) and of a controlled
// stop, which then ends at rest or on its timeout.
template <class S>
void Joint<S>::close_loop(uint32_t cycle, StepOutputs& out) {
  if (!loop_closed()) return;
  cmd_.controlword = cia402::cw::kCmdEnableOperation;
  const proto::Feedback* fresh = supervisor_.fresh() ? &supervisor_.feedback() : nullptr;
  const double v_before_V = cmd_.v_c_V;
  const bool first_stop_cycle = phase_ == Phase::kStopping && stop_.current().cycle == cycle;
  if (!control_.apply(cycle, fresh, cmd_)) {
    enter_fault(FaultKind::kControlInvalid, 0, out);
    return;
  }
  if (phase_ == Phase::kRunning && commanded_stop_ &&
      control_.source().at_rest(static_cast<R>(control_.time_s(cycle)))) {
    control_.hold_reference(cycle);  // the commanded stop came to rest: hold there
    commanded_stop_ = false;
  }
  if (phase_ != Phase::kStopping) return;
  if (first_stop_cycle && control_.ran()) {
    const double dv = cmd_.v_c_V - v_before_V;
    stop_.current().step_V = dv < 0 ? -dv : dv;
  }
  const bool ramp_done = control_.source().at_rest(static_cast<R>(control_.time_s(cycle)));
  const double qdot = fresh != nullptr ? encoder_.joint_rad_s(fresh->velocity_raw) : 0.0;
  const StopOutcome o = stop_.apply(cycle, fresh != nullptr, qdot, ramp_done);
  if (o == StopOutcome::kRest) end_stop(o);
  if (o == StopOutcome::kTimeout) escalate(FaultKind::kNone);
}

// The heartbeat, then the command last (what ends this joint's cycle at the SYNC producer).
template <class S>
void Joint<S>::emit_cycle(uint32_t cycle, StepOutputs& out) {
  if (cfg_.heartbeat_period_ms > 0 && nmt_.state != nmt::NodeState::kInitialising) {
    const nmt::HeartbeatProducerConfig hc{cfg_.heartbeat_period_ms};
    if (nmt::heartbeat_producer_due(hc, hb_, now_us(cycle))) {
      Frame f;
      if (nmt::encode_heartbeat(cfg_.controller_node_id, nmt_.state, f)) announce(out, f);
    }
  }
  // One command per SYNC: a step that took no new SYNC (the shutdown step; a real-time tick
  // ahead of the SYNC producer's timer) sends none, since a second RPDO1 bound to the SYNC
  // already answered is a duplicate the drive never acts on.
  if (nmt::pdo_allowed(nmt_.state) && phase_ != Phase::kIdle && sync_counter_ != answered_sync_) {
    const proto::Command c{cmd_.controlword, proto::SetpointKind::kVoltage, cmd_.setpoint_raw};
    Frame f;
    // Bound to this cycle's SYNC: the answer to the feedback of cycle k (rule 2).
    if (proto::encode_command_bound(cfg_.drive_node_id, c, sync_counter_, f) ==
        proto::CodecStatus::kOk) {
      emit(out, f);
      counters_.commands_sent = sat_add(counters_.commands_sent, 1);
      answered_sync_ = sync_counter_;
    }
  }
}

template <class S>
Telemetry Joint<S>::telemetry(uint32_t cycle) const {
  Telemetry tm;
  tm.cycle = cycle;
  tm.running = control_.ran();
  tm.t_s = phase_ == Phase::kRunning || control_.ran() ? control_.time_s(cycle) : 0.0;
  tm.q_d_rad = loop_closed() || control_.ran() ? control_.q_d_rad() : 0.0;
  tm.q_rad = supervisor_.valid() ? encoder_.joint_rad(supervisor_.feedback().position_counts) : 0;
  tm.e_rad = control_.ran() ? control_.e_rad() : 0.0;
  tm.v_c_V = cmd_.v_c_V;
  tm.node = node_view();
  tm.phase = phase_;
  tm.drive_state = supervisor_.feedback().state;
  tm.controlword = cmd_.controlword;
  tm.feedback_fresh = supervisor_.fresh();
  tm.saturated = cmd_.saturated;
  tm.fault = fault_;
  tm.reaction = reaction();
  return tm;
}

template <class S>
ReactionState Joint<S>::reaction() const {
  switch (phase_) {
    case Phase::kRunning:
      return control_.source().kind() == SourceKind::kHold ? ReactionState::kHolding
                                                           : ReactionState::kRunning;
    case Phase::kStopping:
      return stop_.active() ? ReactionState::kSs1 : ReactionState::kSto;
    case Phase::kFault:
      return ReactionState::kSto;
    case Phase::kIdle:
    case Phase::kWaitDrive:
    case Phase::kConfigure:
    case Phase::kStartDrive:
    case Phase::kEnabling:
    case Phase::kShutdown:
      break;
  }
  return ReactionState::kNone;
}

template <class S>
void Joint<S>::step(const StepInputs& in, StepOutputs& out) {
  out.count = 0;
  out.system_count = 0;
  out.telemetry = Telemetry{};
  if (!ok_) return;
  begin_cycle(in);
  ingest(in, out);
  supervise(in.cycle, out);
  sequence(in.cycle, out);
  if (cfg_.commanded) command(in.cycle, out);
  close_loop(in.cycle, out);
  emit_cycle(in.cycle, out);
  out.telemetry = telemetry(in.cycle);
}

template <class S>
bool Joint<S>::expects_feedback() const {
  if (!bringup_.drive_started() || !nmt::pdo_allowed(nmt_.state)) return false;
  if (phase_ == Phase::kFault) {
    return fault_ != FaultKind::kFeedbackMissing && fault_ != FaultKind::kDriveHeartbeat &&
           fault_ != FaultKind::kStartTimeout && fault_ != FaultKind::kDriveReset &&
           fault_ != FaultKind::kSyncLost && fault_ != FaultKind::kBusLost;
  }
  return phase_ == Phase::kStartDrive || phase_ == Phase::kEnabling || phase_ == Phase::kRunning ||
         phase_ == Phase::kStopping || phase_ == Phase::kShutdown;
}

template <class S>
NodeView Joint<S>::node_view() const {
  if (phase_ == Phase::kFault) return NodeView::kFault;
  switch (nmt_.state) {
    case nmt::NodeState::kInitialising:
      return NodeView::kBoot;
    case nmt::NodeState::kPreOperational:
      return NodeView::kPreOperational;
    case nmt::NodeState::kStopped:
      return NodeView::kStopped;
    case nmt::NodeState::kOperational:
      return phase_ == Phase::kRunning || phase_ == Phase::kStopping ? NodeView::kEnabled
                                                                      : NodeView::kOperational;
  }
  return NodeView::kBoot;
}

template <class S>
Counters Joint<S>::counters() const {
  Counters c = counters_;
  c.feedback = supervisor_.feedback_counters();
  c.drive_status = supervisor_.status_counters();
  c.frames_rejected = supervisor_.frames_rejected();
  c.bad_feedback_cycles = supervisor_.bad_feedback_cycles();
  c.sdo_aborts = bringup_.sdo_aborts();
  c.running_cycles = control_.running_cycles();
  return c;
}

template class Joint<control::FloatScalars<double>>;
template class Joint<control::FloatScalars<float>>;
template class Joint<control::FixedScalars>;

}  // namespace dservo::joint
