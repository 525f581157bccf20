// The CSP set-point stream as the joint receives it: knots of (q_d, q'_d, q''_d, torque
// offset) in two E2E-protected frames (RPDO3 part A, RPDO4 part B), paired by equal alive
// counters, bound to the SYNC cycle by their tag (the SYNC counter of the cycle at which the
// knot is in force, bits 0..3 in A, 4..7 in B), kept in a small ring, and reduced at every
// SYNC to what the interpolator needs and what the joint must react to:
//
//   current  the newest knot in force (tag at or before the SYNC), the segment's start;
//   next     the oldest knot still ahead, the segment's end (absent: nothing to go to);
//   gap      the stream gap counter (0x2106): 0 while a next knot exists, while no knot was
//            ever received (no stream) and while the current knot is at rest (velocity and
//            acceleration exactly zero: the stream may pause there); otherwise the number of
//            knots needed by now that are missing beyond the current one,
//            floor(cycles since the current knot's tag / P) + 1.
//
// Binding rules (checked on pairing; a knot that fails is counted and dropped): tag in 1..O;
// the tag lies ahead of the SYNC at which the pair completed by 1..W*P cycles (W = 0x2109,
// P = 0x60C2); a knot with a tag already buffered replaces nothing (first one wins, the
// repeat is counted). A half whose partner never comes (the other frame lost) is counted as
// an incomplete knot when a frame with another counter replaces it, or when P SYNCs have
// passed since it arrived: the supervisor sends both halves of a knot within one knot period,
// so an older half can only pair with a frame that happens to carry the same 4-bit counter
// (a replay, or the partner of a knot 15·n frames later), never with its own partner.
//
// Lost knots leave a hole between buffered knots: the segment simply spans the hole (the
// interpolator bridges it, gap 0). The joint reacts when gap exceeds the gap limit 0x2103
// (controlled stop and hold) and then calls stream_reset(); what it does in between (constant
// acceleration extrapolation, then a blend into the next knot) is its business.
#pragma once

#include <array>
#include <cstdint>

#include "dservo/protocol/system.hpp"

namespace dservo::protocol::system {

struct Knot {
  uint8_t tag = 0;          // SYNC counter of the cycle the knot is in force
  int32_t position = 0;     // 1e-7 rad
  int32_t velocity = 0;     // 1e-6 rad/s
  int16_t acceleration = 0;  // 1e-3 rad/s^2
  int16_t torque_offset = 0;  // LSB of 0x2104
  constexpr bool at_rest() const { return velocity == 0 && acceleration == 0; }
};

struct StreamConfig {
  uint8_t node_id = 0;
  uint8_t period_cycles = 4;  // P: 0x60C2 sub 1 (ms per knot at 1 ms per SYNC)
  uint8_t overflow = 240;     // O: 0x1019
  uint8_t window_knots = 3;   // W: 0x2109
};

struct StreamCounters {
  uint32_t knots = 0;            // complete knots buffered
  uint32_t incomplete = 0;       // halves dropped without their partner
  uint32_t rejected_frames = 0;  // frames that failed id/E2E/range (not counting no-data)
  uint32_t late_or_early = 0;    // tags outside the window
  uint32_t bad_tag = 0;          // tag 0 or above O
  uint32_t duplicate = 0;        // tag already buffered
  uint32_t overflowed = 0;       // ring full
};

inline constexpr std::size_t kStreamRing = 4;  // knots ahead (W = 3 on the period grid, + 1)

struct StreamState {
  E2ECheckerState a{};
  E2ECheckerState b{};
  bool have_a = false, have_b = false;
  uint8_t counter_a = 0, counter_b = 0;
  uint8_t age_a = 0, age_b = 0;  // SYNCs since each pending half arrived (saturating)
  KnotPosition half_a{};
  KnotVelocity half_b{};
  std::array<Knot, kStreamRing> ring{};  // knots ahead, ring[0..count) nearest first
  uint8_t count = 0;
  bool has_current = false;  // the knot in force
  Knot current{};
  uint8_t current_age = 0;  // cycles since current.tag (saturating): kept by counting SYNCs, so
                            // a knot held at rest longer than O/2 never looks "ahead" again
  bool have_last_sync = false;
  uint8_t last_sync = 0;
  StreamCounters counters{};
};

enum class KnotEvent : uint8_t {
  kIgnored,     // not a knot frame of this node (another id)
  kRejected,    // failed id/E2E/range, or a binding rule (see counters)
  kHalf,        // one part stored, waiting for the other
  kComplete,    // the pair completed: a knot was buffered
};
struct KnotReceive {
  KnotEvent event;
  ReceiveResult frame;  // of the frame just received
};

// Feed one received frame; `now` is the SYNC counter of the window it arrived in (the last
// SYNC seen). Frames of other ids return kIgnored without touching the state.
KnotReceive stream_receive(const StreamConfig& cfg, StreamState& st, const Frame& f, uint8_t now);

struct StreamView {
  bool has_current = false;
  Knot current{};
  uint8_t current_age = 0;  // cycles since current.tag
  bool has_next = false;
  Knot next{};
  uint8_t next_in = 0;  // cycles until next.tag
  uint8_t gap = 0;      // the stream gap counter, saturating at 255
};
// At the SYNC with counter `now`: drops the knots older than the one in force and reports.
StreamView stream_at_sync(const StreamConfig& cfg, StreamState& st, uint8_t now);
// After a stop for a gap, on leaving CSP, on NMT Start: the ring and pending halves are
// cleared (the E2E checkers keep their state; counters are kept).
void stream_reset(StreamState& st);

}  // namespace dservo::protocol::system
