#include "dservo/protocol/cia402.hpp"

namespace dservo::protocol::cia402 {

Command decode_command(uint16_t controlword) {
  // CiA 402 command coding. With bit 7 clear the patterns partition the word by bits 1, 2, 0, 3
  // in that order: 0xxx xx0x Disable voltage, 0xxx x01x Quick stop, 0xxx x110 Shutdown,
  // 0xxx 0111 Switch on / Disable operation, 0xxx 1111 Enable operation.
  if ((controlword & cw::kFaultReset) != 0) return Command::kFaultReset;
  if ((controlword & cw::kEnableVoltage) == 0) return Command::kDisableVoltage;
  if ((controlword & cw::kQuickStop) == 0) return Command::kQuickStop;
  if ((controlword & cw::kSwitchOn) == 0) return Command::kShutdown;
  if ((controlword & cw::kEnableOperation) == 0) return Command::kSwitchOn;
  return Command::kEnableOperation;
}

StatusPattern status_pattern(State s) {
  // CiA 402 statusword table, bits 6..0 (bit 4 "voltage enabled" is free in every state).
  switch (s) {
    case State::kNotReadyToSwitchOn:
      return {0x004Fu, 0x0000u};  // x0xx 0000
    case State::kSwitchOnDisabled:
      return {0x004Fu, 0x0040u};  // x1xx 0000
    case State::kReadyToSwitchOn:
      return {0x006Fu, 0x0021u};  // x01x 0001
    case State::kSwitchedOn:
      return {0x006Fu, 0x0023u};  // x01x 0011
    case State::kOperationEnabled:
      return {0x006Fu, 0x0027u};  // x01x 0111
    case State::kQuickStopActive:
      return {0x006Fu, 0x0007u};  // x00x 0111
    case State::kFaultReactionActive:
      return {0x004Fu, 0x000Fu};  // x0xx 1111
    case State::kFault:
      return {0x004Fu, 0x0008u};  // x0xx 1000
  }
  return {0xFFFFu, 0xFFFFu};  // unreachable for a valid State
}

bool decode_statusword(uint16_t statusword, State& out) {
  for (uint8_t i = 0; i < kStateCount; ++i) {
    const State s = static_cast<State>(i);
    const StatusPattern p = status_pattern(s);
    if ((statusword & p.mask) == p.value) {
      out = s;
      return true;
    }
  }
  return false;
}

uint16_t controlword_toward_operation_enabled(State s, uint16_t previous_controlword) {
  switch (s) {
    case State::kNotReadyToSwitchOn:
      return cw::kCmdDisableVoltage;  // wait for transition 1
    case State::kSwitchOnDisabled:
      return cw::kCmdShutdown;  // transition 2
    case State::kReadyToSwitchOn:
      return cw::kCmdSwitchOn;  // transition 3
    case State::kSwitchedOn:
    case State::kOperationEnabled:
      return cw::kCmdEnableOperation;  // transition 4, then hold
    case State::kQuickStopActive:
      return cw::kCmdDisableVoltage;  // transition 12
    case State::kFaultReactionActive:
      return cw::kCmdDisableVoltage;  // wait for transition 14
    case State::kFault:
      // Transition 15 needs a 0 -> 1 edge of bit 7.
      return (previous_controlword & cw::kFaultReset) != 0 ? cw::kCmdDisableVoltage
                                                           : cw::kCmdFaultReset;
  }
  return cw::kCmdDisableVoltage;
}

uint16_t make_statusword(State s, const DriveInputs& in) {
  uint16_t w = status_pattern(s).value;
  if (s != State::kQuickStopActive) w = static_cast<uint16_t>(w | sw::kQuickStop);
  w = static_cast<uint16_t>(w | sw::kRemote);
  if (in.voltage_present) w = static_cast<uint16_t>(w | sw::kVoltageEnabled);
  if (in.warning) w = static_cast<uint16_t>(w | sw::kWarning);
  if (in.target_reached) w = static_cast<uint16_t>(w | sw::kTargetReached);
  if (in.internal_limit) w = static_cast<uint16_t>(w | sw::kInternalLimitActive);
  return w;
}

StepResult drive_step(const DriveConfig& config, DriveState& state, const DriveInputs& in) {
  const Command cmd = decode_command(in.controlword);
  const bool reset_edge = (in.controlword & cw::kFaultReset) != 0 &&
                          (state.previous_controlword & cw::kFaultReset) == 0;
  state.previous_controlword = in.controlword;

  State next = state.state;
  uint8_t transition = 0;
  auto go = [&](State to, uint8_t t) {
    next = to;
    transition = t;
  };

  if (in.fault_present && state.state != State::kFaultReactionActive &&
      state.state != State::kFault) {
    go(State::kFaultReactionActive, 13);  // from any state
  } else {
    switch (state.state) {
      case State::kNotReadyToSwitchOn:
        if (in.initialised) go(State::kSwitchOnDisabled, 1);
        break;
      case State::kSwitchOnDisabled:
        if (cmd == Command::kShutdown) go(State::kReadyToSwitchOn, 2);
        break;
      case State::kReadyToSwitchOn:
        if (cmd == Command::kSwitchOn)
          go(State::kSwitchedOn, 3);
        else if (cmd == Command::kEnableOperation)
          go(State::kOperationEnabled, 4);  // 3 + 4
        else if (cmd == Command::kDisableVoltage || cmd == Command::kQuickStop)
          go(State::kSwitchOnDisabled, 7);
        break;
      case State::kSwitchedOn:
        if (cmd == Command::kEnableOperation)
          go(State::kOperationEnabled, 4);
        else if (cmd == Command::kShutdown)
          go(State::kReadyToSwitchOn, 6);
        else if (cmd == Command::kDisableVoltage || cmd == Command::kQuickStop)
          go(State::kSwitchOnDisabled, 10);
        break;
      case State::kOperationEnabled:
        if (cmd == Command::kSwitchOn)
          go(State::kSwitchedOn, 5);  // Disable operation
        else if (cmd == Command::kShutdown)
          go(State::kReadyToSwitchOn, 8);
        else if (cmd == Command::kDisableVoltage)
          go(State::kSwitchOnDisabled, 9);
        else if (cmd == Command::kQuickStop)
          go(State::kQuickStopActive, 11);
        break;
      case State::kQuickStopActive: {
        const bool stays = quick_stop_stays_active(config.quick_stop_option_code);
        if (cmd == Command::kDisableVoltage)
          go(State::kSwitchOnDisabled, 12);
        else if (!stays && in.quick_stop_done)
          go(State::kSwitchOnDisabled, 12);
        else if (stays && cmd == Command::kEnableOperation)
          go(State::kOperationEnabled, 16);
        break;
      }
      case State::kFaultReactionActive:
        if (in.fault_reaction_done) go(State::kFault, 14);
        break;
      case State::kFault:
        // A reset while the fault is still present is consumed without effect (the master
        // has to toggle bit 7 again once the cause is gone).
        if (reset_edge && !in.fault_present) go(State::kSwitchOnDisabled, 15);
        break;
    }
  }
  state.state = next;
  return StepResult{next, transition, make_statusword(next, in)};
}

}  // namespace dservo::protocol::cia402
