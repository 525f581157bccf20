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
  bringup_.configure(BringupConfig::from(c));
  nmt_ = nmt::NodeMachine{};
  phase_ = Phase::kIdle;
  fault_ = FaultKind::kNone;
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
void Joint<S>::emit_emcy(StepOutputs& out, uint16_t code, FaultKind k, uint16_t detail) {
  if (!nmt::emcy_allowed(nmt_.state)) return;
  emcy::Emergency e;
  e.error_code = code;
  e.error_register = emcy::error_register_bits(code);
  // Manufacturer field (project use, controller side): byte 3 = fault kind, 4..5 = detail
  // (the drive's 0x603F error code, the refused SDO index, or the last E2E status).
  e.manufacturer[0] = static_cast<uint8_t>(k);
  e.manufacturer[1] = static_cast<uint8_t>(detail & 0xFFu);
  e.manufacturer[2] = static_cast<uint8_t>(detail >> 8);
  Frame f;
  if (emcy::encode_emcy(cfg_.controller_node_id, e, f)) emit(out, f);
}

template <class S>
void Joint<S>::begin_startup(uint32_t cycle) {
  phase_ = Phase::kWaitDrive;
  bringup_.begin(cycle);
  cmd_.zero();
  cmd_.saturated = false;
  supervisor_.reset_streams();
}

template <class S>
void Joint<S>::enter_fault(FaultKind k, uint16_t detail, StepOutputs& out) {
  if (phase_ == Phase::kFault) return;
  phase_ = Phase::kFault;
  fault_ = k;
  counters_.faults = sat_add(counters_.faults, 1);
  const std::size_t i = static_cast<std::size_t>(k);
  if (i < kFaultKinds) counters_.faults_by_kind[i] = sat_add(counters_.faults_by_kind[i], 1);
  cmd_.zero();
  emit_emcy(out, emcy_code(k), k, detail);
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
  if (!ok_) return;
  nmt::node_boot(nmt_);
  Frame f;
  if (nmt::encode_boot_up(cfg_.controller_node_id, f)) emit(out, f);
  counters_.boot_ups = sat_add(counters_.boot_ups, 1);
  hb_ = nmt::HeartbeatProducerState{};
  supervisor_.reset_heartbeat();
  phase_ = Phase::kIdle;
  if (cfg_.autostart) {
    nmt::node_apply(nmt_, nmt::Command::kStart);
    begin_startup(0);
  }
}

