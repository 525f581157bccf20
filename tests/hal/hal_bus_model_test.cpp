// The loopback bus model on virtual time: timing, arbitration, fault injection.
#include <gtest/gtest.h>

#include <vector>

#include "dservo/hal/loopback.h"

namespace dservo::hal {
namespace {

CanFrame frame(std::uint32_t id, std::uint8_t len = 8, std::uint8_t flags = 0) {
  CanFrame f;
  f.id = id;
  f.len = len;
  f.flags = flags;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(0x11 * i);
  return f;
}

std::vector<BusDelivery> run_until(BusModel& m, TimeNs t) {
  std::vector<BusDelivery> out(64);
  const std::size_t n = m.advance(t, out.data(), out.size());
  out.resize(n);
  return out;
}

TEST(BusTiming, WorstCaseBitCountsMatchTheClassicFormulas) {
  EXPECT_EQ(worst_case_frame_bits(frame(0x100, 8)).arbitration_bits, 135u);
  EXPECT_EQ(worst_case_frame_bits(frame(0x080, 0)).arbitration_bits, 55u);  // SYNC
  EXPECT_EQ(worst_case_frame_bits(frame(0x100, 8, kCanFlagIde)).arbitration_bits, 160u);
  EXPECT_EQ(worst_case_frame_bits(frame(0x100, 0, kCanFlagIde)).arbitration_bits, 80u);
  EXPECT_EQ(worst_case_frame_bits(frame(0x100, 8, kCanFlagRtr)).arbitration_bits, 55u);
  TimingConfig t;
  t.enabled = true;
  t.nominal_bitrate = 1'000'000;
  EXPECT_EQ(frame_duration_ns(frame(0x100, 8), t), 135'000);
  t.nominal_bitrate = 500'000;
  EXPECT_EQ(frame_duration_ns(frame(0x100, 8), t), 270'000);
}

TEST(BusTiming, FdWithBitRateSwitchSpendsTheDataPhaseAtTheDataRate) {
  const CanFrame fd = frame(0x100, 64, kCanFlagFdf | kCanFlagBrs);
  const FrameBits b = worst_case_frame_bits(fd);
  EXPECT_GT(b.data_bits, 512u);
  TimingConfig t;
  t.nominal_bitrate = 1'000'000;
  t.data_bitrate = 5'000'000;
  const std::int64_t with_brs = frame_duration_ns(fd, t);
  const std::int64_t without = frame_duration_ns(frame(0x100, 64, kCanFlagFdf), t);
  EXPECT_EQ(with_brs, b.arbitration_bits * 1000 + (b.data_bits * 1000 + 4) / 5);
  EXPECT_EQ(without, (b.arbitration_bits + b.data_bits) * 1000);
  EXPECT_LT(with_brs, without);
}

TEST(BusArbitration, KeyOrdersLikeTheWire) {
  EXPECT_LT(arbitration_key(frame(0x100)), arbitration_key(frame(0x101)));
  EXPECT_LT(arbitration_key(frame(0x100)), arbitration_key(frame(0x100, 0, kCanFlagRtr)));
  // standard 0x100 vs extended with the same 11-bit base (0x100 << 18)
  EXPECT_LT(arbitration_key(frame(0x100, 0, kCanFlagRtr)),
            arbitration_key(frame(0x100u << 18, 0, kCanFlagIde)));
  EXPECT_LT(arbitration_key(frame(0x0ffu << 18 | 0x3ffff, 0, kCanFlagIde)),
            arbitration_key(frame(0x100)));
}

TEST(BusModelTiming, LoopbackBusDeliversFramesInArbitrationOrder) {
  BusModelConfig c;
  c.timing.enabled = true;
  c.timing.nominal_bitrate = 1'000'000;
  BusModel m(c);
  const TimeNs t0 = 1'000'000;
  // Four nodes submit in one instant in this order; the lowest id wins each arbitration.
  int source = 1;
  for (std::uint32_t id : {0x300u, 0x100u, 0x200u, 0x050u}) m.submit(frame(id), source++, t0);
  std::vector<BusDelivery> got = run_until(m, t0 + 10'000'000);
  ASSERT_EQ(got.size(), 4u);
  const std::uint32_t order[] = {0x050, 0x100, 0x200, 0x300};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(got[i].frame.id, order[i]);
    EXPECT_EQ(got[i].on_bus_ns, t0 + (i + 1) * 135'000) << "back to back, 135 bit times each";
  }
  EXPECT_EQ(m.stats().bits_on_bus, 4u * 135u);
  EXPECT_EQ(m.stats().busy_ns, 4u * 135'000u);
}

// A node's own frames leave in the order it queued them, as from a SocketCAN socket: a
// high-priority frame queued behind a low-priority one of the same node waits for it, while
// other nodes' frames still win arbitration against the node's queue head.
TEST(BusModelTiming, ANodesOwnFramesKeepTheirOrder) {
  BusModelConfig c;
  c.timing.enabled = true;
  c.timing.nominal_bitrate = 1'000'000;
  BusModel m(c);
  const TimeNs t0 = 1'000'000;
  for (std::uint32_t id : {0x700u, 0x080u, 0x181u}) m.submit(frame(id), 1, t0);
  m.submit(frame(0x201), 2, t0);
  std::vector<BusDelivery> got = run_until(m, t0 + 10'000'000);
  ASSERT_EQ(got.size(), 4u);
  const std::uint32_t order[] = {0x201, 0x700, 0x080, 0x181};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(got[i].frame.id, order[i]) << i;
}

TEST(BusModelTiming, AFrameOnTheBusIsNotPreemptedByAHigherPriorityOne) {
  BusModelConfig c;
  c.timing.enabled = true;
  BusModel m(c);
  m.submit(frame(0x400), 1, 0);
  EXPECT_TRUE(run_until(m, 0).empty()) << "transmission started, not finished";
  m.submit(frame(0x300), 2, 10'000);
  m.submit(frame(0x001), 3, 20'000);
  TimeNs next = 0;
  ASSERT_TRUE(m.next_event(next));
  EXPECT_EQ(next, 135'000u);
  std::vector<BusDelivery> got = run_until(m, 1'000'000);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].frame.id, 0x400u);
  EXPECT_EQ(got[1].frame.id, 0x001u);
  EXPECT_EQ(got[2].frame.id, 0x300u);
  EXPECT_EQ(got[2].on_bus_ns, 3u * 135'000u);
  EXPECT_FALSE(m.next_event(next));
}

// drain(): one busy period, back to back from its start, stopping where the bus would fall
// idle (a frame held back to later stays), resumable when the output is full.
TEST(BusModelTiming, DrainCarriesOneBusyPeriodAndResumesWhenTheOutputIsFull) {
  BusModelConfig c;
  c.timing.enabled = true;
  c.rules[0] = FaultRule{FaultKind::delay, 0x7ff, 0x7ff, 1.0, 5'000'000};
  c.rule_count = 1;
  BusModel m(c);
  for (int i = 0; i < 5; ++i) m.submit(frame(0x100 + static_cast<std::uint32_t>(i)), 1, 1000);
  m.submit(frame(0x7ff), 2, 1000);  // held back 5 ms
  BusDelivery out[3];
  ASSERT_EQ(m.drain(1000, out, 3), 3u);
  EXPECT_EQ(out[2].on_bus_ns, 1000u + 3 * 135'000u);
  ASSERT_EQ(m.drain(1000, out, 3), 2u) << "resumes where the bus was freed";
  EXPECT_EQ(out[0].frame.id, 0x103u);
  EXPECT_EQ(out[1].on_bus_ns, 1000u + 5 * 135'000u);
  EXPECT_TRUE(m.busy()) << "the held frame waits";
  EXPECT_EQ(m.drain(m.bus_free_ns(), out, 3), 0u) << "not ready: the bus falls idle";
  TimeNs at = 0;
  ASSERT_TRUE(m.next_event(at));
  EXPECT_EQ(at, 5'001'000u);
  ASSERT_EQ(m.drain(at, out, 3), 1u);
  EXPECT_EQ(out[0].on_bus_ns, 5'001'000u + 135'000u);
  EXPECT_FALSE(m.busy());
}

TEST(BusModelTiming, WithoutTimingFramesPassInSubmissionOrderAtOnce) {
  BusModel m(BusModelConfig{});
  for (std::uint32_t id : {0x300u, 0x100u, 0x200u}) m.submit(frame(id), 1, 500);
  std::vector<BusDelivery> got = run_until(m, 500);
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].frame.id, 0x300u);
  EXPECT_EQ(got[2].frame.id, 0x200u);
  EXPECT_EQ(got[0].on_bus_ns, 500u);
}

BusModelConfig with_rule(FaultKind kind, double rate, std::uint32_t id = 0,
                         std::uint32_t mask = 0) {
  BusModelConfig c;
  c.seed = 42;
  c.rules[0] = FaultRule{kind, id, mask, rate, kind == FaultKind::delay ? 3'000'000 : 0};
  c.rule_count = 1;
  return c;
}

std::vector<BusDelivery> stream(BusModel& m, int frames, std::uint32_t id = 0x100) {
  std::vector<BusDelivery> all;
  for (int i = 0; i < frames; ++i) {
    CanFrame f = frame(id);
    f.data[0] = static_cast<std::uint8_t>(i);
    f.data[1] = static_cast<std::uint8_t>(i >> 8);
    const TimeNs now = static_cast<TimeNs>(i) * 1'000'000;
    m.submit(f, 1, now);
    for (const BusDelivery& d : run_until(m, now)) all.push_back(d);
  }
  for (const BusDelivery& d : run_until(m, 10'000'000'000ull)) all.push_back(d);
  return all;
}

TEST(BusModelFaults, DropRemovesFramesAndCountsEachOne) {
  BusModel m(with_rule(FaultKind::drop, 0.1));
  const auto got = stream(m, 2000);
  const std::uint64_t dropped = m.stats().injected[0];
  EXPECT_GT(dropped, 100u);
  EXPECT_LT(dropped, 300u);
  EXPECT_EQ(got.size() + dropped, 2000u);
}

TEST(BusModelFaults, CorruptFlipsExactlyOneDataBit) {
  BusModel m(with_rule(FaultKind::corrupt, 0.2));
  const auto got = stream(m, 1000);
  ASSERT_EQ(got.size(), 1000u);
  std::uint64_t corrupted = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    CanFrame clean = frame(0x100);
    clean.data[0] = static_cast<std::uint8_t>(i);
    clean.data[1] = static_cast<std::uint8_t>(i >> 8);
    int bits = 0;
    for (std::size_t b = 0; b < 8; ++b)
      bits += __builtin_popcount(clean.data[b] ^ got[i].frame.data[b]);
    ASSERT_LE(bits, 1);
    corrupted += static_cast<std::uint64_t>(bits);
  }
  EXPECT_EQ(corrupted, m.stats().injected[1]);
  EXPECT_GT(corrupted, 100u);
}

TEST(BusModelFaults, DuplicateSendsTheSameFrameTwiceInARow) {
  BusModel m(with_rule(FaultKind::duplicate, 0.1));
  const auto got = stream(m, 1000);
  EXPECT_EQ(got.size(), 1000u + m.stats().injected[2]);
  std::uint64_t twins = 0;
  for (std::size_t i = 1; i < got.size(); ++i) {
    if (got[i].frame.data[0] == got[i - 1].frame.data[0] &&
        got[i].frame.data[1] == got[i - 1].frame.data[1]) {
      ++twins;
    }
  }
  EXPECT_EQ(twins, m.stats().injected[2]);
}

TEST(BusModelFaults, DelayHoldsFramesBackSoTheyArriveAfterLaterOnes) {
  BusModel m(with_rule(FaultKind::delay, 0.05));
  const auto got = stream(m, 1000);
  ASSERT_EQ(got.size(), 1000u);
  std::uint64_t held = 0, late = 0;
  int highest = -1;
  for (const BusDelivery& d : got) {
    const int seq = d.frame.data[0] | (d.frame.data[1] << 8);
    // submitted at seq ms; a held frame leaves exactly 3 ms later
    const std::int64_t waited = elapsed_ns(d.on_bus_ns, static_cast<TimeNs>(seq) * 1'000'000);
    if (waited != 0) {
      EXPECT_EQ(waited, 3'000'000);
      ++held;
    }
    if (seq < highest) {
      ++late;
    } else {
      highest = seq;
    }
  }
  EXPECT_EQ(held, m.stats().injected[3]);
  EXPECT_GT(late, 20u) << "held frames arrive after frames sent later";
  EXPECT_LE(late, held);
}

TEST(BusModelFaults, RulesSelectFramesByIdAndMask) {
  BusModel m(with_rule(FaultKind::drop, 1.0, 0x100, 0x7f0));
  m.submit(frame(0x105), 1, 0);
  m.submit(frame(0x205), 1, 0);
  const auto got = run_until(m, 0);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].frame.id, 0x205u);
  EXPECT_EQ(m.stats().injected[0], 1u);
}

TEST(BusModelFaults, TheSameSeedGivesTheSameFaults) {
  BusModel a(with_rule(FaultKind::drop, 0.3));
  BusModel b(with_rule(FaultKind::drop, 0.3));
  BusModelConfig other = with_rule(FaultKind::drop, 0.3);
  other.seed = 7;
  BusModel c(other);
  const auto ga = stream(a, 500), gb = stream(b, 500), gc = stream(c, 500);
  ASSERT_EQ(ga.size(), gb.size());
  for (std::size_t i = 0; i < ga.size(); ++i) EXPECT_EQ(ga[i].frame.data[0], gb[i].frame.data[0]);
  EXPECT_NE(a.stats().injected[0] * 1000 + ga.back().frame.data[0],
            c.stats().injected[0] * 1000 + gc.back().frame.data[0]);
}

TEST(FaultRuleParsing, AcceptsTheDocumentedFormsAndExplainsMistakes) {
  FaultRule r;
  std::string e;
  ASSERT_TRUE(parse_fault_rule("drop:rate=0.01,id=0x100,mask=0x7ff", r, e)) << e;
  EXPECT_EQ(r.kind, FaultKind::drop);
  EXPECT_EQ(r.match_id, 0x100u);
  EXPECT_EQ(r.mask, 0x7ffu);
  ASSERT_TRUE(parse_fault_rule("delay:rate=1,ms=3", r, e)) << e;
  EXPECT_EQ(r.delay_ns, 3'000'000);
  EXPECT_FALSE(parse_fault_rule("explode:rate=1", r, e));
  EXPECT_NE(e.find("drop, corrupt, duplicate or delay"), std::string::npos);
  EXPECT_FALSE(parse_fault_rule("delay:rate=0.1", r, e));
  EXPECT_FALSE(parse_fault_rule("drop:rate=2", r, e));
  EXPECT_FALSE(parse_fault_rule("drop", r, e));
}

}  // namespace
}  // namespace dservo::hal
