#include "dservo/sim/drive_node.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "dservo/buslink/lockstep.hpp"
#include "dservo/protocol/arith.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dservo::sim {
namespace {

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
namespace nmt = dservo::protocol::nmt;
namespace od = dservo::protocol::od;

using dp::kTwoPi;
using dp::sat_add;
using dp::sat_increment;
// Below this motor speed a quick stop counts as finished (transition 12 with option 0..4).
constexpr double kQuickStopDone_rad_s = 1.0;

}  // namespace

std::uint32_t brake_release_cycles(double release_delay_s, double period_s) {
  if (!(release_delay_s > 0.0) || !(period_s > 0.0)) return 0;
  // 1e-9 absorbs the rounding of a delay that is a whole number of periods (0.03 / 0.001).
  const double n = std::ceil(release_delay_s / period_s - 1e-9);
  return n >= 4294967295.0 ? UINT32_MAX : static_cast<std::uint32_t>(n);
}

std::uint32_t DriveRejects::total() const {
  std::uint32_t t = 0;
  for (std::uint32_t v : {e2e_repeated, e2e_late, e2e_wrong_sequence, e2e_wrong_crc,
                          e2e_wrong_length, invalid_field, mode_mismatch, bad_service}) {
    t = sat_add(t, v);
  }
  return t;
}

DriveNode::DriveNode(const DriveNodeConfig& config)
    : config_(config),
      node_id_(dp::drive_node_id(config.joint)),
      controller_id_(dp::controller_node_id(config.joint)) {
  if (config_.period_us == 0) config_.period_us = 1;
  od::reset_to_defaults(od_);
  disable_power_stage();
}

std::int64_t DriveNode::od_value(std::uint16_t index, std::uint8_t sub) const {
  std::int64_t v = 0;
  od::get(od_, index, sub, v);
  return v;
}

std::uint32_t DriveNode::voltage_lsb_uV() const {
  return static_cast<std::uint32_t>(od_value(od::index::kTargetVoltageResolution, 0));
}

void DriveNode::push(const dp::Frame& f) {
  // The outbox holds more than one cycle can produce (EMCY x2, TPDO1, TPDO2, heartbeat, SDO);
  // should a caller never drain it, later frames are dropped rather than overwrite earlier.
  if (out_count_ < out_.size()) out_[out_count_++] = f;
}

void DriveNode::send_emcy(std::uint16_t code, std::uint8_t byte3) {
  if (!nmt::emcy_allowed(nmt_.state)) return;
  dp::emcy::Emergency e;
  e.error_code = code;
  e.error_register = dp::emcy::error_register_bits(code);
  e.manufacturer[0] = byte3;
  dp::Frame f;
  if (dp::emcy::encode_emcy(node_id_, e, f)) {
    push(f);
    sat_increment(counters_.emcy_sent);
  }
}

void DriveNode::raise_fault(std::uint16_t code, std::uint8_t byte3) {
  fault_event_ = true;
  pending_fault_code_ = code;
  send_emcy(code, byte3);
}

void DriveNode::reset_communication() {
  // CiA 301: the communication objects (0x1000..0x1FFF) return to their defaults; the
  // protocol state built on them restarts.
  od::Store defaults;
  od::reset_to_defaults(defaults);
  for (std::size_t i = 0; i < od::kEntryCount; ++i) {
    if (od::entries()[i].index < 0x2000u) od_.values[i] = defaults.values[i];
  }
  hb_tx_ = {};
  hb_rx_ = {};
  tpdo2_tx_ = {};
  // The RPDO1 binding needs no restart (the SYNC orders every frame); its counts run on.
  status_sent_ = false;
  stale_run_ = 0;
  rpdo_timeout_active_ = false;
}

void DriveNode::reset_application() {
  od::reset_to_defaults(od_);
  // The drive knows its own encoder (the model's): 0x608F sub 1 reports it.
  od::set(od_, od::index::kPositionEncoderResolution, 1, config_.motor.encoder_cpr);
  sm_ = {};
  command_ = {};
  fault_event_ = false;
  pending_fault_code_ = 0;
  error_code_ = 0;
  statusword_ = 0;
  reported_state_ = sm_.state;
  limited_ = false;
  v_c_V_ = 0.0;
  disable_power_stage();
}

void DriveNode::disable_power_stage() {
  brake_engaged_ = true;
  power_stage_ = config_.dynamic_braking ? PowerStage::kShorted : PowerStage::kOpen;
  enabled_run_ = 0;
  engage_hold_left_ = 0;
}

