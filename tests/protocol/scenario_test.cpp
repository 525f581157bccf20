// The pieces together, as the controller and the drive emulation will use them: boot-up, SDO
// configuration, NMT start, CiA 402 enable through the cyclic frames, a corrupted and a lost
// command, and the loss of the controller's heartbeat. Frames go through a plain vector; no
// bus, no threads.
#include <gtest/gtest.h>

#include <vector>

#include "dservo/protocol/protocol.hpp"

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
namespace nmt = dservo::protocol::nmt;

namespace {

constexpr uint8_t kJoint = 2;
constexpr uint8_t kDrive = dp::drive_node_id(kJoint);
constexpr uint8_t kController = dp::controller_node_id(kJoint);

// A minimal drive built only from library parts.
struct Drive {
  nmt::NodeMachine node;
  dp::od::Store od;
  c4::DriveState sm;
  c4::DriveInputs in;
  dp::E2ESender tpdo1_tx;
  dp::E2ECheckerState rpdo1_rx;
  nmt::HeartbeatConsumerState hb;
  dp::Command last_cmd;
  uint32_t applied = 0;
  std::vector<dp::Frame> out;

  Drive() {
    dp::od::reset_to_defaults(od);
    dp::Frame f;
    nmt::node_boot(node);
    nmt::encode_boot_up(kDrive, f);
    out.push_back(f);
    in.voltage_present = true;
  }

  void receive(const dp::Frame& f, uint32_t now_us) {
    nmt::NmtRequest r;
    nmt::Heartbeat hbm;
    dp::Frame resp;
    if (nmt::decode_nmt(f, r) && nmt::nmt_addresses(r.node_id, kDrive)) {
      nmt::node_apply(node, r.command);
    } else if (nmt::decode_heartbeat(f, hbm)) {
      int64_t entry = 0;
      dp::od::get(od, 0x1016, 1, entry);
      nmt::heartbeat_consumer_receive(nmt::consumer_config_from_entry(static_cast<uint32_t>(entry)),
                                      hb, hbm, now_us);
    } else if (nmt::sdo_allowed(node.state) && dp::sdo::serve(kDrive, od, f, resp)) {
      out.push_back(resp);
    } else if (nmt::pdo_allowed(node.state) &&
               f.id == dp::cob_id(dp::FunctionCode::kRpdo1, kDrive)) {
      dp::Command c;
      const auto r2 =
          dp::receive_command(kDrive, dp::command_checker_config(kDrive), rpdo1_rx, f, c);
      int64_t mode = 0;
      dp::od::get(od, 0x6060, 0, mode);
      if (r2.status == dp::CodecStatus::kOk &&
          dp::setpoint_matches_mode(c.kind, static_cast<int8_t>(mode))) {
        last_cmd = c;
        ++applied;
      }
    }
  }

  void on_sync(uint32_t now_us) {
    int64_t entry = 0;
    dp::od::get(od, 0x1016, 1, entry);
    const auto ev = nmt::heartbeat_consumer_poll(
        nmt::consumer_config_from_entry(static_cast<uint32_t>(entry)), hb, now_us);
    if (ev.timeout_edge) {
      dp::emcy::Emergency e;
      e.error_code = dp::emcy::code::kHeartbeat;
      e.error_register = dp::emcy::error_register_bits(e.error_code);
      dp::Frame f;
      dp::emcy::encode_emcy(kDrive, e, f);
      out.push_back(f);
      in.fault_present = true;
    }
    in.controlword = last_cmd.controlword;
    const auto step = c4::drive_step({}, sm, in);
    in.fault_reaction_done = sm.state == c4::State::kFaultReactionActive;
    if (!nmt::pdo_allowed(node.state)) return;
    dp::Feedback fb;
    fb.position_counts = static_cast<int32_t>(now_us / 1000u);
    fb.state = step.state;
    dp::Frame f;
    dp::encode_feedback(kDrive, fb, tpdo1_tx, f);
    out.push_back(f);
  }
};

dp::sdo::Message sdo_write(Drive& d, uint16_t index, uint8_t sub, uint8_t size, uint32_t value) {
  dp::Frame rq;
  dp::sdo::encode_request(kDrive, {dp::sdo::Kind::kDownloadRequest, index, sub, size, value}, rq);
  d.out.clear();
  d.receive(rq, 0);
  dp::sdo::Message m;
  EXPECT_EQ(d.out.size(), 1u);
  if (!d.out.empty()) dp::sdo::decode_response(kDrive, d.out[0], m);
  return m;
}

}  // namespace

