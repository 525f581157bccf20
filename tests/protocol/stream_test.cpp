// The CSP knot stream as the joint receives it: pairing of the two parts by alive counter,
// binding to the SYNC by tag across the counter wrap, the window, holes bridged, the gap
// counter as stated (0 while a next knot exists or the stream rests, then one per period),
// corrupted, duplicated and reordered frames, and the PP set-point rule and statusword.
#include <gtest/gtest.h>

#include <vector>

#include "dservo/protocol/servo_command.hpp"
#include "dservo/protocol/stream.hpp"

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;

namespace {

constexpr uint8_t kNode = 0x43;

struct Supervisor {
  dp::E2ESender a, b;
  sys::Knot make(uint8_t tag, int32_t q, int32_t v = 1000, int16_t acc = 5, int16_t tau = 7) {
    sys::Knot k;
    k.tag = tag;
    k.position = q;
    k.velocity = v;
    k.acceleration = acc;
    k.torque_offset = tau;
    return k;
  }
  dp::Frame part_a(const sys::Knot& k) {
    dp::Frame f;
    EXPECT_EQ(sys::encode_knot_position(kNode, {static_cast<uint8_t>(k.tag & 0xF), k.position,
                                                k.torque_offset},
                                        a, f),
              dp::CodecStatus::kOk);
    return f;
  }
  dp::Frame part_b(const sys::Knot& k) {
    dp::Frame f;
    EXPECT_EQ(sys::encode_knot_velocity(kNode, {static_cast<uint8_t>(k.tag >> 4), k.velocity,
                                                k.acceleration},
                                        b, f),
              dp::CodecStatus::kOk);
    return f;
  }
};

struct Joint {
  sys::StreamConfig cfg{kNode, 2, 240, 3};
  sys::StreamState st;
  Joint() {
    sys::e2e_expect_counter_zero(st.a);
    sys::e2e_expect_counter_zero(st.b);
  }
  sys::KnotEvent rx(const dp::Frame& f, uint8_t now) {
    return sys::stream_receive(cfg, st, f, now).event;
  }
};

}  // namespace

TEST(Stream, KnotsBindToTheirTagAcrossTheCounterWrapAndTheGapStaysZero) {
  Supervisor s;
  Joint j;
  // P = 2: the knot for tag t is sent in the cycle t - 4 (rank 0, one joint).
  uint8_t now = 230;
  std::vector<sys::StreamView> views;
  for (int cycle = 0; cycle < 40; ++cycle) {
    const sys::StreamView v = sys::stream_at_sync(j.cfg, j.st, now);
    views.push_back(v);
    if (now % 2 == 0) {  // tags on the even grid
      const uint8_t tag = sys::sync_add(now, 4, 240);
      const sys::Knot k = s.make(tag, 1000 * tag);
      EXPECT_EQ(j.rx(s.part_a(k), now), sys::KnotEvent::kHalf);
      EXPECT_EQ(j.rx(s.part_b(k), now), sys::KnotEvent::kComplete);
    }
    now = sys::sync_add(now, 1, 240);
  }
  // After the first knot's tag has come, each SYNC sees the knot in force and the next one.
  int checked = 0;
  uint8_t c = 230;
  for (const auto& v : views) {
    if (v.has_current) {
      EXPECT_TRUE(v.has_next);
      EXPECT_EQ(v.gap, 0);
      EXPECT_EQ(sys::sync_add(v.current.tag, v.current_age, 240), c);
      EXPECT_EQ(v.current.position, 1000 * v.current.tag);
      EXPECT_EQ(sys::sync_forward(v.current.tag, v.next.tag, 240), 2);
      EXPECT_EQ(v.next.velocity, 1000);
      EXPECT_EQ(v.next.torque_offset, 7);
      ++checked;
    }
    c = sys::sync_add(c, 1, 240);
  }
  EXPECT_GE(checked, 30);
  EXPECT_EQ(j.st.counters.incomplete, 0u);
  EXPECT_EQ(j.st.counters.rejected_frames, 0u);
}

