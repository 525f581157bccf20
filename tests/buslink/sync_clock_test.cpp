// The cycle number from the SYNC (firmware/buslink/include/dservo/buslink/sync_clock.hpp),
// against the CiA 301 counter: 1..overflow, then 1 again.
#include "dservo/buslink/sync_clock.hpp"

#include <gtest/gtest.h>

namespace {

namespace bl = dservo::buslink;
using dservo::protocol::sync::Sync;

Sync counted(uint8_t c) {
  return Sync{true, c};
}

TEST(SyncClock, TheFirstSyncIsCycleZeroWhateverItsCounter) {
  bl::SyncClock c;
  EXPECT_FALSE(c.started());
  const auto t = c.on_sync(counted(17));
  EXPECT_TRUE(t.new_cycle);
  EXPECT_EQ(t.cycle, 0u);
  EXPECT_TRUE(c.started());
}

TEST(SyncClock, ACounterStepOfDIsDPeriodsSoLostSyncsStillCount) {
  bl::SyncClock c(240);
  c.on_sync(counted(1));
  EXPECT_EQ(c.on_sync(counted(2)).cycle, 1u);
  EXPECT_EQ(c.on_sync(counted(5)).cycle, 4u) << "two SYNCs lost";
  EXPECT_EQ(c.on_sync(counted(240)).cycle, 239u);
  EXPECT_EQ(c.on_sync(counted(1)).cycle, 240u) << "240 -> 1 is one period";
  EXPECT_EQ(c.on_sync(counted(3)).cycle, 242u);
}

TEST(SyncClock, TheCounterWrapsAtTheProducersOverflowValue) {
  bl::SyncClock c(10);
  c.on_sync(counted(9));
  EXPECT_EQ(c.on_sync(counted(2)).cycle, 3u) << "9 -> 10 -> 1 -> 2";
}

TEST(SyncClock, ARepeatedCounterIsADuplicateNotANewPeriod) {
  bl::SyncClock c;
  c.on_sync(counted(4));
  const auto d = c.on_sync(counted(4));
  EXPECT_FALSE(d.new_cycle);
  EXPECT_EQ(d.cycle, 0u);
  EXPECT_EQ(c.on_sync(counted(5)).cycle, 1u);
}

TEST(SyncClock, SyncsWithoutCounterAreOnePeriodEach) {
  bl::SyncClock c;
  c.on_sync(Sync{});
  EXPECT_EQ(c.on_sync(Sync{}).cycle, 1u);
  EXPECT_EQ(c.on_sync(counted(50)).cycle, 2u) << "the first counter after none: one period";
  EXPECT_EQ(c.on_sync(counted(52)).cycle, 4u);
  EXPECT_EQ(c.on_sync(Sync{}).cycle, 5u);
}

TEST(SyncClock, TheCycleNumberWrapsModulo2To32) {
  bl::SyncClock c(240);
  uint8_t counter = 1;
  c.on_sync(counted(counter));
  // 2^32 periods: as many steps of 239 (238 SYNCs lost each) as fit, then single periods.
  const uint64_t steps = (uint64_t{1} << 32) / 239, singles = (uint64_t{1} << 32) - steps * 239;
  uint64_t total = 0;
  for (uint64_t i = 0; i < steps; ++i) {
    counter = static_cast<uint8_t>((counter + 239 - 1) % 240 + 1);
    c.on_sync(counted(counter));
    total += 239;
  }
  for (uint64_t i = 0; i < singles; ++i) {
    counter = static_cast<uint8_t>(counter % 240 + 1);
    c.on_sync(counted(counter));
    ++total;
  }
  EXPECT_EQ(total, (uint64_t{1} << 32));
  EXPECT_EQ(c.cycle(), 0u) << "back to 0 after 2^32 periods";
}

TEST(SyncClock, ExposesTheCounterOfTheCurrentCyclesSync) {
  bl::SyncClock c(240);
  EXPECT_EQ(c.counter(), 0u) << "no SYNC yet";
  c.on_sync({true, 239});
  EXPECT_EQ(c.counter(), 239u);
  c.on_sync({true, 240});
  c.on_sync({true, 1});
  EXPECT_EQ(c.counter(), 1u);
  EXPECT_EQ(c.cycle(), 2u);
  c.on_sync({true, 1});  // duplicate
  EXPECT_EQ(c.counter(), 1u);
  c.on_sync({false, 0});
  EXPECT_EQ(c.counter(), 0u) << "a SYNC without counter binds nothing";
}

}  // namespace
