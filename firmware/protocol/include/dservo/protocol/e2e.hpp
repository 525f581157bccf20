// End-to-end protection of the cyclic frames, in the manner of AUTOSAR E2E profile 1:
// a CRC-8 SAE J1850 over a 16-bit Data ID and the payload, plus a 4-bit alive counter 0..14.
//
// Layout inside every protected frame (the same for TPDO1, TPDO2 and RPDO1):
//   byte 0       CRC-8 SAE J1850 (see crc8_sae_j1850)
//   byte 1 b0-3  alive counter 0..14 (15 is never sent; a received 15 is a sequence error)
//   byte 1 b4-7  frame-specific (state, multiplexer) and covered by the CRC
//   bytes 2..len-1  payload, covered by the CRC
//
// Two ways of filling the alive counter. A free stream (TPDO2, the system bus) counts +1 per
// frame sent (E2ESender, e2e_check). The two cyclic frames of the drive bus, TPDO1 and RPDO1,
// are bound to their SYNC cycle instead (e2e_protect_counter, e2e_check_bound): the counter of a
// frame of cycle k is a_k = s_k mod 15, s_k the counter of SYNC k, so a receiver can tell a frame
// of this cycle from a repeated or a late one by the counter alone.
// CRC input, in this order: Data ID low byte, Data ID high byte, frame bytes 1..len-1. One
// continuous CRC computation (init 0xFF, final XOR 0xFF). The Data ID is derived from the CAN id
// (e2e_data_id), and the Data ID is never transmitted: a frame whose payload was meant for
// another id (another node, another PDO) fails the CRC at the receiver. The frame length (DLC)
// is checked exactly.
//
// What differs from AUTOSAR profile 1 and why: the Data ID enters the CRC as both bytes (the
// profile's "BOTH" mode), the counter sits in the low nibble of byte 1 (profile 1's default
// counter offset of 8 bits), and the first frame after (re)initialisation is reported as
// kInitial and not delivered: a 1 ms loop loses one cycle at start-up and in exchange never acts
// on a frame it cannot order.
#pragma once

#include <cstddef>
#include <cstdint>

#include "dservo/protocol/frame.hpp"

