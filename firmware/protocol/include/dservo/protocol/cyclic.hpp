// The cyclic and event-driven process data of one joint: fixed PDO mappings, E2E protected.
// Byte-by-byte layouts are in README.md ("Frames"); dservo.dbc describes the same bits and a
// unit test decodes encoder output through the DBC so the two cannot drift apart.
//
//  TPDO1 0x180+n  drive -> controller, every SYNC, DLC 8      feedback
//  TPDO2 0x280+n  drive -> controller, on change, DLC 7       full statusword, mode, error code
//  RPDO1 0x200+n  controller -> drive, every cycle, DLC 6     controlword + setpoint
// TPDO1 and RPDO1 are bound to their SYNC cycle (the *_bound functions); TPDO2 counts +1 per frame.
#pragma once

#include <cstdint>

#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::protocol {

// --- Scaling (the contract of every raw field) ------------------------------------------------
// Position: 0x6064 position actual value, encoder counts, int32 (no scaling).
// Velocity: 1 LSB = 1/64 count per ms = 15.625 counts/s; int16 range +-32767 LSB =
//   +-511,984 counts/s (about 7,500 rpm for a 4096-count encoder; resolution 0.23 rpm there).
inline constexpr float kVelocityLsb_counts_s = 15.625f;
// Voltage setpoint (manufacturer mode -1, object 0x2010) and voltage limit 0x2011: int16 in
// units of the target voltage resolution 0x2012, in uV per LSB, 1..100000. The default 1000 uV
// (1 mV) gives +-32.767 V; a drive for higher voltages is configured with a coarser LSB (the
// textbook arm: k_v = 2 V s/rad at about 236 rad/s needs about +-600 V, e.g. 20000 uV = 20 mV
// for +-655.34 V). Both ends must use the same value: the controller writes 0x2012 by SDO at
// start-up, before it writes the limit 0x2011 (which is in the same unit).
inline constexpr float kVoltageLsb_V = 0.001f;  // the default LSB, 1 mV
inline constexpr uint32_t kVoltageLsbDefault_uV = 1000u;
inline constexpr uint32_t kVoltageLsbMin_uV = 1u;
inline constexpr uint32_t kVoltageLsbMax_uV = 100000u;
inline constexpr bool voltage_lsb_valid(uint32_t lsb_uV) {
  return lsb_uV >= kVoltageLsbMin_uV && lsb_uV <= kVoltageLsbMax_uV;
}
// Torque setpoint (cyclic synchronous torque, mode 10, object 0x6071): 1 LSB = 1 per mille of
// the motor rated torque 0x6076, int16 (CiA 402 unit).
inline constexpr float kTorqueLsb_rated = 0.001f;

// Outcome of converting a physical value to a raw field.
enum class ScaleStatus : uint8_t {
  kOk,
  kSaturated,   // out of the field's range: clamped to the nearest end, still usable
  kNotANumber,  // NaN input: value set to 0 and must not be sent
};
template <typename T>
struct Scaled {
  T raw;
  ScaleStatus status;
};

// Rounds to nearest, saturates to the int16 (int32) range, rejects NaN. +-inf saturates.
Scaled<int16_t> velocity_to_raw(float velocity_counts_s);
// An LSB outside 1..100000 uV gives {0, kNotANumber}: nothing that may be sent.
Scaled<int16_t> voltage_to_raw(float voltage_V, uint32_t lsb_uV = kVoltageLsbDefault_uV);
Scaled<int16_t> torque_to_raw(float torque_Nm, float rated_torque_Nm);  // rated > 0 else NaN
// Double precision: int32 counts need 32 bits of mantissa. Used by the drive emulation on the
// host; the firmware only ever reads positions as int32.
Scaled<int32_t> position_to_raw(double position_counts);
inline constexpr float velocity_from_raw(int16_t raw) {
  return kVelocityLsb_counts_s * raw;
}
// Volts of a raw setpoint at an LSB of lsb_uV; an LSB outside 1..100000 uV gives 0 V (a drive
// never applies a voltage it cannot scale).
inline constexpr float voltage_from_raw(int16_t raw, uint32_t lsb_uV = kVoltageLsbDefault_uV) {
  if (lsb_uV == kVoltageLsbDefault_uV) return kVoltageLsb_V * raw;  // the exact 1 mV path
  if (!voltage_lsb_valid(lsb_uV)) return 0.0f;
  return static_cast<float>(static_cast<double>(raw) * static_cast<double>(lsb_uV) * 1e-6);
}

// --- Feedback: TPDO1 -------------------------------------------------------------------------
// byte 0 CRC, byte 1 b0-3 alive counter, b4-6 CiA 402 state code, b7 warning/limit,
// bytes 2-5 position int32 (0x6064), bytes 6-7 velocity int16 (scaled 0x606C).
struct Feedback {
  int32_t position_counts = 0;
  int16_t velocity_raw = 0;  // x kVelocityLsb_counts_s
  cia402::State state = cia402::State::kNotReadyToSwitchOn;
  bool warning_or_limit = false;  // statusword bit 7 (warning) OR bit 11 (internal limit)
};
inline constexpr uint8_t kFeedbackLen = 8;

// --- Drive status: TPDO2 (event driven: sent when any field changes, and once after entering
// NMT Operational) ------------------------------------------------------------------------------
// byte 0 CRC, byte 1 b0-3 alive counter (b4-7 zero), bytes 2-3 statusword 0x6041,
// byte 4 modes of operation display 0x6061 (int8), bytes 5-6 error code 0x603F.
struct DriveStatus {
  uint16_t statusword = 0;
  int8_t mode_display = 0;
  uint16_t error_code = 0;
};
inline constexpr uint8_t kDriveStatusLen = 7;