void DriveNode::boot() {
  reset_application();
  reset_communication();
  nmt_ = {};
  nmt::node_boot(nmt_);
  dp::Frame f;
  if (nmt::encode_boot_up(node_id_, f)) push(f);
}

void DriveNode::shut_down() {
  v_c_V_ = 0.0;
  disable_power_stage();
  nmt_.state = nmt::NodeState::kStopped;
  dp::Frame f;
  if (nmt::encode_heartbeat(node_id_, nmt_.state, f)) push(f);
}

void DriveNode::publish_status(bool force) {
  dp::DriveStatus st;
  st.statusword = statusword_;
  st.mode_display = static_cast<std::int8_t>(od_value(od::index::kModesOfOperation, 0));
  st.error_code = error_code_;
  const bool changed = st.statusword != last_status_.statusword ||
                       st.mode_display != last_status_.mode_display ||
                       st.error_code != last_status_.error_code;
  if (!force && status_sent_ && !changed) return;
  dp::Frame f;
  if (dp::encode_drive_status(node_id_, st, tpdo2_tx_, f) == dp::CodecStatus::kOk) {
    push(f);
    last_status_ = st;
    status_sent_ = true;
  }
}

void DriveNode::on_sync(std::uint32_t cycle, std::uint8_t sync_counter,
                        const DriveSensors& sensors) {
  const std::uint32_t now_us = cycle * config_.period_us;  // wraps; compared wrap-safely
  sync_counter_ = sync_counter;
  dp::e2e_open_cycle(rpdo_rx_, sync_counter_);  // cycle k: nothing of it taken yet
  fresh_command_ = false;
  e2e_emcy_this_cycle_ = false;
  last_motor_velocity_rad_s_ = sensors.motor_velocity_rad_s;

  if (nmt_.state == nmt::NodeState::kPreOperational || nmt_.state == nmt::NodeState::kOperational) {
    const auto cfg = nmt::consumer_config_from_entry(
        static_cast<std::uint32_t>(od_value(od::index::kConsumerHeartbeatTime, 1)));
    if (nmt::heartbeat_consumer_poll(cfg, hb_rx_, now_us).timeout_edge) {
      sat_increment(counters_.heartbeat_timeouts);
      raise_fault(dp::emcy::code::kHeartbeat, 0);
    }
  }

  // Live values, readable by SDO.
  const double counts_s =
      sensors.motor_velocity_rad_s * static_cast<double>(config_.motor.encoder_cpr) / kTwoPi;
  const dp::Scaled<std::int32_t> pos =
      dp::position_to_raw(static_cast<double>(sensors.encoder_counts));
  od::set(od_, od::index::kPositionActualValue, 0, pos.raw);
  od::set(od_, od::index::kVelocityActualValue, 0,
          std::isfinite(counts_s) ? static_cast<std::int64_t>(std::llround(
                                        std::clamp(counts_s, -2147483647.0, 2147483647.0)))
                                  : 0);
  const double rated_mA = static_cast<double>(od_value(od::index::kMotorRatedCurrent, 0));
  const double rated_mNm = static_cast<double>(od_value(od::index::kMotorRatedTorque, 0));
  const double i_A = std::isfinite(sensors.current_A) ? sensors.current_A : 0.0;
  od::set(od_, 0x6078u, 0,
          static_cast<std::int64_t>(std::llround(std::clamp(i_A * 1e6 / rated_mA, -3e4, 3e4))));
  od::set(od_, 0x6077u, 0,
          static_cast<std::int64_t>(
              std::llround(std::clamp(config_.motor.k_t_Nm_A * i_A * 1e6 / rated_mNm, -3e4, 3e4))));

  // Order of the burst: EMCY (above), heartbeat, TPDO2, and TPDO1 last. A controller that
  // steps on its TPDO1 then has every other frame of the burst already.
  nmt::HeartbeatProducerConfig hb_cfg;
  hb_cfg.period_ms = static_cast<std::uint16_t>(od_value(od::index::kProducerHeartbeatTime, 0));
  if (nmt_.state != nmt::NodeState::kInitialising &&
      nmt::heartbeat_producer_due(hb_cfg, hb_tx_, now_us)) {
    dp::Frame f;
    if (nmt::encode_heartbeat(node_id_, nmt_.state, f)) push(f);
  }

  if (nmt::pdo_allowed(nmt_.state)) {
    publish_status(false);
    dp::Feedback fb;
    fb.position_counts = pos.raw;
    fb.velocity_raw = dp::velocity_to_raw(static_cast<float>(counts_s)).raw;
    fb.state = reported_state_;
    fb.warning_or_limit = dp::warning_or_limit_from_statusword(statusword_);
    dp::Frame f;
    if (dp::encode_feedback_bound(node_id_, fb, sync_counter_, f) == dp::CodecStatus::kOk) push(f);
  }
}

