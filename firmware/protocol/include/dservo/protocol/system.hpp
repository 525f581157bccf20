// The system bus: the supervisor (node 0x7F) commands the joint controllers (node 0x40 + j) at
// run time. Classic CAN 1 Mbit/s, 11-bit ids of the CiA 301 predefined connection set with
// the controller's node id n; every PDO E2E protected exactly as the drive PDOs (CRC-8 SAE
// J1850 over the Data ID 0xD000 | COB-ID and bytes 1..DLC-1, alive counter 0..14 in byte 1
// bits 0..3). The time base is the drive bus SYNC (its counter 1..0x1019): the joints and the
// supervisor see it there; the system bus carries no SYNC of its own. Byte-by-byte layouts:
// README.md ("System bus"); the mappings are those of controller_od (0x16xx, 0x1Axx).
//
//   RPDO1 0x200+n  supervisor -> joint  DLC 6  command: controlword, mode, start SYNC, id
//   RPDO2 0x300+n  supervisor -> joint  DLC 8  PP set-point: target, duration, id
//   RPDO3 0x400+n  supervisor -> joint  DLC 8  CSP knot, part A: q_d, torque offset, tag low
//   RPDO4 0x500+n  supervisor -> joint  DLC 8  CSP knot, part B: q'_d, q''_d, tag high
//   TPDO1 0x180+n  joint -> supervisor  DLC 8  status: statusword, mode, following error...
//   TPDO2 0x280+n  joint -> supervisor  DLC 8  position actual, error code, accepted id
//   EMCY 0x080+n, SDO 0x600+n / 0x580+n, heartbeat 0x700+n (joint), 0x77F (supervisor)
//
// Every receive function: id check -> E2E -> unpack -> range check; the output is written
// only when all pass (CodecStatus::kOk). Reserved bits must be zero.
#pragma once

#include <cstdint>

#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::protocol::system {

// --- Nodes and identifiers ---------------------------------------------------------------------
inline constexpr uint8_t kSupervisorNodeId = 0x7Fu;  // its heartbeat: 0x77F
inline constexpr uint32_t kCobCommand = 0x200u;      // RPDO1
inline constexpr uint32_t kCobSetpoint = 0x300u;     // RPDO2
inline constexpr uint32_t kCobKnotPosition = 0x400u;  // RPDO3
inline constexpr uint32_t kCobKnotVelocity = 0x500u;  // RPDO4
inline constexpr uint32_t kCobStatus = 0x180u;        // TPDO1
inline constexpr uint32_t kCobPosition = 0x280u;      // TPDO2
inline constexpr uint32_t system_cob_id(uint32_t base, uint8_t node_id) {
  return is_valid_node_id(node_id) ? base + node_id : 0u;
}
inline constexpr uint8_t kCommandLen = 6;
inline constexpr uint8_t kSetpointLen = 8;
inline constexpr uint8_t kKnotLen = 8;
inline constexpr uint8_t kStatusLen = 8;
inline constexpr uint8_t kPositionLen = 8;

// --- Scaling (controller_od units) --------------------------------------------------------------
// Position 1e-7 rad (int32, symmetric +-2147483647 = +-214.7 rad), velocity 1e-6 rad/s (int32,
// +-2147 rad/s), acceleration 1e-3 rad/s^2 (int16, +-32.767 rad/s^2), following error 1e-6 rad
// (int16, +-32.767 mrad, saturating), torque offset: int16 in LSB of 0x2104 (uN m, default
// 10000: +-327.67 N m). Round to nearest, saturate, NaN -> kNotANumber (never sent).
Scaled<int32_t> position_to_raw(double position_rad);
Scaled<int32_t> velocity_to_raw(double velocity_rad_s);
Scaled<int16_t> acceleration_to_raw(double acceleration_rad_s2);
Scaled<int16_t> following_error_to_raw(double error_rad);
Scaled<int16_t> torque_offset_to_raw(double torque_Nm, uint32_t lsb_uNm);  // bad LSB: NaN
double position_from_raw(int32_t raw);
double velocity_from_raw(int32_t raw);
double acceleration_from_raw(int16_t raw);
double following_error_from_raw(int16_t raw);
double torque_offset_from_raw(int16_t raw, uint32_t lsb_uNm);  // bad LSB: 0
inline constexpr bool torque_lsb_valid(uint32_t lsb_uNm) {
  return lsb_uNm >= 1u && lsb_uNm <= 1000000u;
}

