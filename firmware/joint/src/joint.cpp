#include "dservo/joint/joint.hpp"

namespace dservo::joint {

namespace cia402 = proto::cia402;
namespace nmt = proto::nmt;
namespace sdo = proto::sdo;
namespace emcy = proto::emcy;
using proto::E2EStatus;
using proto::Frame;

namespace {

constexpr double kTwoPi = 6.283185307179586;

constexpr bool finite(double x) {
  return x == x && x - x == 0.0;
}

uint32_t sat_add(uint32_t a, uint32_t b) {
  return a > UINT32_MAX - b ? UINT32_MAX : a + b;
}

void accumulate(proto::E2ECounters& into, const proto::E2ECounters& c) {
  into.ok = sat_add(into.ok, c.ok);
  into.ok_some_lost = sat_add(into.ok_some_lost, c.ok_some_lost);
  into.lost_frames = sat_add(into.lost_frames, c.lost_frames);
  into.initial = sat_add(into.initial, c.initial);
  into.repeated = sat_add(into.repeated, c.repeated);
  into.wrong_sequence = sat_add(into.wrong_sequence, c.wrong_sequence);
  into.wrong_crc = sat_add(into.wrong_crc, c.wrong_crc);
  into.wrong_length = sat_add(into.wrong_length, c.wrong_length);
  into.no_new_data = sat_add(into.no_new_data, c.no_new_data);
}

bool in_range(double x, double lo, double hi) {
  return finite(x) && x >= lo && x <= hi;
}

}  // namespace

const char* to_string(NodeView v) {
  switch (v) {
    case NodeView::kBoot:
      return "boot";
    case NodeView::kPreOperational:
      return "pre-operational";
    case NodeView::kOperational:
      return "operational";
    case NodeView::kEnabled:
      return "enabled";
    case NodeView::kStopped:
      return "stopped";
    case NodeView::kFault:
      return "fault";
  }
  return "?";
}

const char* to_string(Phase p) {
  switch (p) {
    case Phase::kIdle:
      return "idle";
    case Phase::kWaitDrive:
      return "wait_drive";
    case Phase::kConfigure:
      return "configure";
    case Phase::kStartDrive:
      return "start_drive";
    case Phase::kEnabling:
      return "enabling";
    case Phase::kRunning:
      return "running";
    case Phase::kFault:
      return "fault";
    case Phase::kShutdown:
      return "shutdown";
  }
  return "?";
}

const char* to_string(FaultKind k) {
  switch (k) {
    case FaultKind::kNone:
      return "none";
    case FaultKind::kFeedbackMissing:
      return "feedback_missing";
    case FaultKind::kFeedbackInvalid:
      return "feedback_invalid";
    case FaultKind::kDriveHeartbeat:
      return "drive_heartbeat";
    case FaultKind::kDriveFault:
      return "drive_fault";
    case FaultKind::kDriveLeftEnabled:
      return "drive_left_enabled";
    case FaultKind::kDriveReset:
      return "drive_reset";
    case FaultKind::kPositionLimit:
      return "position_limit";
    case FaultKind::kVelocityLimit:
      return "velocity_limit";
    case FaultKind::kSdoAbort:
      return "sdo_abort";
    case FaultKind::kSdoTimeout:
      return "sdo_timeout";
    case FaultKind::kStartTimeout:
      return "start_timeout";
    case FaultKind::kEnableTimeout:
      return "enable_timeout";
    case FaultKind::kControlInvalid:
      return "control_invalid";
  }
  return "?";
}

uint16_t emcy_code(FaultKind k) {
  switch (k) {
    case FaultKind::kNone:
      return emcy::code::kNoError;
    case FaultKind::kFeedbackMissing:
    case FaultKind::kStartTimeout:
      return emcy::code::kRpdoTimeout;
    case FaultKind::kFeedbackInvalid:
      return emcy::code::kProtocol;
    case FaultKind::kDriveHeartbeat:
    case FaultKind::kDriveReset:
    case FaultKind::kSdoTimeout:
      return emcy::code::kHeartbeat;
    case FaultKind::kPositionLimit:
      return emcy::code::kReferenceLimit;
    case FaultKind::kVelocityLimit:
      return kEmcyVelocityController;
    case FaultKind::kControlInvalid:
      return emcy::code::kInternalSoftware;
    case FaultKind::kDriveFault:
    case FaultKind::kDriveLeftEnabled:
    case FaultKind::kSdoAbort:
    case FaultKind::kEnableTimeout:
      return emcy::code::kDeviceSpecific;
  }
  return emcy::code::kGeneric;
}

ConfigCheck check_config(const JointConfig& c) {
  auto bad = [](ConfigStatus s, const char* f) { return ConfigCheck{s, f}; };
  if (c.joint < 1 || c.joint > proto::kMaxJoints) return bad(ConfigStatus::kBadNodeId, "joint");
  if (!proto::is_valid_node_id(c.controller_node_id)) {
    return bad(ConfigStatus::kBadNodeId, "controller_node_id");
  }
  if (!proto::is_valid_node_id(c.drive_node_id) || c.drive_node_id == c.controller_node_id) {
    return bad(ConfigStatus::kBadNodeId, "drive_node_id");
  }
  // Signed: a negative ratio is a gear that turns the motor against the joint (PUMA 560
  // joints 1 and 3); the loops close on the motor side either way.
  if (!in_range(c.k_r < 0 ? -c.k_r : c.k_r, 1e-3, 1e4)) return bad(ConfigStatus::kBadValue, "k_r");
  if (c.encoder_cpr < 4 || c.encoder_cpr > (1u << 30)) {
    return bad(ConfigStatus::kBadEncoder, "encoder_cpr");
  }
  if (!proto::voltage_lsb_valid(c.voltage_lsb_uV)) {
    return bad(ConfigStatus::kBadVoltageLsb, "voltage_lsb_uV");
  }
  // The voltage limit must be representable on the bus at this resolution.
  const double bus_max_V = 32767.0 * static_cast<double>(c.voltage_lsb_uV) * 1e-6;
  if (!in_range(c.servo.v_max_V, 1e-6, bus_max_V)) return bad(ConfigStatus::kBadLimit, "v_max_V");
  if (!in_range(c.hold_voltage_V, -c.servo.v_max_V, c.servo.v_max_V)) {
    return bad(ConfigStatus::kBadValue, "hold_voltage_V");
  }
  if (!in_range(c.servo.period_s, 1e-5, 0.1)) return bad(ConfigStatus::kBadValue, "period_s");
  const Limits& l = c.limits;
  if (!finite(l.q_min_rad) || !finite(l.q_max_rad) || !(l.q_min_rad < l.q_max_rad)) {
    return bad(ConfigStatus::kBadLimit, "position");
  }
  if (!in_range(l.qdot_max_rad_s, 1e-6, 1e4)) return bad(ConfigStatus::kBadLimit, "velocity");
  const TrajectorySpec& t = c.trajectory;
  if (!in_range(t.q0_rad, l.q_min_rad, l.q_max_rad) ||
      !in_range(t.q1_rad, l.q_min_rad, l.q_max_rad)) {
    return bad(ConfigStatus::kBadTrajectory, "trajectory.q");
  }
  if (!in_range(t.t0_s, 0, 1e6)) return bad(ConfigStatus::kBadTrajectory, "trajectory.start_s");
  if (c.feedback_max_delta < 1 || c.feedback_max_delta > 14) {
    return bad(ConfigStatus::kBadValue, "feedback_max_delta");
  }
  if (c.feedback_missing_cycles < 1 || c.feedback_missing_cycles > 100000) {
    return bad(ConfigStatus::kBadTimeout, "feedback_missing_cycles");
  }
  const uint32_t timeouts[] = {c.drive_boot_timeout_cycles, c.sdo_timeout_cycles,
                               c.start_timeout_cycles, c.enable_timeout_cycles};
  for (uint32_t x : timeouts) {
    if (x < 1 || x > 10000000) return bad(ConfigStatus::kBadTimeout, "startup timeout");
  }
  if (c.drive_heartbeat_timeout_ms > 60000) {
    return bad(ConfigStatus::kBadTimeout, "drive_heartbeat_timeout_ms");
  }
  if (c.disturbance_count > 0 && c.disturbance_Nm == nullptr) {
    return bad(ConfigStatus::kBadValue, "disturbance");
  }
  for (std::size_t i = 0; i < c.disturbance_count; ++i) {
    if (!in_range(c.disturbance_Nm[i], -1e4, 1e4))
      return bad(ConfigStatus::kBadValue, "disturbance");
  }
  return {};
}

std::array<SdoWrite, kSdoWrites> startup_writes(const JointConfig& c) {
  const double lsb_V = static_cast<double>(c.voltage_lsb_uV) * 1e-6;
  double lim = c.servo.v_max_V / lsb_V;
  uint32_t lim_raw = static_cast<uint32_t>(lim);
  if (static_cast<double>(lim_raw) < lim) ++lim_raw;  // round up
  if (lim_raw > 32767u) lim_raw = 32767u;
  return {{
      {proto::od::index::kModesOfOperation, 0, 1,
       proto::bytes::from_i8(proto::kModeCyclicSyncVoltage)},
      {proto::od::index::kTargetVoltageResolution, 0, 4, c.voltage_lsb_uV},
      {proto::od::index::kVoltageLimit, 0, 2, lim_raw},
      {proto::od::index::kProducerHeartbeatTime, 0, 2, c.drive_heartbeat_period_ms},
      {proto::od::index::kConsumerHeartbeatTime, 1, 4,
       nmt::consumer_entry(c.controller_node_id, c.drive_consumer_time_ms)},
  }};
}

template <class S>
ConfigCheck Joint<S>::init(const JointConfig& c) {
  ok_ = false;
  ConfigCheck chk = check_config(c);
  if (!chk.ok()) return chk;
  auto sc = control::make_servo_config<S>(c.design, c.servo);
  if (!sc.ok()) return ConfigCheck{ConfigStatus::kBadServo, sc.field};
  const TrajectorySpec& t = c.trajectory;
  const R q0 = static_cast<R>(t.q0_rad), q1 = static_cast<R>(t.q1_rad);
  const R t0 = static_cast<R>(t.t0_s), T = static_cast<R>(t.duration_s);
  trajectory::Status ts = t.kind == TrajectoryKind::kQuintic
                              ? trajectory::Quintic<R>::make(q0, q1, t0, T, quintic_)
                              : trajectory::Trapezoid<R>::make(
                                    q0, q1, t0, T, static_cast<R>(t.cruise_rad_s), trapezoid_);
  if (ts != trajectory::Status::kOk) {
    return ConfigCheck{ConfigStatus::kBadTrajectory, ts == trajectory::Status::kCruiseOutOfRange
                                                         ? "trajectory.cruise_rad_s"
                                                         : "trajectory.duration_s"};
  }
  cfg_ = c;
  servo_cfg_ = sc.config;
  writes_ = startup_writes(c);
  period_us_ = static_cast<uint32_t>(c.servo.period_s * 1e6 + 0.5);
  rad_per_count_ = kTwoPi / static_cast<double>(c.encoder_cpr);
  fb_cfg_ = proto::feedback_checker_config(c.drive_node_id, c.feedback_max_delta);
  st_cfg_ = proto::drive_status_checker_config(c.drive_node_id);
  nmt_ = nmt::NodeMachine{};
  phase_ = Phase::kIdle;
  fault_ = FaultKind::kNone;
  counters_ = Counters{};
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
void Joint<S>::reset_checkers() {
  accumulate(fb_acc_, fb_st_.counters);
  accumulate(st_acc_, st_st_.counters);
  fb_st_ = proto::E2ECheckerState{};
  st_st_ = proto::E2ECheckerState{};
  have_fb_ = false;
  have_status_ = false;
  consecutive_bad_ = 0;
}

template <class S>
void Joint<S>::begin_startup(uint32_t cycle) {
  phase_ = Phase::kWaitDrive;
  phase_cycle_ = cycle;
  drive_seen_ = false;
  drive_started_ = false;
  sdo_step_ = 0;
  sdo_pending_ = false;
  controlword_ = cia402::cw::kCmdDisableVoltage;
  setpoint_raw_ = 0;
  v_c_V_ = 0;
  saturated_ = false;
  reset_checkers();
}

template <class S>
void Joint<S>::enter_fault(FaultKind k, uint16_t detail, StepOutputs& out) {
  if (phase_ == Phase::kFault) return;
  phase_ = Phase::kFault;
  fault_ = k;
  counters_.faults = sat_add(counters_.faults, 1);
  const std::size_t i = static_cast<std::size_t>(k);
  if (i < kFaultKinds) counters_.faults_by_kind[i] = sat_add(counters_.faults_by_kind[i], 1);
  controlword_ = cia402::cw::kCmdDisableVoltage;
  setpoint_raw_ = 0;
  v_c_V_ = 0;
  emit_emcy(out, emcy_code(k), k, detail);
}

// Leaving Operational (NMT stop, pre-operational, reset): this node may send no PDO, so the
// drive is told by NMT to leave Operational too; a drive leaving Operational disables its power
// stage (contract of the drive profile here, CiA 402 0x6007 "abort connection": disable
// voltage), and its RPDO timeout would do the same a few cycles later anyway.
template <class S>
void Joint<S>::quiesce_drive(StepOutputs& out) {
  if (drive_started_) {
    Frame f;
    if (nmt::encode_nmt({nmt::Command::kEnterPreOperational, cfg_.drive_node_id}, f)) emit(out, f);
  }
  drive_started_ = false;
  controlword_ = cia402::cw::kCmdDisableVoltage;
  setpoint_raw_ = 0;
  v_c_V_ = 0;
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
  drive_hb_ = nmt::HeartbeatConsumerState{};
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
    drive_hb_ = nmt::HeartbeatConsumerState{};
    reset_checkers();
    cmd_tx_ = proto::E2ESender{};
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
    if (!drive_started_) return;  // not expected: a drive PDO before NMT Start is not ours to use
    proto::Feedback fb;
    const proto::ReceiveResult r = proto::receive_feedback(drive, fb_cfg_, fb_st_, f, fb);
    if (r.status == proto::CodecStatus::kOk) {
      fb_ = fb;
      have_fb_ = true;
      fresh_ = true;
    } else {
      // kInitial is the checker synchronising on a good frame, not a bad one.
      if (r.e2e != E2EStatus::kInitial) {
        counters_.frames_rejected = sat_add(counters_.frames_rejected, 1);
      }
      last_bad_ = r.e2e;
    }
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kTpdo2, drive)) {
    if (!drive_started_) return;
    proto::DriveStatus st;
    const proto::ReceiveResult r = proto::receive_drive_status(drive, st_cfg_, st_st_, f, st);
    if (r.status == proto::CodecStatus::kOk) {
      status_ = st;
      have_status_ = true;
    } else if (r.e2e != E2EStatus::kInitial) {
      counters_.frames_rejected = sat_add(counters_.frames_rejected, 1);
    }
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kHeartbeat, drive)) {
    nmt::Heartbeat hb;
    if (!nmt::decode_heartbeat(f, hb)) return;
    const nmt::HeartbeatConsumerConfig hc{drive, cfg_.drive_heartbeat_timeout_ms * 1000u};
    nmt::heartbeat_consumer_receive(hc, drive_hb_, hb, now_us(cycle));
    if (hb.state == nmt::NodeState::kInitialising &&
        (phase_ == Phase::kConfigure || phase_ == Phase::kStartDrive ||
         phase_ == Phase::kEnabling || phase_ == Phase::kRunning)) {
      enter_fault(FaultKind::kDriveReset, 0, out);  // the drive lost its configuration
      return;
    }
    drive_seen_ = true;
    return;
  }
  if (f.id == proto::cob_id(proto::FunctionCode::kSdoTx, drive)) {
    if (!sdo_pending_ || phase_ != Phase::kConfigure) return;
    sdo::Message m;
    if (sdo::decode_response(drive, f, m) != sdo::DecodeStatus::kOk) return;
    const SdoWrite& w = writes_[sdo_step_];
    if (m.index != w.index || m.subindex != w.subindex) return;  // not the answer we wait for
    if (m.kind == sdo::Kind::kDownloadResponse) {
      sdo_done_ = true;
    } else if (m.kind == sdo::Kind::kAbort) {
      sdo_abort_ = true;
      sdo_abort_code_ = m.data;
    }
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
bool Joint<S>::check_limits(StepOutputs& out) {
  const double theta = static_cast<double>(fb_.position_counts) * rad_per_count_;
  const double q = theta / cfg_.k_r;
  const double qdot =
      static_cast<double>(proto::velocity_from_raw(fb_.velocity_raw)) * rad_per_count_ / cfg_.k_r;
  if (!(q >= cfg_.limits.q_min_rad && q <= cfg_.limits.q_max_rad)) {
    enter_fault(FaultKind::kPositionLimit, 0, out);
    return false;
  }
  if (!(qdot <= cfg_.limits.qdot_max_rad_s && qdot >= -cfg_.limits.qdot_max_rad_s)) {
    enter_fault(FaultKind::kVelocityLimit, 0, out);
    return false;
  }
  return true;
}

template <class S>
void Joint<S>::run_control(uint32_t cycle, StepOutputs& out) {
  using control::from_real;
  const uint32_t k = cfg_.trajectory.bus_time ? cycle : cycle - run_start_cycle_;
  const double t = static_cast<double>(k) * cfg_.servo.period_s;
  const R tr = static_cast<R>(t);
  const trajectory::Sample<R> s =
      cfg_.trajectory.kind == TrajectoryKind::kQuintic ? quintic_.at(tr) : trapezoid_.at(tr);
  const double kr = cfg_.k_r;
  q_d_rad_ = static_cast<double>(s.q);
  if (!fresh_) {
    // No valid feedback in this cycle (fewer than the watchdog's count): the command of the
    // last cycle is repeated and the control state is not advanced on stale data.
    return;
  }
  const double theta = static_cast<double>(fb_.position_counts) * rad_per_count_;
  const double theta_dot =
      static_cast<double>(proto::velocity_from_raw(fb_.velocity_raw)) * rad_per_count_;
  control::ServoInput<S> in;
  in.ref.theta_d_rad = from_real<typename S::angle>(kr * static_cast<double>(s.q));
  in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(kr * static_cast<double>(s.qd));
  in.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(kr * static_cast<double>(s.qdd));
  in.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(kr * static_cast<double>(s.qddd));
  in.theta_rad = from_real<typename S::angle>(theta);
  in.theta_dot_rad_s = from_real<typename S::rate>(theta_dot);
  if (cfg_.disturbance_count > 0) {
    const std::size_t i = k < cfg_.disturbance_count ? k : cfg_.disturbance_count - 1;
    in.d_hat_Nm = from_real<typename S::torque>(cfg_.disturbance_Nm[i]);
  }
  const control::ServoOutput<S> o = control::servo_apply(servo_cfg_, servo_, in);
  if (!o.valid) {
    enter_fault(FaultKind::kControlInvalid, 0, out);
    return;
  }
  const double v = control::to_real(o.v_c_V);
  const proto::Scaled<int16_t> raw =
      proto::voltage_to_raw(static_cast<float>(v), cfg_.voltage_lsb_uV);
  if (raw.status == proto::ScaleStatus::kNotANumber) {
    enter_fault(FaultKind::kControlInvalid, 0, out);
    return;
  }
  setpoint_raw_ = raw.raw;
  v_c_V_ = static_cast<double>(proto::voltage_from_raw(raw.raw, cfg_.voltage_lsb_uV));
  saturated_ = o.saturated;
  e_rad_ = q_d_rad_ - theta / kr;
  ran_ = true;
  counters_.running_cycles = sat_add(counters_.running_cycles, 1);
}

template <class S>
void Joint<S>::step(const StepInputs& in, StepOutputs& out) {
  out.count = 0;
  out.telemetry = Telemetry{};
  if (!ok_) return;
  const uint32_t cycle = in.cycle;
  counters_.deadline_misses = sat_add(counters_.deadline_misses, in.deadline_misses);
  fresh_ = false;
  ran_ = false;
  e_rad_ = 0;
  sdo_done_ = false;
  sdo_abort_ = false;
  bool saw_feedback_frame = false;
  const uint32_t tpdo1 = proto::cob_id(proto::FunctionCode::kTpdo1, cfg_.drive_node_id);
  for (std::size_t i = 0; i < in.frame_count && in.frames != nullptr; ++i) {
    if (in.frames[i].id == tpdo1 && drive_started_) saw_feedback_frame = true;
    handle_frame(in.frames[i], out, cycle);
  }

  if (in.fault_reset && phase_ == Phase::kFault) {
    fault_ = FaultKind::kNone;
    emit_emcy(out, emcy::code::kNoError, FaultKind::kNone, 0);  // CiA 301: error reset
    if (nmt_.state == nmt::NodeState::kOperational) {
      begin_startup(cycle);
    } else {
      phase_ = Phase::kIdle;
    }
  }
  if (in.shutdown && phase_ != Phase::kShutdown) {
    phase_ = Phase::kShutdown;
    controlword_ = cia402::cw::kCmdDisableVoltage;
    setpoint_raw_ = 0;
    v_c_V_ = 0;
  }

  // Drive heartbeat consumer (armed by the drive's first heartbeat).
  if (cfg_.drive_heartbeat_timeout_ms > 0) {
    const nmt::HeartbeatConsumerConfig hc{cfg_.drive_node_id,
                                          cfg_.drive_heartbeat_timeout_ms * 1000u};
    const nmt::ConsumerEvent ev = nmt::heartbeat_consumer_poll(hc, drive_hb_, now_us(cycle));
    if (ev.timeout_edge && phase_ != Phase::kIdle && phase_ != Phase::kShutdown) {
      enter_fault(FaultKind::kDriveHeartbeat, 0, out);
    }
  }

  // Feedback watchdog: from the first expected feedback on, every cycle must bring one valid
  // frame; `feedback_missing_cycles` bad cycles in a row fault on exactly that cycle.
  const bool watch = phase_ == Phase::kEnabling || phase_ == Phase::kRunning;
  if (watch) {
    if (!saw_feedback_frame) {
      proto::e2e_check_no_data(fb_st_);
      last_bad_ = E2EStatus::kNoNewData;
    }
    if (fresh_) {
      consecutive_bad_ = 0;
    } else {
      consecutive_bad_ = sat_add(consecutive_bad_, 1);
      counters_.bad_feedback_cycles = sat_add(counters_.bad_feedback_cycles, 1);
      if (consecutive_bad_ >= cfg_.feedback_missing_cycles) {
        enter_fault(last_bad_ == E2EStatus::kNoNewData ? FaultKind::kFeedbackMissing
                                                       : FaultKind::kFeedbackInvalid,
                    static_cast<uint16_t>(last_bad_), out);
      }
    }
  }
  // Limits and the drive's own state on every valid feedback from enabling on.
  if ((phase_ == Phase::kEnabling || phase_ == Phase::kRunning) && fresh_) {
    if (check_limits(out)) {
      const cia402::State ds = fb_.state;
      const bool drive_fault =
          ds == cia402::State::kFault || ds == cia402::State::kFaultReactionActive;
      if (phase_ == Phase::kRunning && ds != cia402::State::kOperationEnabled) {
        enter_fault(drive_fault ? FaultKind::kDriveFault : FaultKind::kDriveLeftEnabled,
                    have_status_ ? status_.error_code : 0, out);
      }
    }
  }

  switch (phase_) {
    case Phase::kWaitDrive:
      if (drive_seen_) {
        phase_ = Phase::kConfigure;
        phase_cycle_ = cycle;
        sdo_step_ = 0;
        sdo_pending_ = false;
      } else if (since(cycle) >= cfg_.drive_boot_timeout_cycles) {
        enter_fault(FaultKind::kDriveHeartbeat, 0, out);
      }
      break;
    case Phase::kConfigure:
      if (sdo_abort_) {
        counters_.sdo_aborts = sat_add(counters_.sdo_aborts, 1);
        enter_fault(FaultKind::kSdoAbort, writes_[sdo_step_].index, out);
        break;
      }
      if (sdo_done_) {
        sdo_pending_ = false;
        ++sdo_step_;
      }
      if (sdo_step_ >= writes_.size()) {
        Frame f;
        if (nmt::encode_nmt({nmt::Command::kStart, cfg_.drive_node_id}, f)) emit(out, f);
        drive_started_ = true;
        reset_checkers();
        phase_ = Phase::kStartDrive;
        phase_cycle_ = cycle;
        break;
      }
      if (!sdo_pending_) {
        const SdoWrite& w = writes_[sdo_step_];
        sdo::Message m{sdo::Kind::kDownloadRequest, w.index, w.subindex, w.size, w.value};
        Frame f;
        if (sdo::encode_request(cfg_.drive_node_id, m, f)) emit(out, f);
        sdo_pending_ = true;
        sdo_sent_cycle_ = cycle;
      } else if (cycle - sdo_sent_cycle_ >= cfg_.sdo_timeout_cycles) {
        enter_fault(FaultKind::kSdoTimeout, writes_[sdo_step_].index, out);
      }
      break;
    case Phase::kStartDrive:
      if (fresh_) {
        phase_ = Phase::kEnabling;
        phase_cycle_ = cycle;
        consecutive_bad_ = 0;
        if (check_limits(out)) {
          controlword_ = cia402::controlword_toward_operation_enabled(fb_.state, controlword_);
        }
      } else if (since(cycle) >= cfg_.start_timeout_cycles) {
        enter_fault(FaultKind::kStartTimeout, 0, out);
      }
      break;
    case Phase::kEnabling:
      if (have_fb_ && fb_.state == cia402::State::kOperationEnabled && fresh_) {
        // Bumpless start: filter at the measured position, integrator at the hold voltage,
        // trajectory time 0 in this cycle.
        const double theta = static_cast<double>(fb_.position_counts) * rad_per_count_;
        control::servo_reset(servo_cfg_, servo_, control::from_real<typename S::angle>(theta),
                             control::from_real<typename S::volt>(cfg_.hold_voltage_V));
        run_start_cycle_ = cycle;
        phase_ = Phase::kRunning;
        phase_cycle_ = cycle;
        controlword_ = cia402::cw::kCmdEnableOperation;
        run_control(cycle, out);
      } else if (since(cycle) >= cfg_.enable_timeout_cycles) {
        enter_fault(FaultKind::kEnableTimeout, static_cast<uint16_t>(fb_.state), out);
      } else if (fresh_) {
        controlword_ = cia402::controlword_toward_operation_enabled(fb_.state, controlword_);
      }
      break;
    case Phase::kRunning:
      controlword_ = cia402::cw::kCmdEnableOperation;
      run_control(cycle, out);
      break;
    case Phase::kIdle:
    case Phase::kFault:
    case Phase::kShutdown:
      break;
  }

  // Heartbeat, then the command last (the lockstep producer's end-of-cycle marker).
  if (cfg_.heartbeat_period_ms > 0 && nmt_.state != nmt::NodeState::kInitialising) {
    const nmt::HeartbeatProducerConfig hc{cfg_.heartbeat_period_ms};
    if (nmt::heartbeat_producer_due(hc, hb_, now_us(cycle))) {
      Frame f;
      if (nmt::encode_heartbeat(cfg_.controller_node_id, nmt_.state, f)) emit(out, f);
    }
  }
  if (nmt::pdo_allowed(nmt_.state) && phase_ != Phase::kIdle) {
    const proto::Command c{controlword_, proto::SetpointKind::kVoltage, setpoint_raw_};
    Frame f;
    if (proto::encode_command(cfg_.drive_node_id, c, cmd_tx_, f) == proto::CodecStatus::kOk) {
      emit(out, f);
      counters_.commands_sent = sat_add(counters_.commands_sent, 1);
    }
  }

  Telemetry& tm = out.telemetry;
  tm.cycle = cycle;
  tm.running = ran_;
  tm.t_s = phase_ == Phase::kRunning || ran_
               ? static_cast<double>(cfg_.trajectory.bus_time ? cycle : cycle - run_start_cycle_) *
                     cfg_.servo.period_s
               : 0.0;
  tm.q_d_rad = phase_ == Phase::kRunning ? q_d_rad_ : 0.0;
  tm.q_rad = have_fb_ ? static_cast<double>(fb_.position_counts) * rad_per_count_ / cfg_.k_r : 0;
  tm.e_rad = ran_ ? e_rad_ : 0.0;
  tm.v_c_V = v_c_V_;
  tm.node = node_view();
  tm.phase = phase_;
  tm.drive_state = fb_.state;
  tm.controlword = controlword_;
  tm.feedback_fresh = fresh_;
  tm.saturated = saturated_;
  tm.fault = fault_;
}

template <class S>
bool Joint<S>::expects_feedback() const {
  if (!drive_started_ || !nmt::pdo_allowed(nmt_.state)) return false;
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
  c.feedback = fb_acc_;
  accumulate(c.feedback, fb_st_.counters);
  c.drive_status = st_acc_;
  accumulate(c.drive_status, st_st_.counters);
  return c;
}

template class Joint<control::FloatScalars<double>>;
template class Joint<control::FloatScalars<float>>;
template class Joint<control::FixedScalars>;

}  // namespace dservo::joint
