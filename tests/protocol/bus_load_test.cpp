// Bus-load arithmetic against hand computation. The formulas, written out here:
//   classic base:     bits(n) = 8n + 47 + floor((34 + 8n - 1) / 4)
//   classic extended: bits(n) = 8n + 67 + floor((54 + 8n - 1) / 4)
//   FD base with BRS: nominal = 17 + 4 + 13 = 34,
//                     data = 5 + 8n + (floor((22 + 8n - 1) / 4) - 4) + 4 + crc + ceil((4 + crc) /
//                     4) with crc = 17 (n <= 16) or 21.
#include <gtest/gtest.h>

#include "dservo/protocol/bus_load.hpp"
#include "dservo/protocol/cyclic.hpp"

namespace bus = dservo::protocol::bus;

TEST(BusLoad, EightByteClassicFrameIsAtMost135Bits) {
  EXPECT_EQ(bus::classic_frame_bits(8), 135u);
}

TEST(BusLoad, ClassicFrameBitsMatchHandComputation) {
  // n = 0: 0 + 47 + floor(33/4) = 47 + 8
  EXPECT_EQ(bus::classic_frame_bits(0), 55u);
  // n = 1: 8 + 47 + floor(41/4) = 55 + 10
  EXPECT_EQ(bus::classic_frame_bits(1), 65u);
  // n = 6: 48 + 47 + floor(81/4) = 95 + 20
  EXPECT_EQ(bus::classic_frame_bits(6), 115u);
  // n = 7: 56 + 47 + floor(89/4) = 103 + 22
  EXPECT_EQ(bus::classic_frame_bits(7), 125u);
  // extended, n = 8: 64 + 67 + floor(117/4) = 131 + 29
  EXPECT_EQ(bus::classic_frame_bits(8, bus::IdFormat::kExtended29), 160u);
  // n > 8 is clamped to a classic frame's maximum
  EXPECT_EQ(bus::classic_frame_bits(12), 135u);
  EXPECT_EQ(bus::classic_frame_time_ns(8, 1'000'000), 135'000u);
  EXPECT_EQ(bus::classic_frame_time_ns(8, 500'000), 270'000u);
}

TEST(BusLoad, FdPayloadLengthsRoundUpToValidSizes) {
  EXPECT_EQ(bus::fd_payload_len(8), 8);
  EXPECT_EQ(bus::fd_payload_len(9), 12);
  EXPECT_EQ(bus::fd_payload_len(17), 20);
  EXPECT_EQ(bus::fd_payload_len(33), 48);
  EXPECT_EQ(bus::fd_payload_len(49), 64);
  EXPECT_EQ(bus::fd_payload_len(200), 64);
}

TEST(BusLoad, FdFrameBitsMatchHandComputation) {
  // n = 8: data = 5 + 64 + (21 - 4) + 4 + 17 + 6 = 113
  auto b = bus::fd_frame_bits(8);
  EXPECT_EQ(b.nominal_bits, 34u);
  EXPECT_EQ(b.data_bits, 113u);
  // n = 6: 5 + 48 + (17 - 4) + 4 + 17 + 6 = 93
  EXPECT_EQ(bus::fd_frame_bits(6).data_bits, 93u);
  // n = 1: 5 + 8 + (7 - 4) + 4 + 17 + 6 = 43
  EXPECT_EQ(bus::fd_frame_bits(1).data_bits, 43u);
  // n = 64: 5 + 512 + (133 - 4) + 4 + 21 + 7 = 678
  b = bus::fd_frame_bits(64);
  EXPECT_EQ(b.nominal_bits, 34u);
  EXPECT_EQ(b.data_bits, 678u);
  // n = 9 is sent as 12: 5 + 96 + (29 - 4) + 4 + 17 + 6 = 153
  EXPECT_EQ(bus::fd_frame_bits(9).data_bits, 153u);
  // 34 bits at 1 Mbit/s + 113 bits at 5 Mbit/s = 34 us + 22.6 us
  EXPECT_EQ(bus::fd_frame_time_ns(8, 1'000'000, 5'000'000), 56'600u);
}

TEST(BusLoad, ThreeJointsFitOnClassicCanAt1MbitAndSixDoNot) {
  const bus::BusConfig classic{bus::BusKind::kClassic, 1'000'000, 1'000'000};
  bus::CycleTraffic t;
  t.joints = 3;
  // SYNC(1 byte) 65 + 3 x (command 6 bytes 115 + feedback 8 bytes 135) = 815 bits = 815 us
  auto l = bus::cycle_load(t, classic);
  EXPECT_EQ(l.frames, 7u);
  EXPECT_EQ(l.nominal_bits, 815u);
  EXPECT_EQ(l.busy_ns, 815'000u);
  EXPECT_EQ(l.load_permyriad, 8150u);
  EXPECT_TRUE(l.fits);
  t.joints = 6;
  l = bus::cycle_load(t, classic);
  EXPECT_EQ(l.nominal_bits, 65u + 6u * 250u);
  EXPECT_FALSE(l.fits);
  EXPECT_EQ(bus::max_joints(t, classic), 3);
  // The event-driven frames must fit into what is left: (1000 - 815) / 135 = 1 frame.
  t.joints = 3;
  EXPECT_EQ(bus::event_frame_margin(t, classic), 1u);
  t.joints = 2;
  EXPECT_EQ(bus::event_frame_margin(t, classic), (1'000'000u - 565'000u) / 135'000u);
}

TEST(BusLoad, SixJointsFitOnCanFdWithAFastDataPhase) {
  const bus::BusConfig fd5{bus::BusKind::kFd, 1'000'000, 5'000'000};
  bus::CycleTraffic t;
  t.joints = 6;
  // nominal 34 x 13 frames = 442 bits; data 43 + 6 x (93 + 113) = 1279 bits at 5 Mbit/s
  const auto l = bus::cycle_load(t, fd5);
  EXPECT_EQ(l.nominal_bits, 442u);
  EXPECT_EQ(l.data_bits, 1279u);
  EXPECT_EQ(l.busy_ns, 442'000u + 255'800u);
  EXPECT_TRUE(l.fits);
  // At 2 Mbit/s data the arbitration phases dominate: 442 + 639.5 us > 1 ms.
  const bus::BusConfig fd2{bus::BusKind::kFd, 1'000'000, 2'000'000};
  EXPECT_FALSE(bus::cycle_load(t, fd2).fits);
}

TEST(BusLoad, DefaultTrafficUsesTheProtocolFrameLengths) {
  const bus::CycleTraffic t;
  EXPECT_EQ(t.command_len, dservo::protocol::kCommandLen);
  EXPECT_EQ(t.feedback_len, dservo::protocol::kFeedbackLen);
  EXPECT_EQ(t.sync_len, 1);
}

TEST(BusLoad, ZeroBitrateOrCycleIsReportedAsNotFitting) {
  bus::CycleTraffic t;
  t.joints = 1;
  EXPECT_FALSE(bus::cycle_load(t, {bus::BusKind::kClassic, 0, 0}).fits);
  EXPECT_FALSE(bus::cycle_load(t, {bus::BusKind::kClassic, 1'000'000, 0}, 0).fits);
  EXPECT_EQ(bus::classic_frame_time_ns(8, 0), UINT64_MAX);
}

// --- Scheduled budget of the commanded servo (hand computation, 135 bits per 8-byte frame) ----
TEST(BusBudget, SystemBusWorstCycleCountsKnotsOwnSlotAndTheSupervisorFrame) {
  const bus::BusConfig classic{bus::BusKind::kClassic, 1'000'000, 1'000'000};
  // 3 joints, P = 2: 6 knot frames per 2 cycles = 3 per cycle; S = 3: one joint's slot (TPDO1 +
  // one more) per cycle; one supervisor frame: 6 x 135 = 810 bits.
  auto l = bus::schedule_load(bus::system_bus_schedule({3, 2, 3}), classic);
  EXPECT_EQ(l.frames, 6u);
  EXPECT_EQ(l.nominal_bits, 810u);
  EXPECT_EQ(l.load_permyriad, 8100u);
  EXPECT_TRUE(l.within_85);
  // 6 joints, P = 4, S = 6: 12 knot frames per 4 cycles = 3, one slot, one supervisor frame.
  l = bus::schedule_load(bus::system_bus_schedule({6, 4, 6}), classic);
  EXPECT_EQ(l.nominal_bits, 810u);
  EXPECT_TRUE(l.within_85);
  // A knot every SYNC for 3 joints: 6 knot frames + 2 + 1 = 9 frames, over the cycle.
  l = bus::schedule_load(bus::system_bus_schedule({3, 1, 3}), classic);
  EXPECT_EQ(l.nominal_bits, 9u * 135u);
  EXPECT_FALSE(l.fits);
  // 6 joints at P = 2: 6 knot frames per cycle.
  EXPECT_FALSE(bus::schedule_load(bus::system_bus_schedule({6, 2, 6}), classic).within_85);
  // S = 3 with 6 joints puts two joints' slots in one cycle: 3 + 4 + 1 frames.
  l = bus::schedule_load(bus::system_bus_schedule({6, 4, 3}), classic);
  EXPECT_EQ(l.frames, 8u);
}

TEST(BusBudget, DriveBusWithEventFramesHoldsTwoClassicJointsOrSixOnCanFd) {
  const bus::BusConfig classic{bus::BusKind::kClassic, 1'000'000, 1'000'000};
  const bus::BusConfig fd5{bus::BusKind::kFd, 1'000'000, 5'000'000};
  // SYNC 65 + 2 x (115 + 135) + one drive and one controller event frame 2 x 135 = 835.
  auto l = bus::schedule_load(bus::drive_bus_schedule({2, true}), classic);
  EXPECT_EQ(l.nominal_bits, 835u);
  EXPECT_TRUE(l.within_85);
  // Three joints: 815 cyclic + 270 = 1085: over 85 % (and over the cycle).
  l = bus::schedule_load(bus::drive_bus_schedule({3, true}), classic);
  EXPECT_EQ(l.nominal_bits, 1085u);
  EXPECT_FALSE(l.within_85);
  // Unslotted: every drive's TPDO2 (125) and EMCY (135) and two heartbeats (65 each) at once.
  l = bus::schedule_load(bus::drive_bus_schedule({3, false}), classic);
  EXPECT_EQ(l.nominal_bits, 815u + 3u * (125u + 135u + 65u + 65u));
  // CAN FD 1 M / 5 M, 6 joints: nominal 34 x 15 frames; data 43 + 6 (93 + 113) + 2 x 113.
  l = bus::schedule_load(bus::drive_bus_schedule({6, true}), fd5);
  EXPECT_EQ(l.nominal_bits, 510u);
  EXPECT_EQ(l.data_bits, 1505u);
  EXPECT_EQ(l.busy_ns, 510'000u + 301'000u);
  EXPECT_TRUE(l.within_85);
}

TEST(BusBudget, ScheduleRejectsPeriodsThatDoNotDivideTheSyncOverflow) {
  bus::Schedule s;
  EXPECT_FALSE(s.add({8, 7, 0, 1, false}));
  EXPECT_TRUE(s.add({8, 8, 3, 1, false}));
  // Shiftable frames are tried at every phase: two frames of period 2 at phases 0 and 1 can
  // line up with a fixed frame at phase 0 in the worst alignment... not both at once.
  s.add({8, 2, 0, 1, true});
  s.add({8, 2, 1, 1, true});
  const auto l = bus::schedule_load(s, {bus::BusKind::kClassic, 1'000'000, 1'000'000});
  EXPECT_EQ(l.frames, 2u);
}