TEST(Scenario, ControllerBringsUpADriveRunsCyclesAndDetectsAHeartbeatLoss) {
  Drive d;
  nmt::Heartbeat boot;
  ASSERT_TRUE(nmt::decode_heartbeat(d.out.at(0), boot));
  EXPECT_EQ(boot.node_id, kDrive);
  EXPECT_EQ(boot.state, nmt::NodeState::kInitialising);

  // Configuration by SDO in Pre-operational.
  EXPECT_EQ(sdo_write(d, 0x6060, 0, 1, 0xFF).kind, dp::sdo::Kind::kDownloadResponse);  // -1
  EXPECT_EQ(sdo_write(d, 0x1016, 1, 4, nmt::consumer_entry(kController, 5)).kind,
            dp::sdo::Kind::kDownloadResponse);
  EXPECT_EQ(sdo_write(d, 0x6060, 0, 1, 4).data, dp::sdo::abort_code::kValueRange);

  dp::Frame f;
  nmt::encode_nmt({nmt::Command::kStart, kDrive}, f);
  d.receive(f, 0);
  ASSERT_EQ(d.node.state, nmt::NodeState::kOperational);

  // Controller side.
  dp::E2ESender cmd_tx;
  dp::E2ECheckerState fb_rx;
  const auto fb_cfg = dp::feedback_checker_config(kDrive);
  uint16_t cw = 0;
  c4::State seen = c4::State::kNotReadyToSwitchOn;
  uint32_t delivered = 0;
  uint32_t now_us = 0;
  for (int cycle = 1; cycle <= 20; ++cycle, now_us += 1000u) {
    if (cycle <= 12) {  // the controller's heartbeat stops after cycle 12
      nmt::encode_heartbeat(kController, nmt::NodeState::kOperational, f);
      d.receive(f, now_us);
    }
    d.out.clear();
    d.on_sync(now_us);
    for (const dp::Frame& tx : d.out) {
      dp::Feedback fb;
      if (dp::receive_feedback(kDrive, fb_cfg, fb_rx, tx, fb).status == dp::CodecStatus::kOk) {
        seen = fb.state;
        ++delivered;
      }
    }
    cw = c4::controlword_toward_operation_enabled(seen, cw);
    dp::Frame cmd;
    dp::encode_command(kDrive, {cw, dp::SetpointKind::kVoltage, 1500}, cmd_tx, cmd);
    if (cycle == 8) cmd.data[4] ^= 0x01;  // corrupted on the bus
    if (cycle == 11) continue;            // lost
    d.receive(cmd, now_us);
    if (cycle == 7) {
      EXPECT_EQ(d.sm.state, c4::State::kOperationEnabled);
    }
  }
  EXPECT_EQ(delivered, 19u);  // every feedback frame but the first (kInitial)
  EXPECT_EQ(d.rpdo1_rx.counters.wrong_crc, 1u);
  EXPECT_EQ(d.rpdo1_rx.counters.lost_frames, 2u);  // the corrupted and the lost one
  EXPECT_EQ(d.rpdo1_rx.counters.ok_some_lost, 2u);
  EXPECT_EQ(d.applied, 17u);  // 20 sent: not the first (kInitial), the corrupted, the lost
  EXPECT_EQ(d.last_cmd.setpoint_raw, 1500);
  // Heartbeat timeout (5 ms after cycle 12): EMCY 0x8130 and the drive ends in Fault.
  EXPECT_EQ(d.hb.timeouts, 1u);
  EXPECT_EQ(d.sm.state, c4::State::kFault);
}
