#include "dservo/joint/command_port.hpp"

#include "dservo/protocol/arith.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dservo::joint {

namespace sys = proto::system;
namespace c402 = proto::cia402;

namespace od = proto::controller_od;
namespace ix = proto::controller_od::index;

namespace {
double abs_of(double x) { return x < 0 ? -x : x; }
// A quantity in an object's units (`per_unit` counts per unit, a power of ten), and back: the
// raw value is the nearest count, saturated (NaN: 0; od::set then clamps it to the object's
// range), and raw / per_unit the nearest double to the decimal value.
int64_t to_raw(double v, double per_unit) {
  const double r = v * per_unit;
  if (r != r) return 0;
  constexpr double kLimit = 4e18;  // well inside int64_t
  if (r >= kLimit) return static_cast<int64_t>(kLimit);
  if (r <= -kLimit) return -static_cast<int64_t>(kLimit);
  return static_cast<int64_t>(r < 0 ? r - 0.5 : r + 0.5);
}
double from_raw(int64_t raw, double per_unit) { return static_cast<double>(raw) / per_unit; }
constexpr double kPerRad = 1e7, kPerRadS = 1e6, kPerRadS2 = 1e3, kPerRadS3 = 1e3;
}  // namespace

void CommandPort::configure(const CommandPortConfig& c) {
  *this = CommandPort{};
  cfg_ = c;
  objects_from_config();
  derive_from_config();
  restart();
}

void CommandPort::derive_from_config() {
  stream_cfg_.node_id = cfg_.node_id;
  stream_cfg_.period_cycles = cfg_.knot_period;
  stream_cfg_.overflow = cfg_.overflow;
  hb_cfg_ = proto::nmt::consumer_config_from_entry(cfg_.supervisor_heartbeat);
}

// The configured objects into the dictionary (every other object keeps its default).
void CommandPort::objects_from_config() {
  od::reset_to_defaults(od_, cfg_.node_id);
  od::set(od_, ix::kConsumerHeartbeatTime, 1, cfg_.supervisor_heartbeat);
  od::set(od_, ix::kSyncCounterOverflow, 0, cfg_.overflow);
  od::set(od_, ix::kTpdoCommBase, 2, cfg_.slot_period);
  od::set(od_, ix::kTpdoCommBase, 6, cfg_.slot_start);
  od::set(od_, ix::kStreamGapLimit, 0, cfg_.gap_limit);
  od::set(od_, ix::kTorqueOffsetResolution, 0, cfg_.torque_lsb_uNm);
  od::set(od_, ix::kStopJerk, 0, to_raw(cfg_.stop_jerk_rad_s3, kPerRadS3));
  od::set(od_, ix::kFollowingErrorWindow, 0, to_raw(cfg_.following_error_window_rad, kPerRad));
  od::set(od_, ix::kPositionWindow, 0, to_raw(cfg_.position_window_rad, kPerRad));
  od::set(od_, ix::kProfileVelocity, 0, to_raw(cfg_.profile_velocity_rad_s, kPerRadS));
  od::set(od_, ix::kProfileAcceleration, 0, to_raw(cfg_.profile_acceleration_rad_s2, kPerRadS2));
  od::set(od_, ix::kProfileDeceleration, 0, to_raw(cfg_.profile_deceleration_rad_s2, kPerRadS2));
  od::set(od_, ix::kQuickStopDeceleration, 0, to_raw(cfg_.quick_stop_deceleration_rad_s2, kPerRadS2));
  od::set(od_, ix::kMotionProfileType, 0, cfg_.profile_type);
  od::set(od_, ix::kInterpolationTimePeriod, 1, cfg_.knot_period);
}

