// dservo-fw's runners when the bus side goes away, in virtual time (hal::ManualClock): a SYNC
// producer that stops is a fault after supervision.sync_lost_periods periods of the clock,
// in lockstep too (the runner never waits forever once the SYNCs have started); before the
// first SYNC the node waits; a bus that reports itself disconnected is a fault at once. Each
// ends the loop with the joint's fault latched (STO) in the cycle after the last.
#include <gtest/gtest.h>

#include <atomic>
#include <deque>

#include "dservo/app/joint_port.hpp"
#include "dservo/app/sync_runner.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/clock.h"
#include "dservo/joint/joint.hpp"
#include "textbook_joint.hpp"

namespace {

namespace dp = dservo::protocol;
namespace hal = dservo::hal;
using namespace dservo;
using D = control::FloatScalars<double>;

// A bus that hands out its queued frames (each 1 ms after the one before on the clock), then
// either goes quiet (a receive waits out its timeout on the clock) or reports itself
// disconnected. It can stop the run once the clock passes `stop_after_ns`.
class ScriptedBus final : public hal::CanBus {
 public:
  explicit ScriptedBus(hal::ManualClock& clock) : clock_(clock) {}
  std::deque<hal::CanFrame> queue;
  bool disconnect_when_empty = false;
  std::atomic<bool>* stop = nullptr;
  hal::TimeNs stop_after_ns = 0;
  uint64_t sent = 0;
  int64_t per_frame_ns = 1'000'000;  // the clock's advance per frame handed out

  int64_t stall_on_send_ns = 0;  // the node itself stalls this long in every send
  bool timed = false;            // frames at their times on the clock (receive above)
  uint64_t handed = 0;

  hal::Status send(const hal::CanFrame&, hal::Timeout) noexcept override {
    clock_.advance_ns(stall_on_send_ns);
    ++sent;
    return hal::Status::ok;
  }
  hal::Status receive(hal::CanFrame& f, hal::Timeout t) noexcept override {
    if (timed && !queue.empty()) {
      // Frame i is on the bus at (i + 1) x per_frame_ns: a receive waits for it only as long
      // as its timeout allows.
      const hal::TimeNs due = (handed + 1) * static_cast<hal::TimeNs>(per_frame_ns);
      const int64_t wait = due > clock_.now_ns() ? hal::elapsed_ns(due, clock_.now_ns()) : 0;
      if (!t.is_forever() && wait > t.ns) {
        clock_.advance_ns(t.ns);
        return hal::Status::timeout;
      }
      clock_.advance_ns(wait);
      f = queue.front();
      queue.pop_front();
      ++handed;
      return hal::Status::ok;
    }
    if (!queue.empty()) {
      clock_.advance_ns(per_frame_ns);
      f = queue.front();
      queue.pop_front();
      return hal::Status::ok;
    }
    if (disconnect_when_empty) return hal::Status::disconnected;
    clock_.advance_ns(t.is_forever() ? 1'000'000'000 : t.ns);
    if (stop != nullptr && clock_.now_ns() >= stop_after_ns) stop->store(true);
    return hal::Status::timeout;
  }
  hal::Status set_filters(const hal::CanFilterTable&) noexcept override { return hal::Status::ok; }
  hal::CanBusState state() const noexcept override { return hal::CanBusState::error_active; }
  hal::CanErrorCounters counters() const noexcept override { return {}; }
  bool fd_enabled() const noexcept override { return false; }
  const char* name() const noexcept override { return "scripted"; }

 private:
  hal::ManualClock& clock_;
};

void queue_syncs(ScriptedBus& bus, int n) {
  uint8_t counter = 0;
  for (int i = 0; i < n; ++i) {
    counter = dp::sync::next_counter(counter, dp::sync::kMaxOverflow);
    dp::Frame s;
    dp::sync::encode_sync({true, counter}, s);
    hal::CanFrame h;
    ASSERT_TRUE(buslink::to_hal(s, h));
    bus.queue.push_back(h);
  }
}

joint::JointConfig config() {
  joint::JointConfig c = dservo::testing::textbook_config();
  c.supervision.sync_lost_periods = 50;  // 50 ms at 1 ms
  return c;
}

// Every test's node: the textbook joint (config() above) initialised and started, its boot-up
// sent on a scripted bus in virtual time. A test then queues the bus's frames (start() only
// sends, so their order does not matter) and runs a runner on `port`.
class RunnerLoss : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(j.init(config()).ok());
    port.start();
  }

  // The run control of a runner that would wait on forever: the bus stops it once the clock
  // passes `stop_after_ns`.
  app::RunControl stopped_at_ns(hal::TimeNs stop_after_ns) {
    bus.stop = &stop;
    bus.stop_after_ns = stop_after_ns;
    app::RunControl ctl;
    ctl.stop = &stop;
    return ctl;
  }

  hal::ManualClock clock;
  ScriptedBus bus{clock};
  std::atomic<bool> stop{false};
  joint::Joint<D> j;
  app::JointPort<D> port{j, bus, nullptr};
};

