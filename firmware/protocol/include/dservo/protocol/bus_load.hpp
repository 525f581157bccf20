// Bus-load arithmetic: worst-case frame lengths on classic CAN and CAN FD, the traffic of one
// 1 ms cycle for N joints, and the resulting load. Pure functions for tools and tests.
//
// Classic CAN (ISO 11898-1), data frame of n bytes, counted in bit times including the 3-bit
// intermission that separates it from the next frame:
//   base format (11-bit id):     8n + 47 + floor((34 + 8n - 1) / 4)
//   extended format (29-bit id): 8n + 67 + floor((54 + 8n - 1) / 4)
// (Davis, Burns, Bril, Lukkien, "Controller Area Network (CAN) schedulability analysis:
// refuted, revisited and revised", Real-Time Systems 35, 2007, eq. for C_m with g = 34 or 54.)
// The 34 (54) bits from SOF to the end of the CRC are subject to stuffing: one stuff bit per 4
// bits after the first in the worst case. The fixed part: SOF 1, id 11, RTR 1, IDE 1, r0 1,
// DLC 4, CRC 15, CRC delimiter 1, ACK 2, EOF 7 = 44 bits, plus intermission 3 = 47.
// n = 8 gives 135 bits; a SYNC with counter (n = 1) 65 bits, without (n = 0) 55 bits.
//
// CAN FD (ISO 11898-1:2015), base format with bit-rate switch (BRS), payload n rounded up to a
// valid FD length (0..8, 12, 16, 20, 24, 32, 48, 64):
//   arbitration phase (nominal rate): SOF, id 11, RRS, IDE, FDF, res, BRS = 17 bits, their
//     worst-case dynamic stuff bits floor((17 - 1) / 4) = 4, and CRC delimiter, ACK slot, ACK
//     delimiter, EOF 7, intermission 3 = 13 bits: 34 bits.
//   data phase (data rate): ESI, DLC 4 = 5 bits, data 8n, the remaining dynamic stuff bits of
//     the region SOF..data, floor((22 + 8n - 1) / 4) - 4, the stuff count 4 bits, the CRC (17
//     bits for n <= 16, 21 bits above), and the fixed stuff bits of the CRC field,
//     ceil((4 + crc_len) / 4) (one before the stuff count, then one every 4 bits).
//   The bit-rate switch points (sample point of BRS and of the CRC delimiter) are counted at
//   the slower nominal rate, which errs on the long side; the dynamic stuff bits are put in the
//   arbitration phase first for the same reason.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace dservo::protocol::bus {

enum class IdFormat : uint8_t { kBase11, kExtended29 };

// Worst-case bit times of a classic data frame with n (0..8, clamped) data bytes.
uint32_t classic_frame_bits(uint8_t n, IdFormat format = IdFormat::kBase11);

// The valid CAN FD payload length that holds n bytes (n > 64 clamps to 64).
uint8_t fd_payload_len(uint8_t n);

struct FdBits {
  uint32_t nominal_bits;  // at the arbitration bit rate
  uint32_t data_bits;     // at the data bit rate
};
FdBits fd_frame_bits(uint8_t n, IdFormat format = IdFormat::kBase11);

// Duration in nanoseconds, rounded up. Bit rates in bit/s, > 0 (0 gives UINT64_MAX).
uint64_t classic_frame_time_ns(uint8_t n, uint32_t bitrate_bps, IdFormat f = IdFormat::kBase11);
uint64_t fd_frame_time_ns(uint8_t n, uint32_t nominal_bps, uint32_t data_bps,
                          IdFormat f = IdFormat::kBase11);

// The steady traffic of one control cycle: one SYNC (with counter, 1 byte), and per joint one
// command (RPDO1) and one feedback (TPDO1). Event-driven frames (TPDO2 on a state change, EMCY,
// SDO) and heartbeats are not in it: see event_frame_margin.
struct CycleTraffic {
  uint8_t joints = 0;
  uint8_t sync_len = 1;
  uint8_t command_len = 6;   // kCommandLen
  uint8_t feedback_len = 8;  // kFeedbackLen
};

enum class BusKind : uint8_t { kClassic, kFd };
struct BusConfig {
  BusKind kind = BusKind::kClassic;
  uint32_t nominal_bps = 1'000'000;
  uint32_t data_bps = 1'000'000;  // used by kFd only
};

