// The CiA 402 drive state machine ("power drive system" FSA, CiA 402-2 / IEC 61800-7-201):
// controlword 0x6040 in, statusword 0x6041 out. Drive side (the emulated amplifier runs it) and
// master side helpers (the joint controller uses them).
#pragma once

#include <cstdint>

namespace dservo::protocol::cia402 {

// The eight states of the standard. The numeric values are this project's 3-bit state code,
// carried in the cyclic feedback frame (TPDO1 byte 1 bits 4..6); they are not defined by CiA 402.
enum class State : uint8_t {
  kNotReadyToSwitchOn = 0,
  kSwitchOnDisabled = 1,
  kReadyToSwitchOn = 2,
  kSwitchedOn = 3,
  kOperationEnabled = 4,
  kQuickStopActive = 5,
  kFaultReactionActive = 6,
  kFault = 7,
};
inline constexpr uint8_t kStateCount = 8;

// Controlword 0x6040 bits (CiA 402).
namespace cw {
inline constexpr uint16_t kSwitchOn = 1u << 0;
inline constexpr uint16_t kEnableVoltage = 1u << 1;
inline constexpr uint16_t kQuickStop = 1u << 2;  // active LOW: 0 requests a quick stop
inline constexpr uint16_t kEnableOperation = 1u << 3;
inline constexpr uint16_t kFaultReset = 1u << 7;  // acts on its rising edge
inline constexpr uint16_t kHalt = 1u << 8;
// Operation mode specific bits (profile position): 4 new set-point (rising edge), 5 change set
// immediately, 6 relative (this project supports absolute targets only: 1 is refused).
inline constexpr uint16_t kNewSetpoint = 1u << 4;
inline constexpr uint16_t kChangeSetImmediately = 1u << 5;
inline constexpr uint16_t kRelative = 1u << 6;
// The command patterns of the standard, the values a master sends (other bits 0).
inline constexpr uint16_t kCmdShutdown = 0x0006u;          // 0xxx x110
inline constexpr uint16_t kCmdSwitchOn = 0x0007u;          // 0xxx 0111
inline constexpr uint16_t kCmdDisableVoltage = 0x0000u;    // 0xxx xx0x
inline constexpr uint16_t kCmdQuickStop = 0x0002u;         // 0xxx x01x
inline constexpr uint16_t kCmdDisableOperation = 0x0007u;  // 0xxx 0111 (same as Switch on)
inline constexpr uint16_t kCmdEnableOperation = 0x000Fu;   // 0xxx 1111
inline constexpr uint16_t kCmdFaultReset = 0x0080u;        // bit 7: 0 -> 1
}  // namespace cw

// Statusword 0x6041 bits (CiA 402).
namespace sw {
inline constexpr uint16_t kReadyToSwitchOn = 1u << 0;
inline constexpr uint16_t kSwitchedOn = 1u << 1;
inline constexpr uint16_t kOperationEnabled = 1u << 2;
inline constexpr uint16_t kFault = 1u << 3;
inline constexpr uint16_t kVoltageEnabled = 1u << 4;
inline constexpr uint16_t kQuickStop = 1u << 5;  // active LOW: 0 while a quick stop is active
inline constexpr uint16_t kSwitchOnDisabled = 1u << 6;
inline constexpr uint16_t kWarning = 1u << 7;
inline constexpr uint16_t kRemote = 1u << 9;
inline constexpr uint16_t kTargetReached = 1u << 10;
inline constexpr uint16_t kInternalLimitActive = 1u << 11;
// Operation mode specific: PP bit 12 set-point acknowledge, CSP bit 12 following the
// command value; bit 13 following error (PP and CSP).
inline constexpr uint16_t kSetpointAcknowledge = 1u << 12;
inline constexpr uint16_t kFollowingError = 1u << 13;
// Manufacturer specific (bits 14, 15), the joint controller's: 14 the last set-point or
// stream start was refused; 15 stopped by the link supervision (stream gap or supervisor
// heartbeat lost), holding until a new command.
inline constexpr uint16_t kSetpointRefused = 1u << 14;
inline constexpr uint16_t kLinkStop = 1u << 15;
}  // namespace sw

// A controlword decoded into the command of the standard's table. Precedence follows from the
// patterns being disjoint when bit 7 is 0; with bit 7 set the word is a fault reset request.
enum class Command : uint8_t {
  kShutdown,
  kSwitchOn,         // 0111: Switch on (from Ready) or Disable operation (from Operation enabled)
  kEnableOperation,  // 1111: Enable operation; from Ready it is "Switch on + Enable operation"
  kDisableVoltage,
  kQuickStop,
  kFaultReset,  // bit 7 set (the transition needs the rising edge, see DriveState)
};
Command decode_command(uint16_t controlword);

// Statusword pattern per state (CiA 402 table): (statusword & mask) == value.
struct StatusPattern {
  uint16_t mask;
  uint16_t value;
};
StatusPattern status_pattern(State s);

// Master side: the state a statusword reports; false if it matches no pattern of the table.
bool decode_statusword(uint16_t statusword, State& out);

// Master side: the controlword that moves a drive in state `s` one step toward Operation
// enabled. A fault reset needs a rising edge of bit 7, so in Fault the helper alternates:
// if the previous controlword had bit 7 set it returns 0 (Disable voltage), else 0x0080.
// Quick stop active is left through Disable voltage (transition 12), not resumed: the master
// re-enables deliberately. Not ready to switch on and Fault reaction active are waited out (0).
uint16_t controlword_toward_operation_enabled(State s, uint16_t previous_controlword);

// Quick stop option code 0x605A (CiA 402): 0..4 end the quick stop in Switch on disabled
// (transition 12); 5..8 stay in Quick stop active, from where Enable operation resumes
// (transition 16).
inline constexpr bool quick_stop_stays_active(int16_t option_code) {
  return option_code >= 5 && option_code <= 8;
}

// --- Drive side: Config, State, apply -------------------------------------------------------
struct DriveConfig {
  int16_t quick_stop_option_code = 2;  // 0x605A; default: quick stop ramp, then disabled
};

// Inputs of one step, sampled by the drive in the cycle.
struct DriveInputs {
  uint16_t controlword = 0;          // 0x6040 as last received
  bool initialised = true;           // self-test done: leaves Not ready to switch on (trans. 1)
  bool fault_present = false;        // an internal fault is active (level): transition 13
  bool fault_reaction_done = false;  // the fault reaction (braking, power off) finished: 14
  bool quick_stop_done = false;      // the quick stop ramp reached standstill: 12 (option 0..4)
  bool voltage_present = false;      // DC link powered: statusword bit 4
  bool warning = false;              // statusword bit 7
  bool target_reached = false;       // statusword bit 10
  bool internal_limit = false;       // statusword bit 11 (e.g. voltage or current clamped)
};

struct DriveState {
  State state = State::kNotReadyToSwitchOn;  // after transition 0 (power on)
  uint16_t previous_controlword = 0;         // for the fault reset edge
};

// Result of one step: the transition number of the standard taken (0 = none this step; the
// power-on transition 0 is implied by DriveState's default), and the statusword to publish.
struct StepResult {
  State state;
  uint8_t transition;  // 1..16, or 0 if the state did not change
  uint16_t statusword;
};

// One step of the state machine. At most one transition per step, except the standard's
// combined "Switch on + Enable operation" (3 then 4) from Ready to switch on, reported as 4.
StepResult drive_step(const DriveConfig& config, DriveState& state, const DriveInputs& in);

// The statusword a drive in state `s` publishes: the state's pattern plus the status flags.
// Bit 5 (quick stop, active low) is 1 in every state but Quick stop active; bit 9 (remote) is
// always 1 (the controlword is processed); bit 4 (voltage enabled) follows voltage_present: the
// table leaves it free in every state.
uint16_t make_statusword(State s, const DriveInputs& in);

// Whether the power stage may produce torque (only Operation enabled and Quick stop active,
// where the quick stop ramp is driven) -- the drive emulation gates its output with this.
inline constexpr bool power_stage_enabled(State s) {
  return s == State::kOperationEnabled || s == State::kQuickStopActive;
}

}  // namespace dservo::protocol::cia402