namespace dservo::protocol {

// CRC-8 SAE J1850: polynomial 0x1D, init 0xFF, no reflection, final XOR 0xFF.
// Check value: crc8_sae_j1850("123456789") == 0x4B.
uint8_t crc8_sae_j1850(const uint8_t* data, std::size_t len);

// Continues a CRC over more bytes. `crc_register` is the raw register (before final XOR); start
// with kCrc8Init and finish with crc8_finish. Lets the CRC span the Data ID and the frame
// without copying into a buffer.
inline constexpr uint8_t kCrc8Init = 0xFFu;
inline constexpr uint8_t kCrc8XorOut = 0xFFu;
uint8_t crc8_update(uint8_t crc_register, const uint8_t* data, std::size_t len);
inline constexpr uint8_t crc8_finish(uint8_t crc_register) {
  return static_cast<uint8_t>(crc_register ^ kCrc8XorOut);
}

// Data ID of a protected frame: the 11-bit COB-ID with the project tag 0xD in the top nibble,
// so that a CRC of an unrelated system that happens to use the same CAN id does not match.
inline constexpr uint16_t kDataIdTag = 0xD000u;
inline constexpr uint16_t e2e_data_id(uint32_t can_id) {
  return static_cast<uint16_t>(kDataIdTag | (can_id & kMaxStandardId));
}

inline constexpr uint8_t kAliveCounterModulo = 15u;  // counter runs 0..14
inline constexpr uint8_t kAliveCounterMask = 0x0Fu;

// The CRC a frame must carry in byte 0, given its Data ID. Precondition: 2 <= frame.len <= 8.
uint8_t e2e_crc(uint16_t data_id, const Frame& frame);

// Sender side: holds the alive counter of one protected frame stream.
struct E2ESender {
  uint8_t counter = 0;  // the counter the next frame will carry, 0..14
};

// Writes the alive counter (low nibble of byte 1; the high nibble is kept) and the CRC into a
// frame whose id, len and payload are already set, then advances the sender's counter modulo 15.
// Returns false (frame untouched) if len < 2 or len > 8.
bool e2e_protect(E2ESender& sender, Frame& frame);

// Receiver side ---------------------------------------------------------------------------------
enum class E2EStatus : uint8_t {
  kOk,             // CRC good, counter = previous + 1: deliver
  kOkSomeLost,     // CRC good, counter = previous + 2..max_delta: deliver, frames were lost
  kInitial,        // CRC good, first frame since init or resync: not delivered, now synced
  kRepeated,       // CRC good, same counter as previous: a replay or a duplicate, not delivered
  kWrongSequence,  // CRC good, delta > max_delta (or counter 15): an old frame or a long gap
  kWrongCrc,       // CRC mismatch: corrupted, or a frame for another Data ID
  kWrongLength,    // DLC differs from the configured length
  kNoNewData,      // no frame arrived in the cycle (stale)
  kLate,           // bound streams: CRC good, the counter of an earlier cycle (a_{k-1}..a_{k-7})
};

// True only for the statuses whose payload may be acted on.
inline constexpr bool e2e_deliverable(E2EStatus s) {
  return s == E2EStatus::kOk || s == E2EStatus::kOkSomeLost;
}

struct E2ECheckerConfig {
  uint16_t data_id = 0;   // e2e_data_id(expected CAN id)
  uint8_t frame_len = 8;  // exact DLC expected, 2..8
  uint8_t max_delta = 2;  // 1..14: largest counter step still accepted (delta-1 frames lost)
};

// Counters of each outcome; saturate at UINT32_MAX, never wrap.
struct E2ECounters {
  uint32_t ok = 0;
  uint32_t ok_some_lost = 0;
  uint32_t lost_frames = 0;  // sum of (delta - 1) over kOkSomeLost frames
  uint32_t initial = 0;
  uint32_t repeated = 0;
  uint32_t wrong_sequence = 0;
  uint32_t wrong_crc = 0;
  uint32_t wrong_length = 0;
  uint32_t no_new_data = 0;
  uint32_t late = 0;  // bound streams only
};

struct E2ECheckerState {
  bool synced = false;               // a CRC-good frame has set last_counter
  uint8_t last_counter = 0;          // counter of the last CRC-good frame with counter <= 14
  uint32_t consecutive_no_data = 0;  // cycles in a row without a frame (saturating)
  E2ECounters counters{};
  E2EStatus last_status = E2EStatus::kNoNewData;
  // Bound streams (e2e_check_bound): the receiver's open cycle, by the counter of its SYNC.
  uint8_t open_sync_counter = 0;   // s_k of the open cycle; 0: none opened yet
  bool accepted_in_cycle = false;  // a frame of the open cycle has been delivered
};

// Checks one received frame. Reference-counter policy: every CRC-good frame with a counter in
// 0..14 becomes the new reference (so after a wrong sequence the stream resynchronises on the
// next consecutive frame), except a repeated one (same counter, nothing to update). The frame's
// `id` field is not trusted: only the configured Data ID enters the CRC.
E2EStatus e2e_check(const E2ECheckerConfig& config, E2ECheckerState& state, const Frame& frame);

// Records a cycle in which no frame of this stream arrived.
E2EStatus e2e_check_no_data(E2ECheckerState& state);

// --- The cycle binding of the cyclic frames (TPDO1, RPDO1)
// ----------------------------------------
//
// The rule: a frame that belongs to SYNC cycle k carries the alive counter a_k = s_k mod 15,
// where s_k (1..0x1019) is the counter of SYNC k. The SYNC counter overflow must be a multiple
// of 15 (15, 30, ..., 240), so that a_k runs on by +1 across the wrap of s (240 -> 1 gives
// 0 -> 1). A receiver judges a frame in the cycle in which it receives it, against a_k of that
// cycle:
//   kOk             CRC good, counter a_k, the first such frame in cycle k: deliver
//   kRepeated       CRC good, counter a_k, but a frame of cycle k was delivered already
//                   (a duplicate or a replay): never acted on
//   kLate           CRC good, the counter of one of the 7 cycles before (a_{k-1} .. a_{k-7}): a
//                   frame that missed its cycle, never acted on
//   kWrongSequence  CRC good, any other counter (8..14 cycles behind, i.e. ahead of the cycle,
//                   which no correct sender is; 15; or the receiver has no SYNC counter)
//   kWrongCrc, kWrongLength as for e2e_check
// There is no kInitial: the SYNC orders every frame, so the first one after a start is delivered.
//
// Aliasing horizon: the counter repeats every 15 cycles, so a frame that arrives 15 n cycles
// after the SYNC it answers carries the counter of the cycle it arrives in and is taken for
// that cycle's frame. Only such a frame can alias; one 1..7 cycles late is always recognised
// (and 8..14 rejected). The receiver takes only frames received after SYNC k for cycle k.
// In lockstep a frame cannot be even one cycle late unless the SYNC producer gave up on its
// cycle at the wall-clock deadline (the cycle cannot end without it: buslink/lockstep.hpp,
// rule 3), and a controller answers only the newest SYNC it has (it drains the older ones), so
// aliasing needs the controller stopped between its step and its send for 15 n SYNC deadlines
// (at least 3 s at the default 200 ms) and then exactly 15 n cycles; such a frame was computed
// from valid feedback of its own cycle, and the frame the controller sends for the cycle next
// is counted as repeated. CAN delivers a node's frames in the order it sent them, so a late
// frame never overtakes a newer one of the same sender.

// a_k of the cycle whose SYNC carries `sync_counter` (1..240). 0 (a SYNC without counter) gives 0,
// but a bound receiver with no SYNC counter accepts nothing (see e2e_check_bound).
inline constexpr uint8_t bound_counter(uint8_t sync_counter) {
  return static_cast<uint8_t>(sync_counter % kAliveCounterModulo);
}
// Cycles behind a_k still reported as kLate (beyond: kWrongSequence).
inline constexpr uint8_t kBoundLateCycles = 7u;
// True if a SYNC counter overflow (0x1019) keeps a_k continuous across its wrap: 15..240, a
// multiple of 15.
inline constexpr bool sync_overflow_binds(uint32_t overflow) {
  return overflow >= kAliveCounterModulo && overflow <= 240u &&
         overflow % kAliveCounterModulo == 0u;
}

// Sender side of a bound stream: writes `counter` (0..14; bound_counter(s_k)) into the low
// nibble of byte 1 (the high nibble is kept) and the CRC. Returns false (frame untouched) if
// len < 2, len > 8 or counter > 14.
bool e2e_protect_counter(Frame& frame, uint8_t counter);

// Opens the receiver's cycle with the counter of its SYNC: nothing of it delivered yet. A
// receiver calls it when a new cycle begins (e2e_check_bound also opens one by itself when
// called with another SYNC counter than the open cycle's; an explicit call is needed only when
// the same counter can come back with nothing checked in between, 0x1019 cycles later).
void e2e_open_cycle(E2ECheckerState& state, uint8_t sync_counter);

// Checks one frame received in the cycle of SYNC counter `sync_counter` (1..240; 0: the SYNC had
// no counter, no frame can be bound: every CRC-good frame is kWrongSequence). Outcomes above;
// each is counted. The frame's `id` is not trusted (the configured Data ID enters the CRC).
// `config.max_delta` is not used.
E2EStatus e2e_check_bound(const E2ECheckerConfig& config, E2ECheckerState& state,
                          const Frame& frame, uint8_t sync_counter);

}  // namespace dservo::protocol