TEST_F(RunnerLoss, NoSyncForTheConfiguredPeriodsOfTheClockIsSyncLost) {
  queue_syncs(bus, 5);
  const app::RunControl ctl = stopped_at_ns(10'000'000'000);  // a runner that waits on forever is stopped at 10 s
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  const app::RunEnd end = runner.run(ctl);
  EXPECT_EQ(end, app::RunEnd::kSyncLost);
  // The last SYNC came at 5 ms; the loss is declared at exactly 50 periods after it.
  EXPECT_EQ(clock.now_ns(), 5'000'000 + 50'000'000);
  EXPECT_EQ(j.fault(), joint::FaultKind::kSyncLost);
  EXPECT_EQ(j.phase(), joint::Phase::kFault);
  const joint::Counters n = j.counters();
  EXPECT_EQ(n.fault_first_cycle[static_cast<std::size_t>(joint::FaultKind::kSyncLost)],
            runner.cycle() + 1);
  EXPECT_EQ(port.last_outputs().telemetry.fault, joint::FaultKind::kSyncLost);
}

TEST_F(RunnerLoss, BeforeTheFirstSyncTheNodeWaits) {
  const app::RunControl ctl = stopped_at_ns(2'000'000'000);  // 2 s of the clock, 40x the SYNC timeout
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  EXPECT_EQ(runner.run(ctl), app::RunEnd::kStopped);
  EXPECT_GE(clock.now_ns(), 2'000'000'000);
  EXPECT_EQ(j.fault(), joint::FaultKind::kNone);
}

TEST_F(RunnerLoss, ADisconnectedBusIsBusLostAtOnce) {
  queue_syncs(bus, 3);
  bus.disconnect_when_empty = true;
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  EXPECT_EQ(runner.run(app::RunControl{}), app::RunEnd::kBusLost);
  EXPECT_EQ(clock.now_ns(), 3'000'000);  // no wait after the last frame
  EXPECT_EQ(j.fault(), joint::FaultKind::kBusLost);
  EXPECT_EQ(j.counters().fault_first_cycle[static_cast<std::size_t>(joint::FaultKind::kBusLost)],
            3u);
}

// Realtime runs the same loop on the SYNC, with a short wait for feedback: the cycle is the
// SYNC count (not the clock's periods), every stepped SYNC has its SYNC-to-command time
// measured, and no SYNC for 50 periods of the clock is sync_lost in the cycle after the last.
TEST_F(RunnerLoss, RealtimeStepsOnTheSyncAndMeasuresSyncToCommand) {
  bus.per_frame_ns = 3'000'000;  // a SYNC every 3 ms of the clock: the cycle counts SYNCs
  bus.timed = true;
  queue_syncs(bus, 3);
  const app::RunControl ctl = stopped_at_ns(10'000'000'000);
  app::SyncRunnerConfig rc;
  rc.feedback_wait_ms = 0.5;
  rc.measure_latency = true;
  app::SyncRunner<D> runner(port, clock, rc);
  EXPECT_EQ(runner.run(ctl), app::RunEnd::kSyncLost);
  EXPECT_EQ(runner.cycle(), 2u);  // three SYNCs: cycles 0, 1, 2
  EXPECT_EQ(runner.sync_to_command().samples(), 3u);
  EXPECT_LE(runner.sync_to_command().max_ns(), 500'000);  // within the bounded wait
  EXPECT_EQ(clock.now_ns(), 9'000'000 + 50'000'000);
  EXPECT_EQ(j.fault(), joint::FaultKind::kSyncLost);
  EXPECT_EQ(j.counters().fault_first_cycle[static_cast<std::size_t>(joint::FaultKind::kSyncLost)],
            3u);
}

// Lockstep measures nothing on the clock for its steps.
TEST_F(RunnerLoss, LockstepMeasuresNoLatency) {
  queue_syncs(bus, 3);
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  EXPECT_EQ(runner.run(app::RunControl{}), app::RunEnd::kSyncLost);
  EXPECT_EQ(runner.sync_to_command().samples(), 0u);
}

// A node that was itself stalled past the timeout (here: in each of its sends) takes the
// SYNCs that came meanwhile before it judges the SYNC lost (answering the newest of them).
TEST_F(RunnerLoss, AStalledNodeTakesTheQueuedSyncsFirst) {
  bus.per_frame_ns = 0;
  queue_syncs(bus, 5);
  const uint64_t sent_at_start = bus.sent;
  bus.stall_on_send_ns = 60'000'000;  // > the 50 ms SYNC timeout
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  EXPECT_EQ(runner.run(app::RunControl{}), app::RunEnd::kSyncLost);
  EXPECT_GT(bus.sent, sent_at_start);  // the stalls happened
  EXPECT_EQ(runner.counters().sync_seen, 5u);
  // Every queued SYNC was taken before the loss: it latches in the cycle after the newest.
  EXPECT_EQ(runner.cycle(), 4u);
  EXPECT_EQ(j.counters().fault_first_cycle[static_cast<std::size_t>(joint::FaultKind::kSyncLost)],
            5u);
}

}  // namespace
