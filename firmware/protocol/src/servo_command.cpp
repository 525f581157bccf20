#include "dservo/protocol/servo_command.hpp"

namespace dservo::protocol::system {

CommandEvents track_command(CommandTracker& t, uint16_t cw) {
  namespace c = cia402::cw;
  CommandEvents e;
  e.state_command = cia402::decode_command(cw);
  const uint16_t rose = static_cast<uint16_t>(cw & ~t.previous);
  const uint16_t fell = static_cast<uint16_t>(~cw & t.previous);
  e.new_setpoint = (rose & c::kNewSetpoint) != 0;
  e.change_immediately = (cw & c::kChangeSetImmediately) != 0;
  e.relative = (cw & c::kRelative) != 0;
  e.halt = (cw & c::kHalt) != 0;
  e.halt_released = (fell & c::kHalt) != 0;
  e.fault_reset = (rose & c::kFaultReset) != 0;
  t.previous = cw;
  return e;
}

SetpointDecision decide_setpoint(const CommandEvents& ev, const Command& cmd, bool have_data,
                                 const Setpoint& data, bool enabled_in_pp, bool move_active,
                                 uint8_t now, uint8_t overflow) {
  if (!enabled_in_pp) return {SetpointVerdict::kNotEnabled, 0};
  if (ev.relative) return {SetpointVerdict::kRelative, 0};
  if (!have_data) return {SetpointVerdict::kNoData, 0};
  if (data.setpoint_id != cmd.setpoint_id) return {SetpointVerdict::kIdMismatch, 0};
  if (move_active && !ev.change_immediately) return {SetpointVerdict::kBusy, 0};
  const StartResult s = start_rule(now, cmd.start_sync, overflow);
  if (s.decision == StartDecision::kInvalid) return {SetpointVerdict::kBadStart, 0};
  if (s.decision == StartDecision::kLate) return {SetpointVerdict::kLate, 0};
  return {SetpointVerdict::kAccepted, s.delay_cycles};
}

uint16_t controller_statusword(const ControllerStatus& s) {
  cia402::DriveInputs in;
  in.voltage_present = s.voltage;
  in.warning = s.warning;
  in.target_reached = s.target_reached;
  in.internal_limit = s.internal_limit;
  uint16_t w = cia402::make_statusword(s.state, in);
  if (s.bit12) w = static_cast<uint16_t>(w | cia402::sw::kSetpointAcknowledge);
  if (s.following_error) w = static_cast<uint16_t>(w | cia402::sw::kFollowingError);
  if (s.setpoint_refused) w = static_cast<uint16_t>(w | cia402::sw::kSetpointRefused);
  if (s.link_stop) w = static_cast<uint16_t>(w | cia402::sw::kLinkStop);
  return w;
}

}  // namespace dservo::protocol::system