// --- Frames -------------------------------------------------------------------------------------
// RPDO1: byte 1 b4-7 set-point id to take with the new-set-point edge; bytes 2-3 controlword
// 0x6040; byte 4 modes of operation 0x6060 (0, 1 or 8); byte 5 move start SYNC counter 0x2101
// (0 = the SYNC that takes it over, else 1..0x1019).
struct Command {
  uint16_t controlword = 0;
  int8_t mode = 0;
  uint8_t start_sync = 0;
  uint8_t setpoint_id = 0;  // 0..15
};
// RPDO2: byte 1 b4-7 set-point id; bytes 2-5 target position 0x607A; bytes 6-7 move duration
// 0x2100 (ms; used by the quintic profile).
struct Setpoint {
  uint8_t setpoint_id = 0;
  int32_t target_position = 0;
  uint16_t duration_ms = 0;
};
// RPDO3: byte 1 b4-7 knot tag bits 0..3; bytes 2-5 position 0x607A; bytes 6-7 torque offset
// 0x60B2.
struct KnotPosition {
  uint8_t tag_low = 0;
  int32_t position = 0;
  int16_t torque_offset = 0;
};
// RPDO4: byte 1 b4-7 knot tag bits 4..7; bytes 2-5 velocity offset 0x60B1; bytes 6-7
// acceleration offset 0x2102.
struct KnotVelocity {
  uint8_t tag_high = 0;
  int32_t velocity = 0;
  int16_t acceleration = 0;
};
// TPDO1: byte 1 b4-7 stream gap counter 0x2106 (saturating at 15); bytes 2-3 statusword
// 0x6041; byte 4 mode display 0x6061; bytes 5-6 following error 0x2105 (1 urad); byte 7 error
// register 0x1001 (bit 6 reserved, 0).
struct Status {
  uint8_t gap_counter = 0;
  uint16_t statusword = 0;
  int8_t mode_display = 0;
  int16_t following_error = 0;
  uint8_t error_register = 0;
};
// TPDO2: byte 1 b4-7 accepted set-point id 0x2107 sub 3; bytes 2-5 position actual 0x6064;
// bytes 6-7 error code 0x603F.
struct PositionReport {
  uint8_t accepted_setpoint_id = 0;
  int32_t position_actual = 0;
  uint16_t error_code = 0;
};

// Encoders: the frame of node `node_id` with counter and CRC from `sender`. Out-of-range
// fields are refused (kInvalidField), never wrapped: a nibble above 15, mode not 0/1/8, a start
// SYNC above 240, a symmetric-range value at its negative extreme, reserved bit 6 of the error
// register. (Scaling saturates before a raw value is formed.)
CodecStatus encode_command(uint8_t node_id, const Command& c, E2ESender& s, Frame& out);
CodecStatus encode_setpoint(uint8_t node_id, const Setpoint& p, E2ESender& s, Frame& out);
CodecStatus encode_knot_position(uint8_t node_id, const KnotPosition& k, E2ESender& s, Frame& out);
CodecStatus encode_knot_velocity(uint8_t node_id, const KnotVelocity& k, E2ESender& s, Frame& out);
CodecStatus encode_status(uint8_t node_id, const Status& st, E2ESender& s, Frame& out);
CodecStatus encode_position(uint8_t node_id, const PositionReport& r, E2ESender& s, Frame& out);

// Unpack without E2E (tools, logs, tests): id, length and range checks only.
CodecStatus unpack_command(uint8_t node_id, const Frame& f, Command& out);
CodecStatus unpack_setpoint(uint8_t node_id, const Frame& f, Setpoint& out);
CodecStatus unpack_knot_position(uint8_t node_id, const Frame& f, KnotPosition& out);
CodecStatus unpack_knot_velocity(uint8_t node_id, const Frame& f, KnotVelocity& out);
CodecStatus unpack_status(uint8_t node_id, const Frame& f, Status& out);
CodecStatus unpack_position(uint8_t node_id, const Frame& f, PositionReport& out);

// Checker configurations. max_delta: 14 for the event-driven streams (command, set-point,
// position report) and for the knots (a gap is counted by the stream, not rejected here); 2
// for the status, which is sent in every own slot.
E2ECheckerConfig command_checker_config(uint8_t node_id);
E2ECheckerConfig setpoint_checker_config(uint8_t node_id);
E2ECheckerConfig knot_position_checker_config(uint8_t node_id);
E2ECheckerConfig knot_velocity_checker_config(uint8_t node_id);
E2ECheckerConfig status_checker_config(uint8_t node_id, uint8_t max_delta = 2);
E2ECheckerConfig position_checker_config(uint8_t node_id);

