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

dp::Frame command(uint8_t drive, dp::E2ESender& tx) {
  dp::Frame f;
  dp::encode_command(drive, {0, dp::SetpointKind::kVoltage, 0}, tx, f);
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
  dp::E2ESender tx1, tx2;
  core.begin_cycle();
  EXPECT_FALSE(core.cycle_complete());
  core.on_frame(command(1, tx1));
  EXPECT_TRUE(core.cycle_ended(0));
  EXPECT_FALSE(core.cycle_complete());
  core.on_frame(command(2, tx2));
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

TEST(SimCore, AFrameAfterAControllersRpdo1WaitsForTheNextCycle) {
  SimCore core(two_joints(true));
  start_both(core);
  dp::E2ESender tx1, tx2;
  core.begin_cycle();
  EXPECT_EQ(ids(core.on_frame(sdo_read(1, 0x6041))), (std::vector<uint32_t>{0x581}))
      << "before its RPDO1: answered at once";
  core.on_frame(command(1, tx1));
  EXPECT_TRUE(core.on_frame(sdo_read(1, 0x6041)).empty()) << "after its RPDO1: held";
  EXPECT_EQ(ids(core.on_frame(sdo_read(2, 0x6041))), (std::vector<uint32_t>{0x582}))
      << "the other joint's cycle is still open";
  core.on_frame(command(2, tx2));
  core.end_cycle();
  const std::vector<uint32_t> next = ids(core.begin_cycle());
  ASSERT_FALSE(next.empty());
  EXPECT_EQ(next.back(), 0x581u) << "the held request is answered first thing in the next cycle,"
                                    " after the cycle's start";
}

TEST(SimCore, InRealTimeNothingIsHeldBack) {
  SimCore core(two_joints(false));
  start_both(core);
  dp::E2ESender tx1;
  core.begin_cycle();
  core.on_frame(command(1, tx1));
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