// After an SDO write: the port's integer objects into the configuration in force (exact: an
// object not written still holds its configured value). The scaled objects are taken over one
// at a time by receive_sdo, so that the others keep their configured doubles bit for bit.
void CommandPort::config_from_objects() {
  const auto v = [this](uint16_t index, uint8_t sub) { return od::value_or(od_, index, sub, 0); };
  cfg_.supervisor_heartbeat = static_cast<uint32_t>(v(ix::kConsumerHeartbeatTime, 1));
  cfg_.slot_period = static_cast<uint8_t>(v(ix::kTpdoCommBase, 2));
  cfg_.slot_start = static_cast<uint8_t>(v(ix::kTpdoCommBase, 6));
  cfg_.gap_limit = static_cast<uint8_t>(v(ix::kStreamGapLimit, 0));
  cfg_.torque_lsb_uNm = static_cast<uint32_t>(v(ix::kTorqueOffsetResolution, 0));
  cfg_.profile_type = static_cast<int16_t>(v(ix::kMotionProfileType, 0));
  cfg_.knot_period = static_cast<uint8_t>(v(ix::kInterpolationTimePeriod, 1));
  derive_from_config();
}

void CommandPort::receive_sdo(const proto::Frame& f, proto::nmt::NodeState nmt) {
  proto::Frame answer;
  int written = -1;
  if (!proto::sdo::serve(cfg_.node_id, od::table(), od_.values.data(), od::device_state(nmt, fsa_.state), f, answer,
                         &written)) {
    return;  // not a request for this node
  }
  counters_.sdo_requests = proto::sat_add(counters_.sdo_requests, 1);
  if (written >= 0 && od::entries()[static_cast<std::size_t>(written)].index == ix::kSyncCounterOverflow &&
      od_.values[static_cast<std::size_t>(written)] != cfg_.overflow) {
    // 0x1019 is the time base's (the drive bus SYNC producer's), which the joint counts its
    // cycles by from its configuration (sync_overflow): another value cannot be taken over at
    // run time. Refused with "data cannot be transferred because of local control".
    od_.values[static_cast<std::size_t>(written)] = cfg_.overflow;
    written = -1;
    proto::sdo::Message a;
    a.kind = proto::sdo::Kind::kAbort;
    a.index = ix::kSyncCounterOverflow;
    a.data = proto::sdo::abort_code::kLocalControl;
    proto::sdo::encode_response(cfg_.node_id, a, answer);
  }
  proto::sdo::Message m;
  if (proto::sdo::decode_response(cfg_.node_id, answer, m) == proto::sdo::DecodeStatus::kOk &&
      m.kind == proto::sdo::Kind::kAbort) {
    counters_.sdo_aborts = proto::sat_add(counters_.sdo_aborts, 1);
  }
  if (written >= 0) {
    const proto::od::Entry& e = od::entries()[static_cast<std::size_t>(written)];
    const int64_t raw = od_.values[static_cast<std::size_t>(written)];
    counters_.sdo_writes = proto::sat_add(counters_.sdo_writes, 1);
    switch (e.index) {  // the scaled ones, one field each
      case ix::kStopJerk: cfg_.stop_jerk_rad_s3 = from_raw(raw, kPerRadS3); break;
      case ix::kFollowingErrorWindow: cfg_.following_error_window_rad = from_raw(raw, kPerRad); break;
      case ix::kPositionWindow: cfg_.position_window_rad = from_raw(raw, kPerRad); break;
      case ix::kProfileVelocity: cfg_.profile_velocity_rad_s = from_raw(raw, kPerRadS); break;
      case ix::kProfileAcceleration: cfg_.profile_acceleration_rad_s2 = from_raw(raw, kPerRadS2); break;
      case ix::kProfileDeceleration: cfg_.profile_deceleration_rad_s2 = from_raw(raw, kPerRadS2); break;
      case ix::kQuickStopDeceleration: cfg_.quick_stop_deceleration_rad_s2 = from_raw(raw, kPerRadS2); break;
      default: config_from_objects(); break;
    }
  }
  if (sdo_pending_) counters_.sdo_answers_replaced = proto::sat_add(counters_.sdo_answers_replaced, 1);
  sdo_answer_ = answer;
  sdo_pending_ = true;
}