void DriveNode::handle_nmt(const dp::Frame& f) {
  nmt::NmtRequest rq;
  if (!nmt::decode_nmt(f, rq)) {
    sat_increment(counters_.rejected.bad_service);
    return;
  }
  if (!nmt::nmt_addresses(rq.node_id, node_id_)) return;
  sat_increment(counters_.nmt_commands);
  const nmt::NodeState before = nmt_.state;
  const nmt::NodeEvent ev = nmt::node_apply(nmt_, rq.command);
  if (ev.reset_application) reset_application();
  if (ev.reset_communication) reset_communication();
  if (ev.send_boot_up) {
    dp::Frame b;
    if (nmt::encode_boot_up(node_id_, b)) push(b);
  }
  if (ev.state == nmt::NodeState::kOperational && before != nmt::NodeState::kOperational) {
    status_sent_ = false;  // TPDO2 once after Start
    stale_run_ = 0;
    rpdo_timeout_active_ = false;
  }
}

void DriveNode::count_e2e_reject(dp::E2EStatus s) {
  DriveRejects& r = counters_.rejected;
  switch (s) {
    case dp::E2EStatus::kRepeated:
      sat_increment(r.e2e_repeated);
      break;
    case dp::E2EStatus::kLate:
      sat_increment(r.e2e_late);
      break;
    case dp::E2EStatus::kWrongSequence:
      sat_increment(r.e2e_wrong_sequence);
      break;
    case dp::E2EStatus::kWrongCrc:
      sat_increment(r.e2e_wrong_crc);
      break;
    case dp::E2EStatus::kWrongLength:
      sat_increment(r.e2e_wrong_length);
      break;
    default:
      return;
  }
  if (!e2e_emcy_this_cycle_) {  // at most one 0x8200 per cycle: a burst must not flood the bus
    e2e_emcy_this_cycle_ = true;
    send_emcy(
        s == dp::E2EStatus::kWrongLength ? dp::emcy::code::kPdoLength : dp::emcy::code::kProtocol,
        static_cast<std::uint8_t>(s));
  }
}

bool DriveNode::handle_rpdo1(const dp::Frame& f) {
  dp::Command c;
  const dp::ReceiveResult r = dp::receive_command_bound(
      node_id_, dp::command_checker_config(node_id_), rpdo_rx_, f, sync_counter_, c);
  const bool bound = r.e2e == dp::E2EStatus::kOk;  // the controller's answer to this cycle
  if (!nmt::pdo_allowed(nmt_.state)) {
    // No PDO is processed outside NMT Operational; the binding still says whether the
    // controller is done with the cycle.
    sat_increment(counters_.rejected.not_operational);
    return bound;
  }
  if (r.status == dp::CodecStatus::kE2E) {
    count_e2e_reject(r.e2e);
    return false;
  }
  if (r.status != dp::CodecStatus::kOk) {
    sat_increment(counters_.rejected.invalid_field);
    return bound;
  }
  const auto mode = static_cast<std::int8_t>(od_value(od::index::kModesOfOperation, 0));
  if (!dp::setpoint_matches_mode(c.kind, mode)) {
    // The whole frame is refused: a controller sending the wrong kind is misconfigured, and
    // its controlword must not enable a drive it does not understand.
    sat_increment(counters_.rejected.mode_mismatch);
    return bound;
  }
  command_ = c;
  fresh_command_ = true;
  sat_increment(counters_.commands_accepted);
  return true;
}