// --- Command: RPDO1 ---------------------------------------------------------------------------
// byte 0 CRC, byte 1 b0-3 alive counter, b4-7 setpoint kind (the DBC multiplexer),
// bytes 2-3 controlword 0x6040, bytes 4-5 setpoint int16 (kind 0: 0x2010 mV; kind 1: 0x6071).
// The kind travels in the frame so a drive never reads a torque as a voltage: a drive whose
// mode of operation does not match the kind must reject the setpoint (see setpoint_matches_mode).
enum class SetpointKind : uint8_t {
  kVoltage = 0,  // manufacturer mode -1 "cyclic synchronous voltage", target 0x2010, 1 mV
  kTorque = 1,   // CiA 402 mode 10 "cyclic synchronous torque", target 0x6071, per mille
};
struct Command {
  uint16_t controlword = 0;
  SetpointKind kind = SetpointKind::kVoltage;
  int16_t setpoint_raw = 0;  // mV (kVoltage) or per mille of rated torque (kTorque)
};
inline constexpr uint8_t kCommandLen = 6;

// Modes of operation 0x6060 used by this profile.
inline constexpr int8_t kModeCyclicSyncVoltage = -1;  // manufacturer specific (negative)
inline constexpr int8_t kModeCyclicSyncTorque = 10;   // CiA 402 CST
inline constexpr bool setpoint_matches_mode(SetpointKind k, int8_t mode_of_operation) {
  return (k == SetpointKind::kVoltage && mode_of_operation == kModeCyclicSyncVoltage) ||
         (k == SetpointKind::kTorque && mode_of_operation == kModeCyclicSyncTorque);
}

// --- Encode / decode ----------------------------------------------------------------------------
enum class CodecStatus : uint8_t {
  kOk,
  kInvalidNodeId,  // node id outside 1..127
  kWrongId,        // frame id is not this node's COB-ID for the frame type
  kWrongLength,    // DLC differs from the fixed mapping
  kInvalidField,   // a field value the mapping does not define (e.g. setpoint kind 2..15)
  kE2E,            // the E2E check did not deliver (see the E2E status)
};

// Encoders: build the frame for node `node_id`, stamp counter and CRC from `sender`.
CodecStatus encode_feedback(uint8_t node_id, const Feedback& fb, E2ESender& sender, Frame& out);
CodecStatus encode_drive_status(uint8_t node_id, const DriveStatus& st, E2ESender& sender,
                                Frame& out);
CodecStatus encode_command(uint8_t node_id, const Command& cmd, E2ESender& sender, Frame& out);
// TPDO1 and RPDO1 as they go on the drive bus: bound to their SYNC cycle (e2e.hpp, "The cycle
// binding"): the alive counter is bound_counter(sync_counter), sync_counter the counter of the
// SYNC of the cycle the frame belongs to. sync_counter 0 (a SYNC without counter) binds nothing:
// kInvalidField, nothing written.
CodecStatus encode_feedback_bound(uint8_t node_id, const Feedback& fb, uint8_t sync_counter,
                                  Frame& out);
CodecStatus encode_command_bound(uint8_t node_id, const Command& cmd, uint8_t sync_counter,
                                 Frame& out);

// Unpack without E2E checking (tools, logs, tests): checks id, length and the fields' reserved
// values, which are refused (kInvalidField): TPDO1 velocity 0x8000, TPDO2 byte 1 bits 4..7,
// RPDO1 setpoint kind 2..15 and setpoint 0x8000. Every frame these accept round-trips: the
// encoder, given the decoded value and the frame's alive counter, writes the same bytes.
CodecStatus unpack_feedback(uint8_t node_id, const Frame& f, Feedback& out);
CodecStatus unpack_drive_status(uint8_t node_id, const Frame& f, DriveStatus& out);
CodecStatus unpack_command(uint8_t node_id, const Frame& f, Command& out);

// The checker configuration of a stream (Data ID from the COB-ID, fixed length).
E2ECheckerConfig feedback_checker_config(uint8_t node_id, uint8_t max_delta = 2);
E2ECheckerConfig drive_status_checker_config(uint8_t node_id, uint8_t max_delta = 14);
E2ECheckerConfig command_checker_config(uint8_t node_id, uint8_t max_delta = 2);

// Receive path: id check, E2E check, then unpack. `out` is written only when the result is
// kOk (which implies e2e_deliverable(e2e)); otherwise it is left untouched.
// A frame with a foreign id is not counted by the checker (it belongs to another stream).
struct ReceiveResult {
  CodecStatus status;
  E2EStatus e2e;  // kNoNewData when the frame was rejected before the E2E check (wrong id)
};
ReceiveResult receive_feedback(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, Feedback& out);
ReceiveResult receive_drive_status(uint8_t node_id, const E2ECheckerConfig& cfg,
                                   E2ECheckerState& st, const Frame& f, DriveStatus& out);
ReceiveResult receive_command(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                              const Frame& f, Command& out);
// The same with the bound check (e2e_check_bound) against the receiver's cycle, the one of SYNC
// counter `sync_counter`: the drive bus's TPDO1 (at the controller) and RPDO1 (at the drive).
ReceiveResult receive_feedback_bound(uint8_t node_id, const E2ECheckerConfig& cfg,
                                     E2ECheckerState& st, const Frame& f, uint8_t sync_counter,
                                     Feedback& out);
ReceiveResult receive_command_bound(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, uint8_t sync_counter,
                                    Command& out);

// Condensed status of TPDO1 from a full statusword (used by the drive when it encodes TPDO1).
bool warning_or_limit_from_statusword(uint16_t statusword);

}  // namespace dservo::protocol