TEST(Stream, GapCountsOneKnotPerPeriodOnlyWhileMovingAndNotAtRest) {
  Supervisor s;
  Joint j;
  const sys::Knot k1 = s.make(20, 1), k2 = s.make(22, 2);  // moving knots
  j.rx(s.part_a(k1), 16);
  j.rx(s.part_b(k1), 16);
  j.rx(s.part_a(k2), 18);
  j.rx(s.part_b(k2), 18);
  // Stream stops after the knot tagged 22 (the supervisor died).
  // At SYNC 22 the segment toward tag 24 lacks its end: one knot missing, then one per P.
  const uint8_t expect_gap[] = {0, 0, 1, 1, 2, 2, 3, 3, 4, 4};  // SYNC 20..29
  for (uint8_t now = 20; now < 30; ++now) {
    const auto v = sys::stream_at_sync(j.cfg, j.st, now);
    EXPECT_EQ(v.gap, expect_gap[now - 20]) << int(now);
  }
  // A stream that ends with a knot at rest does not count a gap: it holds there.
  Joint r;
  Supervisor s2;
  const sys::Knot rest = s2.make(50, 9, 0, 0);
  r.rx(s2.part_a(rest), 47);
  r.rx(s2.part_b(rest), 47);
  for (uint8_t now = 48; now < 200; ++now) {
    EXPECT_EQ(sys::stream_at_sync(r.cfg, r.st, now).gap, 0) << int(now);
  }
  // ... even when the rest lasts longer than half the SYNC period (its age is counted).
  for (int n = 0; n < 300; ++n) {
    const auto v = sys::stream_at_sync(r.cfg, r.st, sys::sync_add(200, static_cast<uint32_t>(n), 240));
    EXPECT_TRUE(v.has_current);
    EXPECT_FALSE(v.has_next);
  }
  // No stream at all: no gap.
  Joint none;
  EXPECT_EQ(sys::stream_at_sync(none.cfg, none.st, 5).gap, 0);
}

TEST(Stream, ALostKnotIsAHoleTheSegmentSpansAndALostHalfIsCounted) {
  Supervisor s;
  Joint j;
  const sys::Knot k1 = s.make(10, 1), k2 = s.make(12, 2), k3 = s.make(14, 3);
  j.rx(s.part_a(k1), 6);
  j.rx(s.part_b(k1), 6);
  s.part_a(k2);  // lost on the bus: its counter is skipped
  const dp::Frame b2 = s.part_b(k2);
  (void)b2;      // part B of k2 lost as well
  EXPECT_EQ(j.rx(s.part_a(k3), 10), sys::KnotEvent::kHalf);
  EXPECT_EQ(j.rx(s.part_b(k3), 10), sys::KnotEvent::kComplete);
  auto v = sys::stream_at_sync(j.cfg, j.st, 10);
  ASSERT_TRUE(v.has_current);
  EXPECT_EQ(v.current.tag, 10);
  ASSERT_TRUE(v.has_next);
  EXPECT_EQ(v.next.tag, 14);  // the segment spans the hole
  EXPECT_EQ(v.gap, 0);
  EXPECT_EQ(j.st.b.counters.lost_frames, 1u);
  // Half of a knot lost: the other half is dropped when the next knot's frame arrives.
  const sys::Knot k4 = s.make(16, 4), k5 = s.make(18, 5);
  EXPECT_EQ(j.rx(s.part_a(k4), 11), sys::KnotEvent::kHalf);
  s.part_b(k4);  // lost
  EXPECT_EQ(j.rx(s.part_a(k5), 12), sys::KnotEvent::kHalf);
  EXPECT_EQ(j.st.counters.incomplete, 1u);
  EXPECT_EQ(j.rx(s.part_b(k5), 12), sys::KnotEvent::kComplete);
}

