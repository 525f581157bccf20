// The joint's states as an operator sees them, the phases of its start-up, the faults it
// latches, and their names (telemetry, summary) and EMCY codes.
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
  kFault,       // latched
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
};
inline constexpr std::size_t kFaultKinds = 14;
const char* to_string(FaultKind k);
uint16_t emcy_code(FaultKind k);
// CiA 402 has no 0x8400 constant in firmware/protocol: "velocity speed controller" class.
inline constexpr uint16_t kEmcyVelocityController = 0x8400u;

// A fault to latch, with its detail for the EMCY manufacturer field (bytes 4..5): the drive's
// 0x603F error code, the refused SDO index, the last E2E status or the drive's state.
struct Verdict {
  FaultKind fault = FaultKind::kNone;
  uint16_t detail = 0;
  constexpr bool ok() const { return fault == FaultKind::kNone; }
};

}  // namespace dservo::joint