bool DriveNode::on_frame(const dp::Frame& f, std::uint32_t cycle) {
  const std::uint32_t now_us = cycle * config_.period_us;
  if (f.id == dp::kNmtCobId) {
    handle_nmt(f);
    return false;
  }
  if (f.id == dp::cob_id(dp::FunctionCode::kRpdo1, node_id_)) {
    const bool bound = handle_rpdo1(f);
    return buslink::ends_controller_cycle(
        f, node_id_,
        bound ? buslink::CommandVerdict::kAccepted : buslink::CommandVerdict::kRejected);
  }
  if (f.id == dp::cob_id(dp::FunctionCode::kSdoRx, node_id_)) {
    if (!nmt::sdo_allowed(nmt_.state)) return false;
    sat_increment(counters_.sdo_requests);
    dp::Frame resp;
    if (dp::sdo::serve(node_id_, od_, sdo_device_state(), f, resp)) {
      dp::sdo::Message m;
      if (dp::sdo::decode_response(node_id_, resp, m) == dp::sdo::DecodeStatus::kOk &&
          m.kind == dp::sdo::Kind::kAbort && m.data == dp::sdo::abort_code::kDeviceState) {
        sat_increment(counters_.sdo_refused_in_motion);
      }
      push(resp);
    } else {
      sat_increment(counters_.rejected.bad_service);
    }
    return false;
  }
  if (f.id == dp::cob_id(dp::FunctionCode::kHeartbeat, controller_id_)) {
    nmt::Heartbeat hb;
    if (!nmt::decode_heartbeat(f, hb)) {
      sat_increment(counters_.rejected.bad_service);
      return false;
    }
    const auto cfg = nmt::consumer_config_from_entry(
        static_cast<std::uint32_t>(od_value(od::index::kConsumerHeartbeatTime, 1)));
    nmt::heartbeat_consumer_receive(cfg, hb_rx_, hb, now_us);
  }
  return false;
}

dp::od::DeviceState DriveNode::sdo_device_state() const {
  // Power stage on (Operation enabled, Quick stop active, Fault reaction active): motion. The
  // objects that scale or supervise it (od table: writable at standstill only) are refused
  // with 0x08000022, so nothing changes under a moving joint.
  if (dp::cia402::power_stage_enabled(sm_.state)) return dp::od::DeviceState::kMotion;
  return nmt_.state == nmt::NodeState::kOperational ? dp::od::DeviceState::kOperational
                                                    : dp::od::DeviceState::kPreOperational;
}

double DriveNode::setpoint_to_voltage_V(const dp::Command& c) const {
  if (c.kind == dp::SetpointKind::kVoltage) {
    return static_cast<double>(dp::voltage_from_raw(c.setpoint_raw, voltage_lsb_uV()));
  }
  // Cyclic synchronous torque: an ideal current loop. The drive limits the torque to 0x6072
  // and sets v_c so that the armature (inductance neglected, as in the plant) carries
  // i = τ / k_t at the measured speed: v_a = R_a i + k_v ω_m, v_c = v_a / G_v.
  const double max_pm = static_cast<double>(od_value(od::index::kMaxTorque, 0));
  const double rated_Nm = static_cast<double>(od_value(od::index::kMotorRatedTorque, 0)) * 1e-3;
  const double pm = std::clamp(static_cast<double>(c.setpoint_raw), -max_pm, max_pm);
  const double tau_Nm = pm * 1e-3 * rated_Nm;
  const DriveMotorData& m = config_.motor;
  const double v_a = m.R_a_ohm * tau_Nm / m.k_t_Nm_A + m.k_v_V_s_rad * last_motor_velocity_rad_s_;
  return v_a / m.G_v;
}