template <class S>
void Joint<S>::handle_nmt(nmt::Command c, StepOutputs& out, uint32_t cycle) {
  counters_.nmt_commands = sat_add(counters_.nmt_commands, 1);
  const nmt::NodeState before = nmt_.state;
  const bool is_reset = c == nmt::Command::kResetNode || c == nmt::Command::kResetCommunication;
  if (before == nmt::NodeState::kOperational && c != nmt::Command::kStart) quiesce_drive(out);
  const nmt::NodeEvent ev = nmt::node_apply(nmt_, c);
  if (is_reset) {
    if (c == nmt::Command::kResetNode) {
      // Reset node restores the application: the fault latch is cleared.
      fault_ = FaultKind::kNone;
    }
    Frame f;
    if (ev.send_boot_up && nmt::encode_boot_up(cfg_.controller_node_id, f)) emit(out, f);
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
    if (fault_ != FaultKind::kNone) {
      phase_ = Phase::kFault;  // a latched fault survives stop/start and reset communication
    } else {
      begin_startup(cycle);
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
  sync_counter_ = in.sync_counter;
  counters_.deadline_misses = sat_add(counters_.deadline_misses, in.deadline_misses);
  supervisor_.begin_cycle();
  bringup_.begin_cycle();
  control_.begin_cycle();
}

// The cycle's frames in bus order, then the operator's requests.
template <class S>
void Joint<S>::ingest(const StepInputs& in, StepOutputs& out) {
  for (std::size_t i = 0; i < in.frame_count && in.frames != nullptr; ++i) {
    handle_frame(in.frames[i], out, in.cycle);
  }
  if (in.fault_reset && phase_ == Phase::kFault) {
    fault_ = FaultKind::kNone;
    emit_emcy(out, emcy::code::kNoError, FaultKind::kNone, 0);  // CiA 301: error reset
    if (nmt_.state == nmt::NodeState::kOperational) {
      begin_startup(in.cycle);
    } else {
      phase_ = Phase::kIdle;
    }
  }
  if (in.shutdown && phase_ != Phase::kShutdown) {
    phase_ = Phase::kShutdown;
    cmd_.zero();
  }
}

// The drive's heartbeat, then from the first expected feedback on the watchdog, the limits on
// every valid feedback, and the drive's own state while the loop is closed.
template <class S>
void Joint<S>::supervise(uint32_t cycle, StepOutputs& out) {
  if (supervisor_.heartbeat_timed_out(now_us(cycle)) && phase_ != Phase::kIdle &&
      phase_ != Phase::kShutdown) {
    enter_fault(FaultKind::kDriveHeartbeat, 0, out);
  }
  const auto watched = [this] { return phase_ == Phase::kEnabling || phase_ == Phase::kRunning; };
  if (watched()) latch(supervisor_.watchdog(), out);
  if (watched() && supervisor_.fresh()) {
    const Verdict limits = supervisor_.limits();
    latch(limits, out);
    if (limits.ok() && phase_ == Phase::kRunning) latch(supervisor_.drive_state(), out);
  }
}

// The start-up phases (wait drive .. enabling): what to send, what to latch.
template <class S>
void Joint<S>::sequence(uint32_t cycle, StepOutputs& out) {
  BringupFeedback fb;
  fb.fresh = supervisor_.fresh();
  fb.valid = supervisor_.valid();
  fb.state = supervisor_.feedback().state;
  fb.limits = supervisor_.limits();
  const BringupStep s = bringup_.apply(phase_, cycle, fb, cmd_.controlword);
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
      control_.start(cycle, supervisor_.feedback().position_counts);
      break;
    case BringupEvent::kNone:
      break;
  }
  latch(s.fault, out);
}

// The closed loop, in every cycle of kRunning (the first one included).
template <class S>
void Joint<S>::close_loop(uint32_t cycle, StepOutputs& out) {
  if (phase_ != Phase::kRunning) return;
  cmd_.controlword = cia402::cw::kCmdEnableOperation;
  const proto::Feedback* fresh = supervisor_.fresh() ? &supervisor_.feedback() : nullptr;
  if (!control_.apply(cycle, fresh, cmd_)) enter_fault(FaultKind::kControlInvalid, 0, out);
}

// The heartbeat, then the command last (what ends this joint's cycle at the SYNC producer).
template <class S>
void Joint<S>::emit_cycle(uint32_t cycle, StepOutputs& out) {
  if (cfg_.heartbeat_period_ms > 0 && nmt_.state != nmt::NodeState::kInitialising) {
    const nmt::HeartbeatProducerConfig hc{cfg_.heartbeat_period_ms};
    if (nmt::heartbeat_producer_due(hc, hb_, now_us(cycle))) {
      Frame f;
      if (nmt::encode_heartbeat(cfg_.controller_node_id, nmt_.state, f)) emit(out, f);
    }
  }
  if (nmt::pdo_allowed(nmt_.state) && phase_ != Phase::kIdle) {
    const proto::Command c{cmd_.controlword, proto::SetpointKind::kVoltage, cmd_.setpoint_raw};
    Frame f;
    // Bound to this cycle's SYNC: the answer to the feedback of cycle k (rule 2).
    if (proto::encode_command_bound(cfg_.drive_node_id, c, sync_counter_, f) ==
        proto::CodecStatus::kOk) {
      emit(out, f);
      counters_.commands_sent = sat_add(counters_.commands_sent, 1);
    }
  }
}

template <class S>
Telemetry Joint<S>::telemetry(uint32_t cycle) const {
  Telemetry tm;
  tm.cycle = cycle;
  tm.running = control_.ran();
  tm.t_s = phase_ == Phase::kRunning || control_.ran() ? control_.time_s(cycle) : 0.0;
  tm.q_d_rad = phase_ == Phase::kRunning ? control_.q_d_rad() : 0.0;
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
  return tm;
}

template <class S>
void Joint<S>::step(const StepInputs& in, StepOutputs& out) {
  out.count = 0;
  out.telemetry = Telemetry{};
  if (!ok_) return;
  begin_cycle(in);
  ingest(in, out);
  supervise(in.cycle, out);
  sequence(in.cycle, out);
  close_loop(in.cycle, out);
  emit_cycle(in.cycle, out);
  out.telemetry = telemetry(in.cycle);
}

template <class S>
bool Joint<S>::expects_feedback() const {
  if (!bringup_.drive_started() || !nmt::pdo_allowed(nmt_.state)) return false;
  if (phase_ == Phase::kFault) {
    return fault_ != FaultKind::kFeedbackMissing && fault_ != FaultKind::kDriveHeartbeat &&
           fault_ != FaultKind::kStartTimeout && fault_ != FaultKind::kDriveReset;
  }
  return phase_ == Phase::kStartDrive || phase_ == Phase::kEnabling || phase_ == Phase::kRunning ||
         phase_ == Phase::kShutdown;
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
      return phase_ == Phase::kRunning ? NodeView::kEnabled : NodeView::kOperational;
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
