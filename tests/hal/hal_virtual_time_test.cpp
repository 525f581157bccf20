// The loopback bus on virtual time (VirtualTimeBus): waves, arbitration, per-node order,
// SYNC cycles and their accounting, settling and fault injection. The wall-clock time the bus
// is given comes from a ManualClock that only a test moves: a wave never waits on it.
#include <gtest/gtest.h>

#include <map>
#include <vector>

#include "dservo/hal/clock.h"
#include "dservo/hal/loopback.h"

namespace dservo::hal {
namespace {

constexpr int kHolder = 1;  // sends the SYNC, like the simulator
constexpr int kJoint1 = 2, kJoint2 = 3, kJoint3 = 4;

CanFrame frame(std::uint32_t id, std::uint8_t len = 8) {
  CanFrame f;
  f.id = id;
  f.len = len;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(0x11 * i + id);
  return f;
}
CanFrame sync() {
  return frame(0x080, 0);
}

BusModelConfig timed(std::uint32_t bitrate = 1'000'000) {
  BusModelConfig c;
  c.timing.enabled = true;
  c.timing.nominal_bitrate = bitrate;
  return c;
}
VirtualTimeConfig lockstep(std::int64_t period_ns = 1'000'000) {
  VirtualTimeConfig v;
  v.enabled = true;
  v.sync_period_ns = period_ns;
  return v;
}

class Rig {
 public:
  explicit Rig(const BusModelConfig& m = timed(), const VirtualTimeConfig& v = lockstep(),
               std::vector<int> nodes = {kHolder, kJoint1, kJoint2, kJoint3})
      : bus(m, v), nodes_(std::move(nodes)) {
    for (int n : nodes_) bus.node_joined(n);
  }
  // Runs every wave that is due (at the current wall-clock time) and hands each frame to
  // every node but its sender, as the broker does; returns what was carried.
  std::vector<BusDelivery> step() {
    std::vector<BusDelivery> all;
    while (bus.wave_due(wall.now_ns())) {
      std::vector<BusDelivery> out(8);
      for (;;) {
        const std::size_t n = bus.run_wave(out.data(), out.size());
        for (std::size_t i = 0; i < n; ++i) {
          all.push_back(out[i]);
          for (int node : nodes_) {
            if (node != out[i].source) {
              bus.delivered(node, 1);
              ++given_[node];
            }
          }
        }
        if (n < out.size()) break;
      }
    }
    return all;
  }
  // The node has read everything it was given and blocks.
  void settle(int node) { bus.node_waiting(node, given_[node]); }
  void settle_all() {
    for (int n : nodes_) settle(n);
  }

  ManualClock wall{5'000'000'000};  // never moved unless a test says so
  VirtualTimeBus bus;

 private:
  std::vector<int> nodes_;
  std::map<int, std::uint64_t> given_;
};

std::vector<std::uint32_t> ids(const std::vector<BusDelivery>& d) {
  std::vector<std::uint32_t> out;
  for (const BusDelivery& x : d) out.push_back(x.frame.id);
  return out;
}

TEST(VirtualTimeBus, AWaveCarriesEveryNodesFramesInArbitrationOrderBackToBack) {
  Rig r;
  r.bus.frame_from(kJoint3, frame(0x203));
  r.bus.frame_from(kJoint1, frame(0x201));
  r.bus.frame_from(kJoint2, frame(0x202));
  r.settle(kJoint3);
  EXPECT_TRUE(r.step().empty()) << "joints 1 and 2 have not reported yet";
  r.settle(kJoint1);
  r.settle(kJoint2);
  const std::vector<BusDelivery> got = r.step();
  ASSERT_EQ(ids(got), (std::vector<std::uint32_t>{0x201, 0x202, 0x203}));
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].on_bus_ns, (i + 1) * 135'000u) << "virtual end of transmission, from 0";
  }
}

// A node's frames leave in the order it queued them; the other nodes' frames win arbitration
// against its oldest one (the wall-clock model's rule, BusModelTiming tests).
TEST(VirtualTimeBus, ANodesOwnFramesKeepTheirOrderWithinAWave) {
  Rig r;
  for (std::uint32_t id : {0x700u, 0x100u, 0x181u}) r.bus.frame_from(kHolder, frame(id));
  r.bus.frame_from(kJoint1, frame(0x201));
  r.settle_all();
  EXPECT_EQ(ids(r.step()), (std::vector<std::uint32_t>{0x201, 0x700, 0x100, 0x181}));
}

// Reactions never join the busy period that caused them: they go in the next wave, from the
// end of the last frame, whatever their priority.
TEST(VirtualTimeBus, ReactionsGoInTheNextWaveFromWhereTheBusFellIdle) {
  Rig r;
  r.bus.frame_from(kHolder, frame(0x181));
  r.bus.frame_from(kHolder, frame(0x182));
  r.settle_all();
  const auto first = r.step();
  ASSERT_EQ(first.size(), 2u);
  EXPECT_FALSE(r.bus.wave_due(r.wall.now_ns())) << "nothing to carry";
  r.bus.frame_from(kJoint1, frame(0x001));  // the highest priority there is
  r.settle(kJoint1);
  EXPECT_TRUE(r.step().empty()) << "the other joints and the holder still react";
  r.settle_all();
  const auto second = r.step();
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].on_bus_ns, first[1].on_bus_ns + 135'000u);
}