double DriveNode::end_cycle(std::uint32_t cycle) {
  static_cast<void>(cycle);  // the step itself needs no time; kept for the contract's symmetry
  const bool operational = nmt::pdo_allowed(nmt_.state);
  std::uint16_t controlword = c4::cw::kCmdDisableVoltage;
  if (operational) {
    if (fresh_command_) {
      stale_run_ = 0;
      rpdo_timeout_active_ = false;
    } else {
      dp::e2e_check_no_data(rpdo_rx_);
      if (stale_run_ != UINT32_MAX) ++stale_run_;
      sat_increment(counters_.stale_cycles);
      if (stale_run_ >= config_.rpdo_timeout_cycles && !rpdo_timeout_active_ &&
          sm_.state == c4::State::kOperationEnabled) {
        rpdo_timeout_active_ = true;
        raise_fault(dp::emcy::code::kRpdoTimeout, 0);
      }
    }
    controlword = command_.controlword;
  } else {
    // Outside NMT Operational no command is processed: the drive disables its power stage
    // (Disable voltage) and the state machine falls back to Switch on disabled.
    stale_run_ = 0;
  }

  c4::DriveInputs in;
  in.controlword = controlword;
  in.initialised = true;
  in.fault_present = fault_event_ || hb_rx_.timed_out || rpdo_timeout_active_;
  // The power stage is switched off at once, so the fault reaction ends one cycle later.
  in.fault_reaction_done = sm_.state == c4::State::kFaultReactionActive;
  in.quick_stop_done = std::fabs(last_motor_velocity_rad_s_) < kQuickStopDone_rad_s;
  in.voltage_present = true;
  c4::DriveConfig dcfg;
  dcfg.quick_stop_option_code =
      static_cast<std::int16_t>(od_value(od::index::kQuickStopOptionCode, 0));
  const c4::StepResult step = c4::drive_step(dcfg, sm_, in);
  if (step.transition == 13) {
    sat_increment(counters_.faults);
    error_code_ = pending_fault_code_;
  }
  if (sm_.state == c4::State::kFaultReactionActive || sm_.state == c4::State::kFault) {
    if (fault_event_) error_code_ = pending_fault_code_;
    fault_event_ = false;  // absorbed: the state machine holds the fault now
  }
  if (step.transition == 15) {
    error_code_ = dp::emcy::code::kNoError;
    send_emcy(dp::emcy::code::kNoError, 0);  // CiA 301: EMCY on the reset of an error
  }

  double v = 0.0;
  limited_ = false;
  const bool usable = fresh_command_ || stale_run_ <= config_.hold_stale_cycles;
  const bool enabled = sm_.state == c4::State::kOperationEnabled && operational;
  // A controlled disable (transition 5, from Operation enabled with the brake open and the
  // power stage driving) holds the last voltage while the brake engages; it stays controlled
  // only in Switched on / Ready to switch on with NMT Operational and no fault pending.
  const bool controlled_disable = step.transition == 5 && power_stage_ == PowerStage::kOn &&
                                  enabled_run_ > config_.brake_release_cycles &&
                                  config_.brake_engage_cycles > 0;
  const bool still_controlled =
      engage_hold_left_ > 0 && operational && !in.fault_present &&
      (sm_.state == c4::State::kSwitchedOn || sm_.state == c4::State::kReadyToSwitchOn);
  bool holding = false;
  if (enabled) {
    brake_engaged_ = false;  // release on entering Operation enabled
    power_stage_ = PowerStage::kOn;
    engage_hold_left_ = 0;
    if (enabled_run_ != UINT32_MAX) ++enabled_run_;
  } else if (controlled_disable || still_controlled) {
    if (controlled_disable) {
      engage_hold_left_ = config_.brake_engage_cycles;
      hold_V_ = v_c_V_;  // the voltage of the last cycle in Operation enabled
    }
    brake_engaged_ = true;  // the engage delay runs from this cycle
    power_stage_ = PowerStage::kOn;
    enabled_run_ = 0;
    --engage_hold_left_;
    holding = true;
  } else {
    disable_power_stage();
  }
  // The first brake_release_cycles cycles of Operation enabled: 0 V while the brake opens.
  const bool brake_open = enabled_run_ > config_.brake_release_cycles;
  if (enabled && brake_open && usable) {
    v = setpoint_to_voltage_V(command_);
    const std::uint32_t lsb = voltage_lsb_uV();
    const double limit_V = dp::voltage_lsb_valid(lsb)
                               ? static_cast<double>(od_value(od::index::kVoltageLimit, 0)) *
                                     static_cast<double>(lsb) * 1e-6
                               : 0.0;
    if (!std::isfinite(v)) v = 0.0;
    if (std::fabs(v) > limit_V) {
      v = std::copysign(limit_V, v);
      limited_ = true;
      sat_increment(counters_.voltage_clamped_cycles);
    }
  }
  if (holding) v = hold_V_;
  v_c_V_ = v;

  in.internal_limit = limited_;
  // While the brake opens (the first brake_release_cycles cycles of Operation enabled, 0 V) the
  // drive reports Switched on: a controller starts its loop and its trajectory clock on the
  // first Operation enabled it sees, which comes in the cycle the setpoint first applies.
  const bool releasing = enabled && enabled_run_ < config_.brake_release_cycles;
  reported_state_ = releasing ? c4::State::kSwitchedOn : sm_.state;
  statusword_ = c4::make_statusword(reported_state_, in);
  od::set(od_, od::index::kStatusword, 0, statusword_);
  od::set(od_, od::index::kControlword, 0, controlword);
  od::set(od_, od::index::kModesOfOperationDisplay, 0, od_value(od::index::kModesOfOperation, 0));
  od::set(od_, od::index::kErrorCode, 0, error_code_);
  od::set(od_, od::index::kErrorRegister, 0, dp::emcy::error_register_bits(error_code_));
  if (command_.kind == dp::SetpointKind::kVoltage) {
    od::set(od_, od::index::kTargetVoltage, 0, command_.setpoint_raw);
  } else {
    od::set(od_, od::index::kTargetTorque, 0, command_.setpoint_raw);
  }
  return v_c_V_;
}

}  // namespace dservo::sim
