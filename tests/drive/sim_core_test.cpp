// SimCore, the simulator's cycle logic, run with no bus, no socket, no thread and no clock: the
// test plays the controllers, frame by frame, as an in-process engine would. Checks the bus
// contract of firmware/buslink/include/dservo/buslink/lockstep.hpp as the simulator keeps it.
#include "dservo/sim/sim_core.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "dservo/protocol/protocol.hpp"
#include "dservo/sim/model.hpp"

namespace {

namespace dp = dservo::protocol;
using dservo::sim::SimCore;
using dservo::sim::SimCoreConfig;

SimCoreConfig two_joints(bool hold_back) {
  SimCoreConfig c;
  c.model =
      dservo::sim::load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/textbook-2link.yaml");
  c.joints = {1, 2};
  c.period_s = 0.001;
  c.hold_back = hold_back;
  return c;
}

std::vector<uint32_t> ids(const SimCore::Frames& f) {
  std::vector<uint32_t> v;
  for (const dp::Frame& x : f) v.push_back(x.id);
  return v;
}

dp::Frame nmt(dp::nmt::Command c, uint8_t node) {
  dp::Frame f;
  dp::nmt::encode_nmt({c, node}, f);
  return f;
}

dp::Frame heartbeat(uint8_t node) {
  dp::Frame f;
  dp::nmt::encode_heartbeat(node, dp::nmt::NodeState::kPreOperational, f);
  return f;
}

// The controller's RPDO1 answering the core's current cycle (bound to its SYNC counter), or the
// cycle of another SYNC counter.
dp::Frame command(uint8_t drive, const SimCore& core, int16_t raw = 0) {
  dp::Frame f;
  dp::encode_command_bound(drive, {0, dp::SetpointKind::kVoltage, raw}, core.sync_counter(), f);
  return f;
}
dp::Frame command_for(uint8_t drive, uint8_t sync_counter) {
  dp::Frame f;
  dp::encode_command_bound(drive, {0, dp::SetpointKind::kVoltage, 0}, sync_counter, f);
  return f;
}

dp::Frame sdo_read(uint8_t drive, uint16_t index) {
  dp::Frame f;
  dp::sdo::encode_request(drive, {dp::sdo::Kind::kUploadRequest, index, 0, 0, 0}, f);
  return f;
}

// Both drives booted, seen by their controllers, started: every cycle has PDOs.
void start_both(SimCore& core) {
  core.boot();
  for (uint8_t j : {uint8_t{1}, uint8_t{2}}) core.on_frame(heartbeat(dp::controller_node_id(j)));
  core.on_frame(nmt(dp::nmt::Command::kStart, 0));  // all nodes
}

TEST(SimCore, BootsEveryDriveAndWaitsForEveryController) {
  SimCore core(two_joints(true));
  EXPECT_EQ(ids(core.boot()), (std::vector<uint32_t>{0x701, 0x702}));
  EXPECT_FALSE(core.controllers_seen());
  EXPECT_TRUE(core.on_frame(heartbeat(0x42)).empty());
  EXPECT_TRUE(core.controller_seen(1));
  EXPECT_FALSE(core.controller_seen(0));
  core.on_frame(heartbeat(0x41));
  EXPECT_TRUE(core.controllers_seen());
  EXPECT_EQ(ids(core.announce()), (std::vector<uint32_t>{0x701, 0x702}));
}

TEST(SimCore, ACycleStartsWithNonPdosThenTheSyncThenEachDrivesPdosTpdo1Last) {
  SimCore core(two_joints(true));
  start_both(core);
  const SimCore::Frames& f = core.begin_cycle();
  // Heartbeats (first cycle: due) before the SYNC; per drive TPDO2 (after NMT Start), TPDO1.
  EXPECT_EQ(ids(f), (std::vector<uint32_t>{0x701, 0x702, 0x080, 0x281, 0x181, 0x282, 0x182}));
  EXPECT_EQ(f[2].len, 1u);
  EXPECT_EQ(f[2].data[0], 1u) << "cycle 0 has SYNC counter 1";
  EXPECT_EQ(core.cycle(), 0u);
}

TEST(SimCore, TheCycleIsCompleteWhenEveryControllersRpdo1IsIn) {
  SimCore core(two_joints(true));
  start_both(core);
  core.begin_cycle();
  EXPECT_FALSE(core.cycle_complete());
  core.on_frame(command(1, core));
  EXPECT_TRUE(core.cycle_ended(0));
  EXPECT_FALSE(core.cycle_complete());
  core.on_frame(command(2, core));
  EXPECT_TRUE(core.cycle_complete());
  const SimCore::CycleEnd& e = core.end_cycle();
  EXPECT_EQ(e.cycle, 0u);
  ASSERT_EQ(e.row_count, 2u);
  EXPECT_EQ(e.rows[0].joint, 1);
  EXPECT_EQ(e.rows[1].joint, 2);
  EXPECT_DOUBLE_EQ(e.rows[0].t_s, 0.001);
  EXPECT_EQ(core.cycle(), 1u);
  core.begin_cycle();
  EXPECT_FALSE(core.cycle_ended(0)) << "a new cycle is open";
}

TEST(SimCore, OnlyAValidRpdo1OfTheCycleEndsAJointsCycle) {
  SimCore core(two_joints(true));
  start_both(core);
  core.begin_cycle();
  const uint8_t s0 = core.sync_counter();
  dp::Frame corrupted = command(1, core, 500);
  corrupted.data[5] ^= 0x01;
  core.on_frame(corrupted);
  EXPECT_FALSE(core.cycle_ended(0)) << "wrong CRC";
  core.on_frame(command_for(1, dp::sync::next_counter(s0, 240)));
  EXPECT_FALSE(core.cycle_ended(0)) << "a counter ahead of the cycle";
  const dp::Frame good = command(1, core, 500);
  core.on_frame(good);
  EXPECT_TRUE(core.cycle_ended(0)) << "the cycle's own frame";
  core.on_frame(command(2, core));
  ASSERT_TRUE(core.cycle_complete());
  core.end_cycle();

  // Cycle 1: the duplicate of cycle 0's frame arrives first (held back, then handed over):
  // late, it does not end cycle 1 of joint 1.
  core.begin_cycle();
  core.on_frame(good);
  EXPECT_FALSE(core.cycle_ended(0)) << "late: the counter of cycle 0";
  core.on_frame(command(2, core));
  const dp::Frame g1 = command(1, core, 700);
  core.on_frame(g1);
  EXPECT_TRUE(core.cycle_ended(0));
  core.on_frame(g1);  // duplicated on the bus: held back for cycle 2 (rule 4), then late there
  EXPECT_TRUE(core.cycle_complete());
  core.end_cycle();
  core.begin_cycle();
  EXPECT_FALSE(core.cycle_ended(0)) << "a duplicate of cycle 1's frame never ends cycle 2";
  const auto& r = core.drive(0).counters().rejected;
  EXPECT_EQ(r.e2e_wrong_crc, 1u);
  EXPECT_EQ(r.e2e_wrong_sequence, 1u);
  EXPECT_EQ(r.e2e_late, 2u);
  EXPECT_EQ(core.drive(0).counters().commands_accepted, 2u);
}

TEST(SimCore, ACycleWithoutItsValidRpdo1IsStaleAtTheDrive) {
  // The command applied over a cycle is that cycle's or none: a late frame never moves the plant.
  SimCore core(two_joints(true));
  start_both(core);
  // Bring joint 1's drive to Operation enabled with its own commands, and past the 30 ms
  // release delay of its brake (textbook-2link.yaml), over which the drive keeps 0 V.
  namespace c4 = dp::cia402;
  uint16_t cw = 0;
  for (int k = 0; k < 8 + 30; ++k) {
    core.begin_cycle();
    cw = c4::controlword_toward_operation_enabled(core.drive(0).state(), cw);
    dp::Frame f;
    dp::encode_command_bound(1, {cw, dp::SetpointKind::kVoltage, 0}, core.sync_counter(), f);
    core.on_frame(f);
    core.on_frame(command(2, core));
    core.end_cycle();
  }
  ASSERT_EQ(core.drive(0).state(), c4::State::kOperationEnabled);
  core.begin_cycle();
  dp::Frame f3;
  dp::encode_command_bound(1, {cw, dp::SetpointKind::kVoltage, 3000}, core.sync_counter(), f3);
  core.on_frame(f3);
  core.on_frame(command(2, core));
  EXPECT_NEAR(core.end_cycle().rows[0].v_c_V, 3.0, 1e-6);
  dp::Frame late5;  // 5 V bound to the cycle that just ended: it arrives one cycle late
  dp::encode_command_bound(1, {cw, dp::SetpointKind::kVoltage, 5000}, core.sync_counter(), late5);
  core.begin_cycle();
  core.on_frame(late5);
  core.on_frame(command(2, core));
  EXPECT_FALSE(core.cycle_complete()) << "joint 1 has no command of this cycle";
  // (the scheduler gives up at its deadline; the drive holds the last accepted command for
  // hold_stale_cycles = 1 cycle: 3 V, never the late 5 V)
  EXPECT_NEAR(core.end_cycle().rows[0].v_c_V, 3.0, 1e-6);
  core.begin_cycle();
  core.on_frame(command(2, core));
  EXPECT_DOUBLE_EQ(core.end_cycle().rows[0].v_c_V, 0.0) << "then 0 V";
  EXPECT_EQ(core.drive(0).counters().rejected.e2e_late, 1u);
}

TEST(SimCore, AFrameAfterAControllersRpdo1WaitsForTheNextCycle) {
  SimCore core(two_joints(true));
  start_both(core);
  core.begin_cycle();
  EXPECT_EQ(ids(core.on_frame(sdo_read(1, 0x6041))), (std::vector<uint32_t>{0x581}))
      << "before its RPDO1: answered at once";
  core.on_frame(command(1, core));
  EXPECT_TRUE(core.on_frame(sdo_read(1, 0x6041)).empty()) << "after its RPDO1: held";
  EXPECT_EQ(ids(core.on_frame(sdo_read(2, 0x6041))), (std::vector<uint32_t>{0x582}))
      << "the other joint's cycle is still open";
  core.on_frame(command(2, core));
  core.end_cycle();
  const std::vector<uint32_t> next = ids(core.begin_cycle());
  ASSERT_FALSE(next.empty());
  EXPECT_EQ(next.back(), 0x581u) << "the held request is answered first thing in the next cycle,"
                                    " after the cycle's start";
}

TEST(SimCore, InRealTimeNothingIsHeldBack) {
  SimCore core(two_joints(false));
  start_both(core);
  core.begin_cycle();
  core.on_frame(command(1, core));
  EXPECT_EQ(ids(core.on_frame(sdo_read(1, 0x6041))), (std::vector<uint32_t>{0x581}));
}

TEST(SimCore, HeldJointsAreTheOnesNotDriven) {
  SimCoreConfig c = two_joints(true);
  c.joints = {2};
  SimCore core(c);
  EXPECT_EQ(core.held_joints(), (std::vector<int>{1}));
  EXPECT_EQ(core.drive_count(), 1u);
  EXPECT_EQ(core.joint(0), 2);
  EXPECT_TRUE(core.on_frame(sdo_read(1, 0x6041)).empty()) << "no drive for joint 1";
}

}  // namespace