// The SYNC producer holds time: its n-th SYNC's wave starts at origin + n * period (the bus
// idles in between); bits and bus time are counted per cycle; a cycle whose traffic runs past
// the next SYNC's time is an overrun, and the grid stays where it was.
TEST(VirtualTimeBus, SyncCyclesFollowThePeriodAndCountBitsAndOverruns) {
  Rig r;
  auto cycle = [&r](int frames) {
    r.bus.frame_from(kHolder, sync());
    for (int i = 0; i < frames; ++i) r.bus.frame_from(kHolder, frame(0x181));
    r.settle_all();
    return r.step();
  };
  const auto c0 = cycle(3);  // 55 + 3 * 135 = 460 bit times
  ASSERT_EQ(c0.size(), 4u);
  const TimeNs origin = c0[0].on_bus_ns - 55'000;
  const auto c1 = cycle(8);  // 55 + 8 * 135 = 1135: longer than the period
  EXPECT_EQ(c1[0].on_bus_ns, origin + 1'000'000 + 55'000) << "SYNC 1 on the grid";
  const auto c2 = cycle(1);
  EXPECT_EQ(c2[0].on_bus_ns, c1.back().on_bus_ns + 55'000) << "late: the bus was still busy";
  const auto c3 = cycle(1);
  EXPECT_EQ(c3[0].on_bus_ns, origin + 3'000'000 + 55'000) << "back on the grid, not shifted";
  const BusStats s = r.bus.stats();
  EXPECT_EQ(s.cycles, 4u);
  EXPECT_EQ(s.max_cycle_bits, 1135u);
  EXPECT_EQ(s.max_cycle_busy_ns, 1'135'000u);
  EXPECT_EQ(s.cycle_overruns, 1u);
  EXPECT_EQ(s.bits_on_bus, 460u + 1135u + 190u + 190u);
  EXPECT_EQ(s.elapsed_ns, c3.back().on_bus_ns) << "the bus's clock is virtual";
}

// A frame 135 bits long at 10 bit/s takes 13.5 s on the bus: in virtual time it is handed over
// in the same call, stamped 13.5 s later, and no wall-clock deadline is armed while every node
// has settled.
TEST(VirtualTimeBus, NoWallClockWaitHappensHoweverSlowTheBus) {
  Rig r(timed(10));
  const TimeNs wall_before = r.wall.now_ns();
  r.bus.frame_from(kJoint1, frame(0x201));
  r.bus.frame_from(kJoint2, frame(0x202));
  r.settle_all();
  TimeNs deadline = 0;
  EXPECT_FALSE(r.bus.settle_deadline(deadline));
  const auto got = r.step();
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].on_bus_ns, 13'500'000'000u);
  EXPECT_EQ(got[1].on_bus_ns, 27'000'000'000u);
  EXPECT_EQ(r.wall.now_ns(), wall_before);
}

// The wall clock serves one purpose: a node that does not settle within the deadline is
// treated as stalled, and waited for again once it reports.
TEST(VirtualTimeBus, ANodeThatDoesNotSettleIsWaitedForOnlyUntilTheDeadline) {
  VirtualTimeConfig v = lockstep();
  v.settle_timeout_ns = 200'000'000;
  Rig r(timed(), v);
  r.bus.frame_from(kHolder, frame(0x181));
  r.settle_all();
  ASSERT_EQ(r.step().size(), 1u);  // handed to the three joints
  r.settle(kJoint1);
  r.settle(kJoint2);  // joint 3 hangs
  r.bus.frame_from(kHolder, frame(0x182));
  r.settle(kHolder);
  EXPECT_TRUE(r.step().empty());
  TimeNs deadline = 0;
  ASSERT_TRUE(r.bus.settle_deadline(deadline));
  EXPECT_EQ(deadline, r.wall.now_ns() + 200'000'000u);
  r.wall.advance_ns(199'999'999);
  EXPECT_TRUE(r.step().empty());
  r.wall.advance_ns(1);
  EXPECT_EQ(r.step().size(), 1u);
  EXPECT_EQ(r.bus.stats().settle_timeouts, 1u);
  EXPECT_FALSE(r.bus.settled(kJoint3));
  // Stalled: not waited for while it stays silent...
  r.settle(kJoint1);
  r.settle(kJoint2);
  r.bus.frame_from(kHolder, frame(0x183));
  r.settle(kHolder);
  EXPECT_EQ(r.step().size(), 1u);
  // ...and waited for again once it shows life.
  r.bus.node_waiting(kJoint3, 0);
  r.settle(kJoint1);
  r.settle(kJoint2);
  r.bus.frame_from(kHolder, frame(0x184));
  r.settle(kHolder);
  EXPECT_TRUE(r.step().empty()) << "joint 3 reported 0 of the frames it was given";
}

// The order in which the broker happened to read the nodes does not matter: same frames, same
// order, same timestamps, same faults.
TEST(VirtualTimeBus, TheReadingOrderOfTheNodesChangesNothingNotEvenTheFaults) {
  BusModelConfig m = timed();
  m.seed = 11;
  m.rules[0] = FaultRule{FaultKind::drop, 0, 0, 0.3, 0};
  m.rules[1] = FaultRule{FaultKind::corrupt, 0, 0, 0.3, 0};
  m.rule_count = 2;
  auto run = [&m](bool reversed) {
    Rig r(m);
    std::vector<BusDelivery> all;
    for (int cycle = 0; cycle < 50; ++cycle) {
      r.bus.frame_from(kHolder, sync());
      r.bus.frame_from(kHolder, frame(0x181));
      r.settle_all();
      for (const BusDelivery& d : r.step()) all.push_back(d);
      const int order[3] = {kJoint1, kJoint2, kJoint3};
      for (int k = 0; k < 3; ++k) {
        const int j = order[reversed ? 2 - k : k];
        r.bus.frame_from(j, frame(0x700 + static_cast<std::uint32_t>(j)));  // a heartbeat...
        r.bus.frame_from(j, frame(0x1ff + static_cast<std::uint32_t>(j)));  // ...then RPDO1
      }
      r.settle_all();
      for (const BusDelivery& d : r.step()) all.push_back(d);
    }
    return std::make_pair(all, r.bus.stats());
  };
  const auto a = run(false), b = run(true);
  ASSERT_EQ(a.first.size(), b.first.size());
  for (std::size_t i = 0; i < a.first.size(); ++i) {
    EXPECT_EQ(a.first[i].frame.id, b.first[i].frame.id) << i;
    EXPECT_EQ(a.first[i].frame.data, b.first[i].frame.data) << i;
    EXPECT_EQ(a.first[i].on_bus_ns, b.first[i].on_bus_ns) << i;
  }
  EXPECT_EQ(a.second.injected, b.second.injected);
  EXPECT_GT(a.second.injected[0], 20u);
  EXPECT_GT(a.second.injected[1], 20u);
}

// Several nodes may send one identifier in the same wave (each joint's NMT command to its own
// drive on id 0): the wire does not decide between them, the payload does, so the order does
// not depend on which node the broker read first.
TEST(VirtualTimeBus, FramesOfOneIdentifierFromSeveralNodesGoInPayloadOrder) {
  auto run = [](const int(&order)[3]) {
    Rig r;
    for (int j : order) {
      CanFrame nmt = frame(0x000, 2);
      nmt.data[0] = 0x01;
      nmt.data[1] = static_cast<std::uint8_t>(j);
      r.bus.frame_from(j, nmt);
    }
    r.settle_all();
    std::vector<int> got;
    for (const BusDelivery& d : r.step()) got.push_back(d.frame.data[1]);
    return got;
  };
  const std::vector<int> expected{kJoint1, kJoint2, kJoint3};
  EXPECT_EQ(run({kJoint1, kJoint2, kJoint3}), expected);
  EXPECT_EQ(run({kJoint3, kJoint1, kJoint2}), expected);
  EXPECT_EQ(run({kJoint2, kJoint3, kJoint1}), expected);
}

// drop, corrupt and duplicate act on a wave as they do on the wall-clock model; delay is
// measured in virtual time: the frame enters arbitration delay_ns after its wave began, later
// waves go first, and when nothing else is left virtual time jumps to it.
TEST(VirtualTimeBus, FaultsInVirtualTimeAndDelayOnTheVirtualClock) {
  BusModelConfig m = timed();
  m.rules[0] = FaultRule{FaultKind::drop, 0x101, 0x7ff, 1.0, 0};
  m.rules[1] = FaultRule{FaultKind::duplicate, 0x102, 0x7ff, 1.0, 0};
  m.rules[2] = FaultRule{FaultKind::corrupt, 0x103, 0x7ff, 1.0, 0};
  m.rules[3] = FaultRule{FaultKind::delay, 0x104, 0x7ff, 1.0, 3'000'000};
  m.rule_count = 4;
  Rig r(m);
  for (std::uint32_t id : {0x101u, 0x102u, 0x103u, 0x104u}) r.bus.frame_from(kHolder, frame(id));
  r.bus.frame_from(kJoint1, frame(0x105));
  r.settle_all();
  const auto w1 = r.step();
  // 0x104 is held back (and, not waiting yet, blocks nothing of its node); everything else goes.
  ASSERT_EQ(ids(w1), (std::vector<std::uint32_t>{0x102, 0x102, 0x103, 0x105}));
  EXPECT_EQ(w1[0].frame.data, frame(0x102).data);
  int flipped = 0;
  for (std::size_t b = 0; b < 8; ++b)
    flipped += __builtin_popcount(w1[2].frame.data[b] ^ frame(0x103).data[b]);
  EXPECT_EQ(flipped, 1);
  // A later wave, well before the delay ends, goes first.
  r.settle_all();
  r.bus.frame_from(kJoint2, frame(0x106));
  r.settle_all();
  const auto w2 = r.step();
  ASSERT_EQ(ids(w2), (std::vector<std::uint32_t>{0x106}));
  EXPECT_EQ(w2[0].on_bus_ns, w1.back().on_bus_ns + 135'000u);
  // Nothing else left once everyone has settled: virtual time jumps to the held frame, ready
  // 3 ms after its wave began (at 0).
  r.settle_all();
  const auto w3 = r.step();
  ASSERT_EQ(ids(w3), (std::vector<std::uint32_t>{0x104}));
  EXPECT_EQ(w3[0].on_bus_ns, 3'000'000u + 135'000u);
  const BusStats s = r.bus.stats();
  EXPECT_EQ(s.injected[0], 1u);
  EXPECT_EQ(s.injected[1], 1u);
  EXPECT_EQ(s.injected[2], 1u);
  EXPECT_EQ(s.injected[3], 1u);
  EXPECT_EQ(s.frames_in, 6u);
  EXPECT_EQ(s.frames_on_bus, 6u);  // one dropped, one duplicated
}

// Without the timing model frames take no bus time; a wave still orders by arbitration, and
// the cycles still follow the period.
TEST(VirtualTimeBus, WithoutTheTimingModelWavesStillArbitrateAndFollowThePeriod) {
  Rig r(BusModelConfig{});
  r.bus.frame_from(kHolder, sync());
  r.bus.frame_from(kJoint2, frame(0x202));
  r.bus.frame_from(kJoint1, frame(0x201));
  r.settle_all();
  const auto w0 = r.step();
  ASSERT_EQ(ids(w0), (std::vector<std::uint32_t>{0x080, 0x201, 0x202}));
  r.bus.frame_from(kHolder, sync());
  r.settle_all();
  const auto w1 = r.step();
  ASSERT_EQ(w1.size(), 1u);
  EXPECT_EQ(w1[0].on_bus_ns, w0[0].on_bus_ns + 1'000'000u);
}

}  // namespace
}  // namespace dservo::hal