struct CycleLoad {
  uint32_t frames;          // frames per cycle
  uint32_t nominal_bits;    // bit times at the nominal rate (all of them on classic CAN)
  uint32_t data_bits;       // bit times at the data rate (CAN FD only)
  uint64_t busy_ns;         // bus time occupied per cycle, worst case
  uint32_t load_permyriad;  // busy_ns / cycle, in 1/10000 (100.00 % = 10000), saturating
  bool fits;                // busy_ns <= cycle
};
CycleLoad cycle_load(const CycleTraffic& t, const BusConfig& bus, uint32_t cycle_ns = 1'000'000);

// The largest number of joints whose cycle traffic fits in the cycle (0..255).
uint8_t max_joints(const CycleTraffic& per_joint_layout, const BusConfig& bus,
                   uint32_t cycle_ns = 1'000'000);

// Free bus time left in the cycle, expressed in worst-case 8-byte frames: room for TPDO2, EMCY,
// SDO and heartbeats (0 if the cycle is already over-full).
uint32_t event_frame_margin(const CycleTraffic& t, const BusConfig& bus,
                            uint32_t cycle_ns = 1'000'000);

// --- Scheduled traffic: periodic frames with phases, plus a per-cycle allowance -----------------
// The worst case per 1 ms cycle of a bus whose frames repeat with periods dividing 240 cycles
// (the SYNC counter overflow): the maximum over the 240 cycles of the frames due in each, plus
// the allowance frames every cycle may carry (event frames bounded by a protocol rule).
struct PeriodicFrame {
  uint8_t len = 8;       // data bytes
  uint8_t period = 1;    // cycles, divides 240
  uint8_t phase = 0;     // due in the cycles c with c mod period == phase (c = 0..239)
  uint8_t count = 1;     // frames each time
  bool shiftable = false;  // the phase is relative to a free start (a stream): every shift of
                           // the shiftable frames is tried, the worst one counted
};
inline constexpr std::size_t kMaxScheduleFrames = 48;
struct Schedule {
  std::array<PeriodicFrame, kMaxScheduleFrames> frames{};
  uint8_t count = 0;
  std::array<uint8_t, 16> allowance{};  // lengths of the frames every cycle may add
  uint8_t allowance_count = 0;
  bool add(const PeriodicFrame& f);   // false when full or the period does not divide 240
  bool add_allowance(uint8_t len);
};
struct ScheduleLoad {
  uint32_t frames = 0;        // in the worst cycle
  uint32_t nominal_bits = 0;  // of the worst cycle
  uint32_t data_bits = 0;
  uint64_t busy_ns = 0;
  uint32_t load_permyriad = 0;  // busy / cycle in 1/10000, saturating
  bool fits = false;            // busy <= cycle
  bool within_85 = false;       // load <= 85.00 %
  uint8_t worst_cycle = 0;
};
ScheduleLoad schedule_load(const Schedule& s, const BusConfig& bus, uint32_t cycle_ns = 1'000'000);

// The protocol's own schedules (firmware/protocol/README.md, "Bus budget").
// System bus: per joint the two knot frames (RPDO3, RPDO4) every knot period P at the offsets of
// system::knot_frame_offset (shiftable: the stream's start is free), its own slot every S cycles
// at phase node id mod S with TPDO1 and one more 8-byte frame (the worst of EMCY, SDO response,
// heartbeat, TPDO2), and one 8-byte supervisor frame every cycle (RPDO1, RPDO2, SDO request, NMT
// or its heartbeat). `streaming` false: PP only (the knot slots then carry RPDO2 + RPDO1).
struct SystemBusPlan {
  uint8_t joints = 3;
  uint8_t knot_period = 2;  // P, cycles (0x60C2)
  uint8_t slot_period = 3;  // S, cycles (0x1800 sub 2)
};
Schedule system_bus_schedule(const SystemBusPlan& p);
// Drive bus: SYNC, and per joint RPDO1 (6 bytes) and TPDO1 (8 bytes) every cycle; event frames
// either under the slot rule (each joint's drive and controller send at most one event frame
// each, in the cycle c with c mod joints == joint - 1: worst 8 bytes each) or unslotted (in the
// same cycle every drive's TPDO2 and EMCY and both heartbeats of every joint).
struct DriveBusPlan {
  uint8_t joints = 3;
  bool slotted_events = true;
};
Schedule drive_bus_schedule(const DriveBusPlan& p);
// One bus carrying both (a system with one CAN port per joint board): the union.
Schedule shared_bus_schedule(const DriveBusPlan& d, const SystemBusPlan& s);

}  // namespace dservo::protocol::bus
