// The joint's states as an operator sees them, the phases of its start-up, the faults it
// latches, their names (telemetry, summary), EMCY codes and fault reactions, and the state of
// the reaction (running, controlled stop, torque off, holding).
#pragma once

#include <cstddef>
#include <cstdint>

namespace dservo::joint {

// The node as an operator sees it.
enum class NodeView : uint8_t { kBoot, kPreOperational, kOperational, kEnabled, kStopped, kFault };
const char* to_string(NodeView v);

enum class Phase : uint8_t {
  kIdle,        // NMT state is not Operational: no start-up, no PDOs
  kWaitDrive,   // waiting for the drive's boot-up or heartbeat
  kConfigure,   // expedited SDO writes to the drive
  kStartDrive,  // NMT Start sent, waiting for valid feedback
  kEnabling,    // CiA 402: shutdown -> switch on -> enable operation
  kRunning,     // the loop is closed
  kStopping,    // SS1: the loop closed along the stop ramp, then torque off (stop_ramp.hpp)
  kFault,       // latched; torque off (disable voltage, or disable operation after an SS1)
  kShutdown,    // the application is stopping: drive disabled
};
const char* to_string(Phase p);

enum class FaultKind : uint8_t {
  kNone = 0,
  kFeedbackMissing,   // no feedback frame for N cycles           EMCY 0x8250 (RPDO timeout)
  kFeedbackInvalid,   // feedback failed E2E for N cycles          EMCY 0x8200 (protocol error)
  kDriveHeartbeat,    // drive boot-up / heartbeat timed out       EMCY 0x8130
  kDriveFault,        // the drive reports Fault (reaction)        EMCY 0xFF00 (+ drive's 0x603F)
  kDriveLeftEnabled,  // drive left Operation enabled by itself    EMCY 0xFF00
  kDriveReset,        // the drive sent a boot-up while in use     EMCY 0x8130
  kPositionLimit,     // measured q outside [min, max]             EMCY 0x8612 (reference limit)
  kVelocityLimit,     // measured |q'| above the limit             EMCY 0x8400 (velocity controller)
  kSdoAbort,          // the drive refused a configuration write   EMCY 0xFF00 (+ index)
  kSdoTimeout,        // no SDO answer                             EMCY 0x8130
  kStartTimeout,      // no feedback after NMT Start               EMCY 0x8250
  kEnableTimeout,     // CiA 402 sequence did not finish           EMCY 0xFF00
  kControlInvalid,    // the control core rejected its input       EMCY 0x6100 (internal software)
  // Supervision of the closed loop (motion_supervisor.hpp) and of the bus (the runners):
  kFollowingError,  // |q_d - q| beyond the window for the time     EMCY 0x8611 (following error)
  kSaturation,      // command at its limit for the time             EMCY 0x2310 (continuous over current)
  kFeedbackJump,    // position step the joint cannot make           EMCY 0x7300 (sensor)
  kFeedbackFrozen,  // position stuck while it must move             EMCY 0x7300 (sensor)
  kSyncLost,        // no SYNC for N periods of the wall clock       EMCY 0x8100 (communication)
  kBusLost,         // the CAN bus went away (hal: disconnected)     EMCY 0x8100 (communication)
  kFeedbackQuality,  // > K cycles without valid feedback in the last N  EMCY 0xFF01 (device specific)
};
inline constexpr std::size_t kFaultKinds = 21;
const char* to_string(FaultKind k);
uint16_t emcy_code(FaultKind k);
// CiA 402 has no 0x8400 constant in firmware/protocol: "velocity speed controller" class.
inline constexpr uint16_t kEmcyVelocityController = 0x8400u;
// CiA 301 0x8100 "communication" (generic): the SYNC producer or the bus is gone.
inline constexpr uint16_t kEmcyCommunication = 0x8100u;
// CiA 301 0xFFxx "device specific": feedback too often missing or invalid over a window (no
// standard code says "intermittent feedback"; 0xFF00 is the drive's own faults here).
inline constexpr uint16_t kEmcyFeedbackQuality = 0xFF01u;

// What the joint does when a fault latches (IEC 61800-5-2 stop functions):
//   kSs1  controlled stop: the loop stays closed on a stop ramp from the measured state to
//         rest, then brake and torque off (controlword disable operation); needs valid feedback
//   kSto  torque off at once: controlword disable voltage in the same cycle, the drive opens
//         its power stage and engages its brake
enum class FaultReaction : uint8_t { kSs1, kSto };
const char* to_string(FaultReaction r);
// Only where the loop still has valid feedback (a limit, the following error, saturation, and
// feedback that comes in most cycles but too rarely in none) may the joint ramp to rest; every
// other kind is torque off at once.
constexpr bool ss1_allowed(FaultKind k) {
  return k == FaultKind::kFollowingError || k == FaultKind::kSaturation ||
         k == FaultKind::kPositionLimit || k == FaultKind::kVelocityLimit ||
         k == FaultKind::kFeedbackQuality;
}
// The default reaction of each kind: ss1 wherever it is allowed, sto elsewhere.
constexpr FaultReaction default_reaction(FaultKind k) {
  return ss1_allowed(k) ? FaultReaction::kSs1 : FaultReaction::kSto;
}

// The state of the reaction, cycle by cycle (telemetry column `reaction`).
enum class ReactionState : uint8_t {
  kNone,     // the loop is not closed and nothing is stopping (start-up, NMT stopped, shutdown)
  kRunning,  // the loop follows the configured trajectory
  kSs1,      // controlled stop in progress
  kSto,      // torque off (after a fault, at the end of an SS1, or on escalation)
  kHolding,  // the loop holds where it was closed (after a fault reset, an NMT reset or start)
};
const char* to_string(ReactionState s);

// How a controlled stop ended.
enum class StopOutcome : uint8_t {
  kInProgress,
  kImmediate,  // an STO reaction: torque off in the cycle of the fault
  kRest,       // at rest: brake and torque off (disable operation)
  kEscalated,  // the joint did not follow the ramp, or a fault without valid feedback: STO
  kTimeout,    // not at rest within the stop timeout: STO
};
const char* to_string(StopOutcome o);

// A fault to latch, with its detail for the EMCY manufacturer field (bytes 4..5): the drive's
// 0x603F error code, the refused SDO index, the last E2E status or the drive's state.
struct Verdict {
  FaultKind fault = FaultKind::kNone;
  uint16_t detail = 0;
  constexpr bool ok() const { return fault == FaultKind::kNone; }
};

}  // namespace dservo::joint
