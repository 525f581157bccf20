// dservo-fw's lockstep loop stepped without a process: the runner takes the frames of an
// in-process bus one by one (SyncRunner::on_frame, finish_cycle), as an engine that
// schedules the joints itself would. Against the joint stepped directly with the same drive:
// the bus and the runner add transport only, the telemetry is the same bit for bit.
#include <gtest/gtest.h>

#include <unistd.h>

#include <string>
#include <vector>

#include "dservo/app/joint_port.hpp"
#include "dservo/app/sync_runner.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/clock.h"
#include "dservo/joint/joint.hpp"
#include "scripted_drive.hpp"
#include "textbook_joint.hpp"

namespace {

namespace dp = dservo::protocol;
namespace hal = dservo::hal;
using namespace dservo;
using D = control::FloatScalars<double>;

joint::JointConfig config() {
  return dservo::testing::textbook_config();
}

bool same(const joint::Telemetry& a, const joint::Telemetry& b) {
  return a.cycle == b.cycle && a.t_s == b.t_s && a.q_d_rad == b.q_d_rad && a.q_rad == b.q_rad &&
         a.e_rad == b.e_rad && a.v_c_V == b.v_c_V && a.node == b.node && a.phase == b.phase &&
         a.drive_state == b.drive_state && a.controlword == b.controlword &&
         a.feedback_fresh == b.feedback_fresh && a.running == b.running &&
         a.saturated == b.saturated && a.fault == b.fault;
}

TEST(SyncRunner, StepsAJointFrameByFrameWithoutAProcessAsTheJointAloneWould) {
  const std::string bus_name = "runner-test-" + std::to_string(::getpid());
  hal::OpenResult fw_bus = hal::open_bus("inproc:" + bus_name);
  hal::OpenResult drive_bus = hal::open_bus("inproc:" + bus_name);
  ASSERT_TRUE(fw_bus && drive_bus) << fw_bus.error << drive_bus.error;

  // Through the bus and the runner.
  joint::Joint<D> j;
  ASSERT_TRUE(j.init(config()).ok());
  app::JointPort<D> port(j, *fw_bus.bus, nullptr);
  hal::ManualClock clock;  // the runner's clock: never read when stepped frame by frame
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  app::RunControl ctl;
  dservo::testing::ScriptedDrive drive;

  // The same joint and drive stepped directly.
  joint::Joint<D> ref;
  ASSERT_TRUE(ref.init(config()).ok());
  dservo::testing::ScriptedDrive ref_drive;
  joint::StepOutputs ref_out;
  ref.start(ref_out);
  for (std::size_t i = 0; i < ref_out.count; ++i) ref_drive.receive(ref_out.frames[i]);
  const dp::Frame ref_boot = ref_drive.boot();  // (before the first SYNC: cycle 0 has it)

  port.start();
  buslink::FrameBridge bridge;
  const auto drive_takes_what_came = [&] {
    hal::CanFrame h;
    dp::Frame f;
    while (drive_bus.bus->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
      if (bridge.to_protocol(h, f)) drive.receive(f);
    }
  };
  drive_takes_what_came();
  {
    hal::CanFrame h;
    ASSERT_TRUE(buslink::to_hal(drive.boot(), h));
    ASSERT_EQ(drive_bus.bus->send(h, hal::Timeout::no_wait()), hal::Status::ok);
  }

  uint8_t sync_counter = 0;
  int running = 0;
  for (uint32_t k = 0; k < 1300; ++k) {
    // The SYNC producer's side: the drive's burst around the SYNC (rule 1).
    const std::vector<dp::Frame> burst = drive.produce();
    sync_counter = dp::sync::next_counter(sync_counter, dp::sync::kMaxOverflow);
    dp::Frame sync;
    dp::sync::encode_sync({true, sync_counter}, sync);
    const buslink::DriveBurst b{burst.data(), burst.size()};
    std::vector<dp::Frame> ordered(burst.size() + 1);
    ordered.resize(buslink::order_cycle_start(&b, 1, &sync, ordered.data(), ordered.size()));
    for (const dp::Frame& f : ordered) {
      hal::CanFrame h;
      ASSERT_TRUE(buslink::to_hal(f, h));
      ASSERT_EQ(drive_bus.bus->send(h, hal::Timeout::no_wait()), hal::Status::ok);
    }
    // The joint's side: every frame that came, one by one; the SYNC opens cycle k.
    bool opened = false;
    hal::CanFrame h;
    while (fw_bus.bus->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
      dp::Frame f;
      ASSERT_TRUE(port.to_protocol(h, f));
      opened = runner.on_frame(f) || opened;
    }
    ASSERT_TRUE(opened) << "cycle " << k;
    ASSERT_EQ(runner.cycle(), k);
    runner.finish_cycle(ctl);
    drive_takes_what_came();

    joint::StepInputs in;
    in.cycle = k;
    std::vector<dp::Frame> ref_frames = ref_drive.produce();
    in.sync_counter = ref_drive.sync_counter;  // the cycle produce() just made
    if (k == 0) ref_frames.insert(ref_frames.begin(), ref_boot);
    in.frames = ref_frames.data();
    in.frame_count = ref_frames.size();
    ref.step(in, ref_out);
    for (std::size_t i = 0; i < ref_out.count; ++i) ref_drive.receive(ref_out.frames[i]);

    ASSERT_EQ(port.stats().cycles, k + 1);
    const joint::StepOutputs& out = port.last_outputs();
    ASSERT_TRUE(same(out.telemetry, ref_out.telemetry)) << "cycle " << k;
    ASSERT_EQ(out.count, ref_out.count) << "cycle " << k;
    for (std::size_t i = 0; i < out.count; ++i) ASSERT_EQ(out.frames[i], ref_out.frames[i]);
    if (ref_out.telemetry.running) ++running;
    ASSERT_EQ(drive.theta_rad, ref_drive.theta_rad) << "cycle " << k;
  }
  EXPECT_EQ(j.phase(), joint::Phase::kRunning);
  EXPECT_GT(running, 1200);
  EXPECT_EQ(port.stats().running, static_cast<uint64_t>(running));
  EXPECT_NEAR(drive.theta_rad / 100.0, 0.5, 1e-3) << "at the goal";
  const joint::Counters a = j.counters(), r = ref.counters();
  EXPECT_EQ(a.commands_sent, r.commands_sent);
  EXPECT_EQ(a.frames_rejected, 0u);
  EXPECT_EQ(runner.counters().sync_seen, 1300u);
  EXPECT_EQ(port.send_failures(), 0u);
  EXPECT_EQ(port.rejected().rejected, 0u);
}

TEST(SyncRunner, AfterAStallItDrainsToTheNewestSyncAndAnswersOnlyThatCycle) {
  // Three SYNCs wait when the loop comes to read (it was stopped): it answers only the newest,
  // with that cycle's counter, and counts the two it skipped.
  const std::string bus_name = "runner-drain-" + std::to_string(::getpid());
  hal::OpenResult fw_bus = hal::open_bus("inproc:" + bus_name);
  hal::OpenResult drive_bus = hal::open_bus("inproc:" + bus_name);
  ASSERT_TRUE(fw_bus && drive_bus) << fw_bus.error << drive_bus.error;
  joint::Joint<D> j;
  ASSERT_TRUE(j.init(config()).ok());
  app::JointPort<D> port(j, *fw_bus.bus, nullptr);
  hal::PosixClock clock;
  app::SyncRunner<D> runner(port, clock, app::SyncRunnerConfig{});
  port.start();
  const auto send_sync = [&](uint8_t counter) {
    dp::Frame s;
    dp::sync::encode_sync({true, counter}, s);
    hal::CanFrame h;
    ASSERT_TRUE(buslink::to_hal(s, h));
    ASSERT_EQ(drive_bus.bus->send(h, hal::Timeout::no_wait()), hal::Status::ok);
  };
  // What the joint sent in answer: its RPDO1s (drive 1: 0x201), with their alive counters.
  const auto rpdo1_counters = [&] {
    std::vector<int> v;
    hal::CanFrame h;
    buslink::FrameBridge bridge;
    dp::Frame f;
    while (drive_bus.bus->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
      if (bridge.to_protocol(h, f) && f.id == 0x201) v.push_back(f.data[1] & 0x0F);
    }
    return v;
  };
  rpdo1_counters();  // (the boot-up)
  app::RunControl ctl;
  for (uint8_t c : {uint8_t{1}, uint8_t{2}, uint8_t{3}}) send_sync(c);
  ctl.max_cycles = 1;
  runner.run(ctl);
  EXPECT_EQ(runner.cycle(), 2u);
  EXPECT_EQ(port.stats().cycles, 1u) << "one step for three SYNCs";
  EXPECT_EQ(runner.counters().skipped_cycles, 2u);
  EXPECT_EQ(j.counters().deadline_misses, 2u) << "the summary's deadline_misses";
  EXPECT_EQ(rpdo1_counters(), (std::vector<int>{3})) << "the answer to SYNC 3 only";
  // The next cycle comes on time: nothing skipped.
  send_sync(4);
  ctl.max_cycles = 2;
  runner.run(ctl);
  EXPECT_EQ(runner.counters().skipped_cycles, 2u);
  EXPECT_EQ(rpdo1_counters(), (std::vector<int>{4}));
  // A SYNC lost on the bus (counter 6 after 4) is a cycle never answered as well.
  send_sync(6);
  ctl.max_cycles = 3;
  runner.run(ctl);
  EXPECT_EQ(runner.cycle(), 5u);
  EXPECT_EQ(runner.counters().skipped_cycles, 3u);
  EXPECT_EQ(rpdo1_counters(), (std::vector<int>{6}));
}

}  // namespace