TEST(Stream, RejectsLateEarlyBadDuplicateCorruptAndForeignKnots) {
  Supervisor s;
  Joint j;
  // Late: the tag is the current SYNC or behind it.
  sys::Knot late = s.make(30, 1);
  j.rx(s.part_a(late), 30);
  EXPECT_EQ(j.rx(s.part_b(late), 30), sys::KnotEvent::kRejected);
  EXPECT_EQ(j.st.counters.late_or_early, 1u);
  // Early: beyond W * P = 6 cycles.
  sys::Knot early = s.make(40, 1);
  j.rx(s.part_a(early), 33);
  EXPECT_EQ(j.rx(s.part_b(early), 33), sys::KnotEvent::kRejected);
  EXPECT_EQ(j.st.counters.late_or_early, 2u);
  // Tag above the overflow value.
  sys::Knot bad = s.make(245, 1);
  j.rx(s.part_a(bad), 240);
  EXPECT_EQ(j.rx(s.part_b(bad), 240), sys::KnotEvent::kRejected);
  EXPECT_EQ(j.st.counters.bad_tag, 1u);
  // A duplicated frame pair: the E2E counter repeats, nothing buffered twice.
  sys::Knot k = s.make(50, 1);
  const dp::Frame a = s.part_a(k), b = s.part_b(k);
  j.rx(a, 46);
  EXPECT_EQ(j.rx(b, 46), sys::KnotEvent::kComplete);
  EXPECT_EQ(j.rx(a, 46), sys::KnotEvent::kRejected);
  EXPECT_EQ(j.rx(b, 46), sys::KnotEvent::kRejected);
  EXPECT_EQ(j.st.count, 1);
  // Corrupted: one bit.
  sys::Knot k2 = s.make(52, 2);
  dp::Frame a2 = s.part_a(k2);
  a2.data[3] ^= 0x10;
  EXPECT_EQ(j.rx(a2, 47), sys::KnotEvent::kRejected);
  // Another node's knot: ignored, state untouched.
  dp::Frame foreign = s.part_b(k2);
  foreign.id = 0x544;
  EXPECT_EQ(j.rx(foreign, 47), sys::KnotEvent::kIgnored);
  // Part B before part A (reordered): still pairs.
  Supervisor s3;
  Joint j3;
  sys::Knot k3 = s3.make(60, 3);
  const dp::Frame a3 = s3.part_a(k3);
  EXPECT_EQ(j3.rx(s3.part_b(k3), 56), sys::KnotEvent::kHalf);
  EXPECT_EQ(j3.rx(a3, 56), sys::KnotEvent::kComplete);
  // After a reset nothing is in force.
  sys::stream_reset(j3.st);
  EXPECT_FALSE(sys::stream_at_sync(j3.cfg, j3.st, 61).has_current);
}

TEST(SetpointRule, TakesTheNamedDataAtItsStartAndRefusesTheRest) {
  sys::CommandTracker t;
  const sys::Setpoint data{5, 1000, 1200};
  auto edge = [&](uint16_t cw) { return sys::track_command(t, cw); };
  (void)edge(0x000F);
  sys::CommandEvents ev = edge(0x003F);  // bit 4 rises, bit 5 set
  ASSERT_TRUE(ev.new_setpoint);
  EXPECT_TRUE(ev.change_immediately);
  EXPECT_EQ(ev.state_command, dp::cia402::Command::kEnableOperation);
  const sys::Command cmd{0x003F, 1, 100, 5};
  auto d = sys::decide_setpoint(ev, cmd, true, data, true, false, 90, 240);
  EXPECT_EQ(d.verdict, sys::SetpointVerdict::kAccepted);
  EXPECT_EQ(d.delay_cycles, 10);
  EXPECT_EQ(sys::decide_setpoint(ev, {0x003F, 1, 100, 6}, true, data, true, false, 90, 240).verdict,
            sys::SetpointVerdict::kIdMismatch);
  EXPECT_EQ(sys::decide_setpoint(ev, cmd, false, data, true, false, 90, 240).verdict,
            sys::SetpointVerdict::kNoData);
  EXPECT_EQ(sys::decide_setpoint(ev, cmd, true, data, true, false, 101, 240).verdict,
            sys::SetpointVerdict::kLate);
  EXPECT_EQ(sys::decide_setpoint(ev, cmd, true, data, false, false, 90, 240).verdict,
            sys::SetpointVerdict::kNotEnabled);
  sys::CommandEvents no_imm = ev;
  no_imm.change_immediately = false;
  EXPECT_EQ(sys::decide_setpoint(no_imm, cmd, true, data, true, true, 90, 240).verdict,
            sys::SetpointVerdict::kBusy);
  EXPECT_EQ(sys::decide_setpoint(no_imm, cmd, true, data, true, false, 90, 240).verdict,
            sys::SetpointVerdict::kAccepted);
  sys::CommandEvents rel = ev;
  rel.relative = true;
  EXPECT_EQ(sys::decide_setpoint(rel, cmd, true, data, true, false, 90, 240).verdict,
            sys::SetpointVerdict::kRelative);
  // Edges: bit 4 held gives no new edge; halt level and release; fault reset edge.
  EXPECT_FALSE(edge(0x003F).new_setpoint);
  EXPECT_TRUE(edge(0x013F).halt);
  EXPECT_TRUE(edge(0x003F).halt_released);
  EXPECT_TRUE(edge(0x0080).fault_reset);
  EXPECT_FALSE(edge(0x0080).fault_reset);
  // Handshake: acknowledge while bit 4 is held, cleared with it.
  EXPECT_TRUE(sys::pp_acknowledge(false, true, 0x001F));
  EXPECT_TRUE(sys::pp_acknowledge(true, false, 0x001F));
  EXPECT_FALSE(sys::pp_acknowledge(true, false, 0x000F));
}