void CommandPort::queue_event(const proto::Frame& f) {
  if (!cfg_.events_on_system_bus) return;
  const auto is_heartbeat = [](const proto::Frame& g) {
    proto::nmt::Heartbeat h;
    return proto::nmt::decode_heartbeat(g, h);
  };
  const bool heartbeat = is_heartbeat(f);
  const bool queued_heartbeat = event_count_ > 0 && is_heartbeat(events_[event_count_ - 1]);
  if (heartbeat && queued_heartbeat) {
    events_[event_count_ - 1] = f;  // the newest NMT state
    return;
  }
  if (heartbeat) {
    if (event_count_ == kMaxEvents) {  // EMCYs only: the heartbeat waits for the next one
      counters_.events_dropped = proto::sat_add(counters_.events_dropped, 1);
      return;
    }
    events_[event_count_++] = f;
    return;
  }
  // An EMCY: before a waiting heartbeat; with the queue full, the oldest EMCY goes.
  const proto::Frame hb = queued_heartbeat ? events_[event_count_ - 1] : proto::Frame{};
  std::size_t emcys = queued_heartbeat ? event_count_ - 1 : event_count_;
  const std::size_t room = queued_heartbeat ? kMaxEvents - 1 : kMaxEvents;
  if (emcys == room) {
    for (std::size_t i = 1; i < emcys; ++i) events_[i - 1] = events_[i];
    --emcys;
    counters_.events_dropped = proto::sat_add(counters_.events_dropped, 1);
  }
  events_[emcys++] = f;
  event_count_ = emcys;
  if (queued_heartbeat) events_[event_count_++] = hb;
}

void CommandPort::restart() {
  // NMT Start: every system-bus PDO stream of the node begins again at counter 0.
  sys::e2e_expect_counter_zero(cmd_rx_);
  sys::e2e_expect_counter_zero(sp_rx_);
  sys::e2e_expect_counter_zero(stream_.a);
  sys::e2e_expect_counter_zero(stream_.b);
  sys::e2e_restart(status_tx_);
  sys::e2e_restart(position_tx_);
  sys::stream_reset(stream_);
  window_has_cmd_ = window_has_sp_ = have_sp_ = false;
  pending_move_ = move_active_ = halted_ = last_knot_valid_ = false;
}

bool CommandPort::power_requested() const {
  if (c402::power_stage_enabled(fsa_.state)) return true;
  return fsa_.state == c402::State::kSwitchedOn &&
         c402::decode_command(cmd_.controlword) == c402::Command::kEnableOperation;
}

void CommandPort::receive(const proto::Frame& f) {
  const uint8_t n = cfg_.node_id;
  if (f.id == sys::system_cob_id(sys::kCobCommand, n)) {
    sys::Command c;
    const proto::ReceiveResult r = sys::receive_command(n, sys::command_checker_config(n), cmd_rx_, f, c);
    if (r.status == proto::CodecStatus::kOk) {
      window_cmd_ = c;
      window_has_cmd_ = true;
    } else {
      counters_.frames_rejected = proto::sat_add(counters_.frames_rejected, 1);
    }
    return;
  }
  if (f.id == sys::system_cob_id(sys::kCobSetpoint, n)) {
    sys::Setpoint p;
    const proto::ReceiveResult r = sys::receive_setpoint(n, sys::setpoint_checker_config(n), sp_rx_, f, p);
    if (r.status == proto::CodecStatus::kOk) {
      window_sp_ = p;
      window_has_sp_ = true;
    } else {
      counters_.frames_rejected = proto::sat_add(counters_.frames_rejected, 1);
    }
    return;
  }
  if (f.id == sys::system_cob_id(sys::kCobKnotPosition, n) ||
      f.id == sys::system_cob_id(sys::kCobKnotVelocity, n)) {
    sys::stream_receive(stream_cfg_, stream_, f, last_sync_);
    return;
  }
  proto::nmt::Heartbeat hb;
  if (proto::nmt::decode_heartbeat(f, hb)) {
    proto::nmt::heartbeat_consumer_receive(hb_cfg_, hb_, hb, now_us());
  }
}

void CommandPort::link_stop(StopReason why, CommandIntent& in) {
  link_stop_ = true;
  counters_.link_stops = proto::sat_add(counters_.link_stops, 1);
  in.stop = why;
  in.stop_deceleration_rad_s2 = cfg_.quick_stop_deceleration_rad_s2;
  in.stop_jerk_rad_s3 = cfg_.stop_jerk_rad_s3;
  pending_move_ = false;
  move_active_ = false;
  last_knot_valid_ = false;
  sys::stream_reset(stream_);
}

