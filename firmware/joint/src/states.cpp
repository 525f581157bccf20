#include "dservo/joint/states.hpp"

#include "dservo/protocol/emcy.hpp"

namespace dservo::joint {

namespace emcy = dservo::protocol::emcy;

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
    case Phase::kStopping:
      return "stopping";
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
    case FaultKind::kFollowingError:
      return "following_error";
    case FaultKind::kSaturation:
      return "saturation";
    case FaultKind::kFeedbackJump:
      return "feedback_jump";
    case FaultKind::kFeedbackFrozen:
      return "feedback_frozen";
    case FaultKind::kSyncLost:
      return "sync_lost";
    case FaultKind::kBusLost:
      return "bus_lost";
    case FaultKind::kFeedbackQuality:
      return "feedback_quality";
  }
  return "?";
}

const char* to_string(FaultReaction r) {
  return r == FaultReaction::kSs1 ? "ss1" : "sto";
}

const char* to_string(ReactionState s) {
  switch (s) {
    case ReactionState::kNone:
      return "none";
    case ReactionState::kRunning:
      return "running";
    case ReactionState::kSs1:
      return "ss1";
    case ReactionState::kSto:
      return "sto";
    case ReactionState::kHolding:
      return "holding";
  }
  return "?";
}

const char* to_string(StopOutcome o) {
  switch (o) {
    case StopOutcome::kInProgress:
      return "in_progress";
    case StopOutcome::kImmediate:
      return "immediate";
    case StopOutcome::kRest:
      return "rest";
    case StopOutcome::kEscalated:
      return "escalated";
    case StopOutcome::kTimeout:
      return "timeout";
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
    case FaultKind::kFollowingError:
      return emcy::code::kFollowingError;
    case FaultKind::kSaturation:
      return emcy::code::kContinuousOverCurrent;
    case FaultKind::kFeedbackJump:
    case FaultKind::kFeedbackFrozen:
      return emcy::code::kSensor;
    case FaultKind::kSyncLost:
    case FaultKind::kBusLost:
      return kEmcyCommunication;
    case FaultKind::kFeedbackQuality:
      return kEmcyFeedbackQuality;
    case FaultKind::kDriveFault:
    case FaultKind::kDriveLeftEnabled:
    case FaultKind::kSdoAbort:
    case FaultKind::kEnableTimeout:
      return emcy::code::kDeviceSpecific;
  }
  return emcy::code::kGeneric;
}

}  // namespace dservo::joint
