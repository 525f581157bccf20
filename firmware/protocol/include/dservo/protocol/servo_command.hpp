// The joint controller's reading of the supervisor's RPDO1 and its statusword: the CiA 402
// controlword edges (fault reset, new set-point, halt), the profile position set-point rule
// (which set-point is taken, when it starts), and the statusword with the mode bits. The
// state machine itself is cia402::drive_step (the joint controller is the CiA 402 device of
// the supervisor); README.md ("Joint controller state machine") states what each command does
// in PP and CSP.
#pragma once

#include <cstdint>

#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/system.hpp"

namespace dservo::protocol::system {

struct CommandTracker {
  uint16_t previous = 0;
};
struct CommandEvents {
  cia402::Command state_command = cia402::Command::kDisableVoltage;
  bool new_setpoint = false;        // bit 4 rose
  bool change_immediately = false;  // bit 5
  bool relative = false;            // bit 6
  bool halt = false;                // bit 8 (level)
  bool halt_released = false;       // bit 8 fell
  bool fault_reset = false;         // bit 7 rose
};
// One RPDO1 controlword taken over at a SYNC (call once per SYNC with the word in force).
CommandEvents track_command(CommandTracker& t, uint16_t controlword);

enum class SetpointVerdict : uint8_t {
  kAccepted,
  kNoData,      // no RPDO2 received since the last accepted set-point
  kIdMismatch,  // RPDO1's set-point id differs from the RPDO2 data's: stale or crossed frames
  kLate,        // the start SYNC counter already passed (start_rule)
  kBadStart,    // start counter above 0x1019
  kRelative,    // bit 6 set: relative targets are not supported
  kBusy,        // bit 5 clear while a move is in progress (no set-point buffer)
  kNotEnabled,  // not in Operation enabled, or mode display not PP
};
struct SetpointDecision {
  SetpointVerdict verdict;
  uint8_t delay_cycles;  // from `now` to the start, when accepted
};
// The PP rule at the SYNC `now` on a new-set-point edge: the RPDO2 data with the id RPDO1
// names, started at RPDO1's start counter (start_rule), replacing a move in progress only with
// bit 5 set (planned from the current desired state: no step).
SetpointDecision decide_setpoint(const CommandEvents& ev, const Command& cmd, bool have_data,
                                 const Setpoint& data, bool enabled_in_pp, bool move_active,
                                 uint8_t now, uint8_t overflow);
// PP handshake: bit 12 is set when a set-point is taken and stays set while bit 4 is held;
// it clears when the supervisor clears bit 4.
inline constexpr bool pp_acknowledge(bool ack_before, bool accepted_now, uint16_t controlword) {
  return (ack_before || accepted_now) && (controlword & cia402::cw::kNewSetpoint) != 0;
}

struct ControllerStatus {
  cia402::State state = cia402::State::kSwitchOnDisabled;
  bool voltage = true;        // bit 4: the drive's power stage is supplied
  bool warning = false;       // bit 7
  bool target_reached = false;  // bit 10
  bool internal_limit = false;  // bit 11: a software limit clipped a target, the voltage saturated
  bool bit12 = false;           // PP: set-point acknowledge; CSP: following the stream
  bool following_error = false;  // bit 13
  bool setpoint_refused = false;  // bit 14
  bool link_stop = false;         // bit 15
};
uint16_t controller_statusword(const ControllerStatus& s);

}  // namespace dservo::protocol::system
