// The lockstep rules of the bus contract (firmware/buslink/include/dservo/buslink/lockstep.hpp).
#include "dservo/buslink/lockstep.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "dservo/protocol/protocol.hpp"

namespace {

namespace bl = dservo::buslink;
namespace dp = dservo::protocol;

dp::Frame frame(uint32_t id, uint8_t len = 1, uint8_t b0 = 0) {
  dp::Frame f;
  f.id = id;
  f.len = len;
  f.data[0] = b0;
  return f;
}

std::vector<uint32_t> ids(const dp::Frame* f, std::size_t n) {
  std::vector<uint32_t> v;
  for (std::size_t i = 0; i < n; ++i) v.push_back(f[i].id);
  return v;
}

TEST(Lockstep, AControllersCycleEndsOnlyWithItsDrivesAcceptedRpdo1) {
  // CiA 301 predefined connection set: RPDO1 of node 2 is 0x202.
  EXPECT_TRUE(bl::ends_controller_cycle(frame(0x202, 6), 2, bl::CommandVerdict::kAccepted));
  EXPECT_FALSE(bl::ends_controller_cycle(frame(0x202, 6), 2, bl::CommandVerdict::kRejected));
  // The verdict is the cycle binding's: only kOk of e2e_check_bound is accepted.
  namespace dp = dservo::protocol;
  for (dp::E2EStatus st :
       {dp::E2EStatus::kRepeated, dp::E2EStatus::kLate, dp::E2EStatus::kWrongSequence,
        dp::E2EStatus::kWrongCrc, dp::E2EStatus::kWrongLength, dp::E2EStatus::kNoNewData,
        dp::E2EStatus::kInitial, dp::E2EStatus::kOkSomeLost}) {
    EXPECT_EQ(bl::command_verdict(st), bl::CommandVerdict::kRejected) << static_cast<int>(st);
  }
  EXPECT_EQ(bl::command_verdict(dp::E2EStatus::kOk), bl::CommandVerdict::kAccepted);
  EXPECT_FALSE(bl::ends_controller_cycle(frame(0x203, 6), 2, bl::CommandVerdict::kAccepted));
  EXPECT_FALSE(bl::ends_controller_cycle(frame(0x182, 8), 2, bl::CommandVerdict::kAccepted));
  EXPECT_FALSE(bl::ends_controller_cycle(frame(0x742), 2, bl::CommandVerdict::kAccepted));
}

TEST(Lockstep, TheFeedbackAControllerWaitsForIsItsDrivesTpdo1) {
  EXPECT_TRUE(bl::is_cycle_feedback(frame(0x183, 8), 3));
  EXPECT_FALSE(bl::is_cycle_feedback(frame(0x184, 8), 3));
  EXPECT_FALSE(bl::is_cycle_feedback(frame(0x283, 7), 3));
  EXPECT_FALSE(bl::is_cycle_feedback(frame(0x080, 1), 3));
}

TEST(Lockstep, SyncSlotPutsPdosAfterTheSyncAndTpdo1Last) {
  EXPECT_EQ(bl::sync_slot(frame(0x701)), bl::SyncSlot::kBeforeSync);     // heartbeat
  EXPECT_EQ(bl::sync_slot(frame(0x081, 8)), bl::SyncSlot::kBeforeSync);  // EMCY
  EXPECT_EQ(bl::sync_slot(frame(0x581, 8)), bl::SyncSlot::kBeforeSync);  // SDO answer
  EXPECT_EQ(bl::sync_slot(frame(0x281, 7)), bl::SyncSlot::kAfterSync);   // TPDO2
  EXPECT_EQ(bl::sync_slot(frame(0x181, 8)), bl::SyncSlot::kLast);        // TPDO1
}

TEST(Lockstep, CycleStartOrdersEveryDrivesBurstAroundTheSync) {
  // Drive 1 made heartbeat, TPDO2, TPDO1; drive 2 made EMCY, TPDO1, TPDO2 (out of order).
  const dp::Frame d1[] = {frame(0x701), frame(0x281, 7), frame(0x181, 8)};
  const dp::Frame d2[] = {frame(0x082, 8), frame(0x182, 8), frame(0x282, 7)};
  const bl::DriveBurst bursts[] = {{d1, 3}, {d2, 3}};
  const dp::Frame sync = frame(0x080, 1, 7);
  dp::Frame out[16];
  const std::size_t n = bl::order_cycle_start(bursts, 2, &sync, out, 16);
  EXPECT_EQ(ids(out, n), (std::vector<uint32_t>{0x701, 0x082, 0x080, 0x281, 0x181, 0x282, 0x182}));
  EXPECT_EQ(out[2].data[0], 7);  // the SYNC given, unchanged

  // Without a SYNC (a test feeding the joint directly) and with too little room.
  EXPECT_EQ(bl::order_cycle_start(bursts, 2, nullptr, out, 16), 6u);
  EXPECT_EQ(bl::order_cycle_start(bursts, 2, &sync, out, 3), 3u);
  EXPECT_EQ(ids(out, 3), (std::vector<uint32_t>{0x701, 0x082, 0x080}));
}

TEST(Lockstep, CycleGateHoldsWhatComesAfterTheEndOfACycleForTheNext) {
  bl::CycleGate<2> g;
  EXPECT_TRUE(g.admit(frame(0x641, 8)));  // the cycle is open: handed on
  g.end();
  EXPECT_TRUE(g.ended());
  EXPECT_FALSE(g.admit(frame(0x641, 8, 1)));
  EXPECT_FALSE(g.admit(frame(0x741, 1, 2)));
  EXPECT_FALSE(g.admit(frame(0x000, 2, 3)));  // a third: no room, dropped and counted
  EXPECT_EQ(g.dropped(), 1u);
  g.open();
  EXPECT_FALSE(g.ended());
  bl::FrameList<2> held;
  g.release(held);
  ASSERT_EQ(held.size(), 2u);
  EXPECT_EQ(held[0].data[0], 1);  // in the order they came
  EXPECT_EQ(held[1].data[0], 2);
  bl::FrameList<2> again;
  g.release(again);
  EXPECT_TRUE(again.empty()) << "released once";
  EXPECT_TRUE(g.admit(frame(0x641, 8)));
}

TEST(Lockstep, FrameListCountsWhatDoesNotFit) {
  bl::FrameList<2> l;
  EXPECT_TRUE(l.push(frame(1)));
  EXPECT_TRUE(l.push(frame(2)));
  EXPECT_TRUE(l.full());
  EXPECT_FALSE(l.push(frame(3)));
  EXPECT_EQ(l.dropped(), 1u);
  EXPECT_EQ(l[1].id, 2u) << "never written over";
  l.clear();
  EXPECT_TRUE(l.empty());
}

}  // namespace