TEST(ControllerStatusword, StatePatternPlusModeAndManufacturerBits) {
  sys::ControllerStatus s;
  s.state = dp::cia402::State::kOperationEnabled;
  s.target_reached = true;
  s.bit12 = true;
  EXPECT_EQ(sys::controller_statusword(s), 0x0237 | 0x0400 | 0x1000);
  s.following_error = true;
  s.setpoint_refused = true;
  s.link_stop = true;
  const uint16_t w = sys::controller_statusword(s);
  EXPECT_EQ(w & 0xE000, 0xE000);
  dp::cia402::State decoded;
  ASSERT_TRUE(dp::cia402::decode_statusword(w, decoded));
  EXPECT_EQ(decoded, dp::cia402::State::kOperationEnabled);
  s.state = dp::cia402::State::kQuickStopActive;
  ASSERT_TRUE(dp::cia402::decode_statusword(sys::controller_statusword(s), decoded));
  EXPECT_EQ(decoded, dp::cia402::State::kQuickStopActive);
}

// A part left alone (its partner lost) is dropped once a knot period has passed: 15 knots
// later, a part that happens to carry the same 4-bit alive counter would otherwise complete a
// knot from the fields of two different knots.
TEST(Stream, APartAloneForAKnotPeriodNeverPairsWithALaterFrameOfTheSameCounter) {
  Supervisor s;
  Joint j;  // P = 2, O = 240, W = 3
  uint8_t now = 100;
  sys::stream_at_sync(j.cfg, j.st, now);
  const sys::Knot first = s.make(104, 1111, 10, 1, 1);
  EXPECT_EQ(j.rx(s.part_a(first), now), sys::KnotEvent::kHalf);
  (void)s.part_b(first);  // lost on the bus
  // The next 14 knots are lost whole; the 15th loses part A: its part B carries the counter of
  // the first knot's part A again.
  sys::Knot later;
  for (int n = 1; n <= 15; ++n) {
    now = sys::sync_add(now, 1, 240);
    sys::stream_at_sync(j.cfg, j.st, now);
    now = sys::sync_add(now, 1, 240);
    sys::stream_at_sync(j.cfg, j.st, now);
    later = s.make(sys::sync_add(now, 4, 240), 2222, 20, 2, 2);
    (void)s.part_a(later);
    if (n < 15) (void)s.part_b(later);
  }
  const dp::Frame b = s.part_b(later);  // tag 134: with part A's low nibble, tag 136 is in the window
  EXPECT_EQ(b.data[1] & 0x0F, 0);       // the first knot's part A had counter 0 too
  EXPECT_EQ(j.rx(b, now), sys::KnotEvent::kHalf);
  EXPECT_EQ(j.st.count, 0u);
  EXPECT_GE(j.st.counters.incomplete, 1u);
}