ReceiveResult receive_command(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                              const Frame& f, Command& out);
ReceiveResult receive_setpoint(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, Setpoint& out);
ReceiveResult receive_knot_position(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, KnotPosition& out);
ReceiveResult receive_knot_velocity(uint8_t node_id, const E2ECheckerConfig& cfg,
                                    E2ECheckerState& st, const Frame& f, KnotVelocity& out);
ReceiveResult receive_status(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                             const Frame& f, Status& out);
ReceiveResult receive_position(uint8_t node_id, const E2ECheckerConfig& cfg, E2ECheckerState& st,
                               const Frame& f, PositionReport& out);

// NMT Start resynchronises both ends: the sender restarts at counter 0 and the receiver
// expects 0 next, so the first frame after a start is delivered (not the "initial" frame that a
// fresh checker drops). Both the supervisor (when it sends NMT Start to node n) and the joint
// (when it enters Operational) apply these to every system-bus PDO stream of that node.
inline constexpr void e2e_restart(E2ESender& s) {
  s.counter = 0;
}
inline constexpr void e2e_expect_counter_zero(E2ECheckerState& st) {
  st.synced = true;
  st.last_counter = kAliveCounterModulo - 1u;
  st.consecutive_no_data = 0;
}

// --- The SYNC time base -------------------------------------------------------------------------
// SYNC counters run 1..O (O = 0x1019, 2..240). The cycle number of moves and streams is the
// SYNC counter, wrap included.
// Cycles from counter `from` forward to counter `to` (0..O-1). Counters outside 1..O give O.
uint8_t sync_forward(uint8_t from, uint8_t to, uint8_t overflow);
// The counter n cycles after c.
uint8_t sync_add(uint8_t c, uint32_t n, uint8_t overflow);

// Start rule of a move or a coordinated start (RPDO1 byte 5): the command is taken over at the
// SYNC with counter `now` (the first SYNC after it arrived). Start counter 0: the move starts
// at `now`. Otherwise the move starts d = sync_forward(now, start) cycles later if
// d < O / 2 (within the horizon: up to 119 cycles ahead for O = 240); d >= O / 2 means the
// start counter already passed (the command is late) and the set-point is refused, so no joint
// of a coordinated move ever starts a cycle late or a whole SYNC period late.
enum class StartDecision : uint8_t { kAccepted, kLate, kInvalid };
struct StartResult {
  StartDecision decision;
  uint8_t delay_cycles;  // cycles from `now` to the start when accepted
};
StartResult start_rule(uint8_t now, uint8_t start, uint8_t overflow);

// --- Bus slots ----------------------------------------------------------------------------------
// A joint sends on the system bus only in its own slot: the cycles whose SYNC counter c
// satisfies (c - s) mod S = 0 with S the slot period (0x1800 sub 2) and s the SYNC start value
// (0x1800 sub 6, default the node id), S dividing O. In an own slot it sends TPDO1, then at
// most one more frame: the first pending of EMCY, SDO response, heartbeat; else TPDO2.
bool own_slot(uint8_t sync_counter, uint8_t slot_period, uint8_t start_value);
enum class SlotFrame : uint8_t { kNone, kEmcy, kSdoResponse, kHeartbeat, kPositionReport };
struct SlotPending {
  bool emcy = false;
  bool sdo_response = false;
  bool heartbeat = false;
};
// The second frame of an own slot (TPDO1 is always the first).
SlotFrame second_slot_frame(const SlotPending& pending);

// The supervisor's knot frames: joint of rank k (0..N-1 in the supervisor's list) sends part A
// (f = 2k) and part B (f = 2k + 1) of the knot with tag t in cycle t - 2P + floor(f P / (2N))
// (mod O): spread evenly over one interpolation period, each knot complete at least one cycle
// before the SYNC t - P at which the segment toward it begins. Besides the knot frames the
// supervisor sends at most one frame per cycle (RPDO1, RPDO2, SDO request, NMT or heartbeat).
uint8_t knot_frame_offset(uint8_t rank, bool part_b, uint8_t joints, uint8_t period);
uint8_t knot_send_counter(uint8_t tag, uint8_t rank, bool part_b, uint8_t joints, uint8_t period,
                          uint8_t overflow);

}  // namespace dservo::protocol::system