void CommandPort::take_setpoint(const sys::CommandEvents& ev, uint8_t now) {
  const bool enabled_pp = fsa_.state == c402::State::kOperationEnabled && mode_display_ == 1;
  const sys::SetpointDecision d = sys::decide_setpoint(ev, cmd_, have_sp_, sp_, enabled_pp,
                                                       move_active_, now, cfg_.overflow);
  const bool quintic = cfg_.profile_type == -1;
  if (d.verdict != sys::SetpointVerdict::kAccepted || (quintic && sp_.duration_ms == 0)) {
    refused_ = true;
    counters_.setpoints_refused = proto::sat_add(counters_.setpoints_refused, 1);
    return;
  }
  refused_ = false;
  ack_accepted_ = true;
  have_sp_ = false;  // consumed: the next set-point needs its own RPDO2
  accepted_id_ = sp_.setpoint_id;
  target_rad_ = sys::position_from_raw(sp_.target_position);
  pending_duration_s_ = static_cast<double>(sp_.duration_ms) * 1e-3;
  pending_quintic_ = quintic;
  pending_move_ = true;
  pending_start_ = sys::sync_add(now, d.delay_cycles, cfg_.overflow);
  move_active_ = true;
  move_started_ = false;
  link_stop_ = false;
  counters_.setpoints_accepted = proto::sat_add(counters_.setpoints_accepted, 1);
}

void CommandPort::follow_stream(uint8_t now, CommandIntent& in) {
  const sys::StreamView v = sys::stream_at_sync(stream_cfg_, stream_, now);
  gap_ = v.gap;
  if (halted_) return;
  if (v.gap > cfg_.gap_limit) {
    if (!link_stop_) {
      counters_.stream_gaps = proto::sat_add(counters_.stream_gaps, 1);
      link_stop(StopReason::kStreamGap, in);
    }
    return;
  }
  // The knot in force reached at rest with none after it: the stream has ended (or pauses)
  // there and the joint holds, so the mode may change (a move after a stream).
  if (!v.has_next && last_knot_valid_ && v.has_current && v.current.tag == last_knot_tag_ &&
      v.current.velocity == 0 && v.current.acceleration == 0) {
    last_knot_valid_ = false;
    return;
  }
  if (!v.has_next || (last_knot_valid_ && v.next.tag == last_knot_tag_)) return;
  in.segment = true;
  in.knot_in_cycles = v.next_in;
  in.knot_q_rad = sys::position_from_raw(v.next.position);
  in.knot_qd_rad_s = sys::velocity_from_raw(v.next.velocity);
  in.knot_qdd_rad_s2 = sys::acceleration_from_raw(v.next.acceleration);
  in.knot_torque_Nm = sys::torque_offset_from_raw(v.next.torque_offset, cfg_.torque_lsb_uNm);
  last_knot_tag_ = v.next.tag;
  last_knot_valid_ = true;
  link_stop_ = false;  // a knot ahead is a new command: the stream resumes
  counters_.segments = proto::sat_add(counters_.segments, 1);
}

