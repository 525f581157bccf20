#include <gtest/gtest.h>

#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"

namespace dservo::hal {
namespace {

constexpr std::int64_t kPeriodNs = 1'000'000;         // 1 kHz
constexpr TimeNs kNearWrap = ~TimeNs{0} - 2'500'000;  // 2.5 ms before the counter wraps

TEST(WrapSafeTime, DifferencesAcrossTheWrapPointAreSmallAndSigned) {
  const TimeNs before = ~TimeNs{0} - 99;  // 100 ns before wrap
  const TimeNs after = add_ns(before, 250);
  EXPECT_LT(after, before) << "the raw counter wrapped";
  EXPECT_EQ(elapsed_ns(after, before), 250);
  EXPECT_EQ(elapsed_ns(before, after), -250);
  EXPECT_TRUE(time_reached(after, before));
  EXPECT_FALSE(time_reached(before, after));
  EXPECT_EQ(elapsed_ns(0, ~TimeNs{0}), 1);
  EXPECT_EQ(elapsed_ns(TimeNs{1} << 63, 0), INT64_MIN);
}

TEST(ManualClock, SleepJumpsToTheDeadlinePlusLatencyAndNeverBack) {
  ManualClock clock(1000);
  clock.sleep_until(5000);
  EXPECT_EQ(clock.now_ns(), 5000u);
  clock.set_wake_latency_ns(30);
  clock.sleep_until(6000);
  EXPECT_EQ(clock.now_ns(), 6030u);
  clock.sleep_until(6000);  // already passed: returns at once
  EXPECT_EQ(clock.now_ns(), 6030u);
}

TEST(PeriodicTimer, OnTimeWakeUpsFollowTheGridWithoutOverruns) {
  ManualClock clock(0);
  clock.set_wake_latency_ns(20'000);
  PeriodicTimer timer(clock, kPeriodNs);
  timer.start();
  for (int i = 0; i < 100; ++i) {
    const TimerTick t = timer.wait();
    EXPECT_EQ(t.deadline_ns, static_cast<TimeNs>(i + 1) * kPeriodNs);
    EXPECT_EQ(t.latency_ns, 20'000);
    EXPECT_EQ(t.missed, 0u);
    clock.advance_ns(300'000);  // the loop body
  }
  EXPECT_EQ(timer.overruns(), 0u);
  EXPECT_EQ(timer.latency().samples(), 100u);
  EXPECT_EQ(timer.latency().min_ns(), 20'000);
  EXPECT_EQ(timer.latency().max_ns(), 20'000);
  EXPECT_DOUBLE_EQ(timer.latency().mean_ns(), 20'000.0);
}

TEST(PeriodicTimer, SkipMissedCountsMissedDeadlinesAndKeepsThePhase) {
  ManualClock clock(0);
  PeriodicTimer timer(clock, kPeriodNs, OverrunPolicy::skip_missed);
  timer.start();  // first deadline 1 ms
  timer.wait();
  clock.advance_ns(3'400'000);  // loop body overran: now 4.4 ms, deadlines 2, 3, 4 ms passed
  const TimerTick t = timer.wait();
  EXPECT_EQ(t.deadline_ns, 2'000'000u);
  EXPECT_EQ(t.missed, 2u) << "deadlines 3 and 4 ms went by unserved";
  EXPECT_EQ(timer.overruns(), 2u);
  EXPECT_EQ(timer.next_deadline_ns(), 5'000'000u) << "stays on the 1 ms grid";
  const TimerTick n = timer.wait();
  EXPECT_EQ(n.deadline_ns, 5'000'000u);
  EXPECT_EQ(n.missed, 0u);
}

TEST(PeriodicTimer, ReanchorMovesTheGridToTheLateWakeUp) {
  ManualClock clock(0);
  PeriodicTimer timer(clock, kPeriodNs, OverrunPolicy::reanchor);
  timer.start();
  timer.wait();
  clock.advance_ns(3'400'000);
  const TimerTick t = timer.wait();
  EXPECT_EQ(t.missed, 2u);
  EXPECT_EQ(timer.next_deadline_ns(), 4'400'000u + kPeriodNs);
}

TEST(PeriodicTimer, LateWakeUpShorterThanAPeriodIsNoOverrun) {
  ManualClock clock(0);
  clock.set_wake_latency_ns(999'999);
  PeriodicTimer timer(clock, kPeriodNs);
  timer.start();
  const TimerTick t = timer.wait();
  EXPECT_EQ(t.missed, 0u);
  EXPECT_EQ(timer.next_deadline_ns(), 2'000'000u);
}

TEST(PeriodicTimer, CountsOverrunsCorrectlyAcrossTheClockWrap) {
  ManualClock clock(kNearWrap);
  PeriodicTimer timer(clock, kPeriodNs);
  timer.start();
  std::uint64_t served = 0;
  for (int i = 0; i < 6; ++i) {
    const TimerTick t = timer.wait();
    EXPECT_EQ(elapsed_ns(t.deadline_ns, kNearWrap),
              static_cast<std::int64_t>(served + 1) * kPeriodNs);
    served += 1 + t.missed;
    if (i == 2) clock.advance_ns(2'500'000);  // overrun right across the wrap
  }
  EXPECT_LT(clock.now_ns(), kNearWrap) << "the test really crossed the wrap";
  EXPECT_EQ(timer.overruns(), 1u) << "woke 1.5 ms late: one deadline missed";
  EXPECT_EQ(timer.latency().max_ns(), 2'500'000 - kPeriodNs);
}

TEST(LatencyStats, HistogramQuantilesAreUpperBounds) {
  LatencyStats s(10'000);
  for (int i = 0; i < 90; ++i) s.add(5'000);  // bucket 0
  for (int i = 0; i < 9; ++i) s.add(25'000);  // bucket 2
  s.add(2'000'000);                           // overflow bucket
  EXPECT_EQ(s.samples(), 100u);
  EXPECT_EQ(s.quantile_upper_ns(0.5), 10'000);
  EXPECT_EQ(s.quantile_upper_ns(0.99), 30'000);
  EXPECT_EQ(s.quantile_upper_ns(1.0), 2'000'000);
  EXPECT_EQ(s.bucket(LatencyStats::kBuckets - 1), 1u);
  s.reset();
  EXPECT_EQ(s.samples(), 0u);
  EXPECT_EQ(s.max_ns(), 0);
}

}  // namespace
}  // namespace dservo::hal