CommandIntent CommandPort::at_sync(uint32_t cycle, uint8_t now, const JointSituation& js,
                                   PortOutputs& out) {
  out.count = 0;
  out.emcy_supervisor_lost = false;
  cycle_ = cycle;
  last_sync_ = now;
  CommandIntent in;
  // Take over what the last window brought (transmission type 0): data before the command.
  if (window_has_sp_) {
    sp_ = window_sp_;
    have_sp_ = true;
    window_has_sp_ = false;
  }
  if (window_has_cmd_) {
    cmd_ = window_cmd_;
    window_has_cmd_ = false;
  }
  const sys::CommandEvents ev = sys::track_command(tracker_, cmd_.controlword);

  // 1. The supervisor's heartbeat.
  const proto::nmt::ConsumerEvent hb = proto::nmt::heartbeat_consumer_poll(hb_cfg_, hb_, now_us());
  if (hb.timeout_edge) {
    counters_.supervisor_timeouts = proto::sat_add(counters_.supervisor_timeouts, 1);
    out.emcy_supervisor_lost = true;
  }
  const bool supervisor_lost = hb.status == proto::nmt::ConsumerStatus::kTimedOut;

  // 2. The CiA 402 state machine on the controlword in force and the joint's situation.
  c402::DriveInputs di;
  di.controlword = cmd_.controlword;
  // Transition 4 (and 16) enable the power stage: the controller reports Operation enabled
  // only once its drive is enabled and the loop holds (the joint enables it when
  // power_requested()); until then it stays Switched on (Quick stop active).
  const c402::Command asked = c402::decode_command(cmd_.controlword);
  if (asked == c402::Command::kEnableOperation && !js.drive_ready &&
      (fsa_.state == c402::State::kSwitchedOn || fsa_.state == c402::State::kReadyToSwitchOn)) {
    di.controlword = c402::cw::kCmdSwitchOn;
  }
  di.initialised = true;
  di.voltage_present = js.drive_ready;
  // In Fault a reset edge clears it once the joint's reaction is over (transition 15).
  di.fault_present = fsa_.state == c402::State::kFault ? js.fault_active : js.fault;
  di.fault_reaction_done = !js.fault_active;
  di.quick_stop_done = js.at_rest;
  c402::DriveConfig dc;
  dc.quick_stop_option_code = 6;  // 0x605A: ramp, then stay in Quick stop active holding
  const c402::State before = fsa_.state;
  c402::drive_step(dc, fsa_, di);
  const c402::State st = fsa_.state;
  if (st == c402::State::kOperationEnabled && before != c402::State::kOperationEnabled &&
      before != c402::State::kQuickStopActive) {
    // Entering Operation enabled the reference is where the joint is, at rest: nothing pending.
    pending_move_ = move_active_ = halted_ = last_knot_valid_ = false;
    sys::stream_reset(stream_);
  }
  if (before == c402::State::kOperationEnabled && st == c402::State::kQuickStopActive) {
    in.stop = StopReason::kQuickStop;
    in.stop_deceleration_rad_s2 = cfg_.quick_stop_deceleration_rad_s2;
  in.stop_jerk_rad_s3 = cfg_.stop_jerk_rad_s3;
    pending_move_ = move_active_ = last_knot_valid_ = false;
    sys::stream_reset(stream_);
  }
  if (before == c402::State::kFault && st != c402::State::kFault) in.fault_reset = true;
  in.close_loop = c402::power_stage_enabled(st) && js.drive_ready;
  in.open_loop = c402::power_stage_enabled(before) && !c402::power_stage_enabled(st);

  // The mode changes only while the joint holds: no move, no stream in progress.
  if (cmd_.mode != mode_display_ && !move_active_ && !last_knot_valid_ &&
      (cmd_.mode == 0 || cmd_.mode == 1 || cmd_.mode == 8)) {
    mode_display_ = cmd_.mode;
    sys::stream_reset(stream_);
  }

  if (st == c402::State::kOperationEnabled) {
    if (supervisor_lost && !link_stop_ && (move_active_ || last_knot_valid_ || !js.at_rest)) {
      link_stop(StopReason::kSupervisorLost, in);
    }
    // 5. Halt.
    if (ev.halt && !halted_ && in.stop == StopReason::kNone) {
      halted_ = true;
      in.stop = StopReason::kHalt;
      in.stop_deceleration_rad_s2 = cfg_.profile_deceleration_rad_s2;
      in.stop_jerk_rad_s3 = cfg_.stop_jerk_rad_s3;
      pending_move_ = false;
      last_knot_valid_ = false;
    } else if (ev.halt_released && halted_) {
      halted_ = false;
      if (mode_display_ == 1 && move_active_) {  // the same target, from the held state
        pending_move_ = true;
        // At the release's start counter (RPDO1 byte 5; 0: now), so that the joints of a
        // coordinated move, released one per SYNC window, go on in one cycle.
        pending_start_ = cmd_.start_sync != 0 ? cmd_.start_sync : now;
        pending_duration_s_ = pending_duration_s_ > 0 ? pending_duration_s_ : 1.0;
      }
    }
    // 3. PP.
    if (mode_display_ == 1 && !halted_) {
      if (ev.new_setpoint) take_setpoint(ev, now);
      // The start is a SYNC counter, not a count of steps: a joint that missed the start SYNC (a
      // skipped cycle) starts in the next one as of the start cycle (move_late_cycles), so
      // that every joint of a coordinated move follows the same trajectory in time.
      const uint8_t ahead = sys::sync_forward(now, pending_start_, cfg_.overflow);
      if (pending_move_ && in.stop == StopReason::kNone) {
        if (ahead == 0 || ahead >= cfg_.overflow / 2) {
          in.move = true;
          in.move_late_cycles = ahead == 0 ? 0u : static_cast<uint32_t>(cfg_.overflow - ahead);
          in.target_rad = target_rad_;
          in.quintic = pending_quintic_;
          in.duration_s = pending_duration_s_;
          pending_move_ = false;
          move_started_ = true;
          counters_.moves_started = proto::sat_add(counters_.moves_started, 1);
        }
      } else if (move_started_ && js.at_rest && !in.move) {
        move_active_ = false;
        move_started_ = false;
      }
    }
    // 4. CSP.
    if (mode_display_ == 8 && in.stop == StopReason::kNone) follow_stream(now, in);
  }
  ack_ = sys::pp_acknowledge(ack_, ack_accepted_, cmd_.controlword);
  ack_accepted_ = false;
  emit_status(now, js, out);
  return in;
}

void CommandPort::emit_status(uint8_t now, const JointSituation& js, PortOutputs& out) {
  sys::ControllerStatus s;
  s.state = fsa_.state;
  s.voltage = js.drive_ready;
  s.internal_limit = js.internal_limit;
  s.target_reached = mode_display_ == 1 ? !move_active_ && abs_of(target_rad_ - js.q_rad) <= cfg_.position_window_rad
                                        : js.at_rest;
  s.bit12 = mode_display_ == 1 ? ack_ : (mode_display_ == 8 && last_knot_valid_);
  s.following_error = abs_of(js.q_d_rad - js.q_rad) > cfg_.following_error_window_rad;
  s.setpoint_refused = refused_;
  s.link_stop = link_stop_;
  statusword_ = sys::controller_statusword(s);
  // The live objects, as of this SYNC (what an SDO read until the next one answers).
  const double e_rad = js.q_d_rad - js.q_rad;
  od::set(od_, ix::kStatusword, 0, statusword_);
  od::set(od_, ix::kModesOfOperationDisplay, 0, mode_display_);
  od::set(od_, ix::kControlword, 0, cmd_.controlword);
  od::set(od_, ix::kModesOfOperation, 0, cmd_.mode);
  od::set(od_, ix::kPositionActualValue, 0, sys::position_to_raw(js.q_rad).raw);
  od::set(od_, ix::kFollowingErrorActual, 0, to_raw(e_rad, kPerRad));
  od::set(od_, ix::kFollowingErrorScaled, 0, sys::following_error_to_raw(e_rad).raw);
  od::set(od_, ix::kStreamGapCounter, 0, gap_ > 15 ? 15 : gap_);
  od::set(od_, ix::kErrorRegister, 0, js.fault ? 1 : 0);
  od::set(od_, ix::kErrorCode, 0, js.error_code);
  if (!sys::own_slot(now, cfg_.slot_period, cfg_.slot_start)) return;
  sys::Status t;
  t.gap_counter = gap_ > 15 ? 15 : gap_;
  t.statusword = statusword_;
  t.mode_display = mode_display_;
  t.following_error = sys::following_error_to_raw(js.q_d_rad - js.q_rad).raw;
  t.error_register = js.fault ? 1 : 0;
  if (sys::encode_status(cfg_.node_id, t, status_tx_, out.frames[out.count]) == proto::CodecStatus::kOk) {
    ++out.count;
  }
  if (sdo_pending_) {  // the SDO answer in TPDO2's place
    out.frames[out.count++] = sdo_answer_;
    sdo_pending_ = false;
    return;
  }
  if (event_count_ > 0) {  // else the controller's EMCY or heartbeat in TPDO2's place
    out.frames[out.count++] = events_[0];
    for (std::size_t i = 1; i < event_count_; ++i) events_[i - 1] = events_[i];
    --event_count_;
    counters_.events_sent = proto::sat_add(counters_.events_sent, 1);
    return;
  }
  sys::PositionReport p;
  p.accepted_setpoint_id = accepted_id_;
  p.position_actual = sys::position_to_raw(js.q_rad).raw;
  if (sys::encode_position(cfg_.node_id, p, position_tx_, out.frames[out.count]) == proto::CodecStatus::kOk) {
    ++out.count;
  }
}

}  // namespace dservo::joint
