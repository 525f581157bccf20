// A commanded joint (JointConfig::commanded): the joint controller with its drive (the scripted
// drive: a motor integrated exactly over each period) commanded over the system bus by a
// scripted supervisor that speaks only the protocol (firmware/protocol system.hpp), with the
// system-bus frames on the same bus as the drive's (a one-bus system: the joint routes by id).
//
// What it shows: the drive is enabled only when the supervisor enables the controller, and the
// loop then holds where the joint is (the configured trajectory is not followed); a PP move
// arrives and reports target reached; a lost supervisor heartbeat stops and holds with EMCY
// 0x8130; Disable operation stops and turns the torque off, Enable operation brings it back
// holding; a drive fault is reset through the controlword and the joint starts again from
// where it is, never stepping back to a trajectory.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/sdo.hpp"
#include "joint_rig.hpp"
#include "textbook_joint.hpp"

namespace dservo::joint {
namespace {

namespace sys = dservo::protocol::system;
namespace cw = dservo::protocol::cia402::cw;
constexpr uint8_t kNode = 0x41;

JointConfig commanded_config() {
  JointConfig c = testing::textbook_config();
  c.commanded = true;
  c.command.stop_jerk_rad_s3 = 50;
  c.command.slot_period = 1;  // status every SYNC: the test reads it each cycle
  return c;
}

struct CommandedRig {
  Rig<> rig;
  dp::E2ESender cmd_tx{}, sp_tx{};
  dp::E2ECheckerState status_rx{};
  sys::Status status{};
  bool have_status = false;
  uint8_t setpoint_id = 0;
  uint32_t hb_every = 50;  // supervisor heartbeat period in cycles (0: none)
  std::vector<dp::sdo::Message> sdo_answers;  // the controller's SDO answers, in order
  bool position_reported = false;             // a TPDO2 in the last step
  std::vector<dp::Frame> system_log;          // every system-bus frame the controller sent

  explicit CommandedRig(const JointConfig& c = commanded_config()) : rig(c) {
    sys::e2e_expect_counter_zero(status_rx);
  }
  dp::Frame command(uint16_t word, int8_t mode, uint8_t start = 0) {
    dp::Frame f;
    EXPECT_EQ(sys::encode_command(kNode, {word, mode, start, setpoint_id}, cmd_tx, f), dp::CodecStatus::kOk);
    return f;
  }
  dp::Frame setpoint(double target_rad, uint16_t duration_ms) {
    dp::Frame f;
    EXPECT_EQ(sys::encode_setpoint(kNode, {setpoint_id, sys::position_to_raw(target_rad).raw, duration_ms}, sp_tx, f),
              dp::CodecStatus::kOk);
    return f;
  }
  void step(std::vector<dp::Frame> extra = {}) {
    std::vector<dp::Frame> frames = rig.drive.produce();
    if (hb_every > 0 && rig.cycle % hb_every == 0) {
      dp::Frame h;
      dp::nmt::encode_heartbeat(sys::kSupervisorNodeId, dp::nmt::NodeState::kOperational, h);
      frames.push_back(h);
    }
    frames.insert(frames.end(), extra.begin(), extra.end());
    rig.step(frames);
    position_reported = false;
    for (std::size_t i = 0; i < rig.out.system_count; ++i) {
      const dp::Frame& f = rig.out.system_frames[i];
      system_log.push_back(f);
      dp::sdo::Message m;
      if (dp::sdo::decode_response(kNode, f, m) == dp::sdo::DecodeStatus::kOk) sdo_answers.push_back(m);
      if (f.id == sys::system_cob_id(sys::kCobPosition, kNode)) position_reported = true;
    }
    for (std::size_t i = 0; i < rig.out.system_count; ++i) {
      sys::Status s;
      const auto r = sys::receive_status(kNode, sys::status_checker_config(kNode), status_rx, rig.out.system_frames[i], s);
      if (r.status == dp::CodecStatus::kOk) {
        status = s;
        have_status = true;
      }
    }
  }
  // One SDO request to the controller, and its answer (in the step that carries it).
  dp::sdo::Message sdo(dp::sdo::Kind kind, uint16_t index, uint8_t sub, uint32_t data = 0, uint8_t size = 4) {
    dp::sdo::Message m;
    m.kind = kind;
    m.index = index;
    m.subindex = sub;
    m.size = kind == dp::sdo::Kind::kDownloadRequest ? size : 0;
    m.data = data;
    dp::Frame f;
    EXPECT_TRUE(dp::sdo::encode_request(kNode, m, f));
    const std::size_t before = sdo_answers.size();
    step({f});
    EXPECT_EQ(sdo_answers.size(), before + 1) << "one answer, in the own slot of the SYNC after the request";
    EXPECT_FALSE(position_reported) << "the answer goes out in TPDO2's place";
    return sdo_answers.size() > before ? sdo_answers.back() : dp::sdo::Message{};
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) step();
  }
  void enable(int8_t mode) {
    step({command(cw::kCmdShutdown, mode)});
    step({command(cw::kCmdSwitchOn, mode)});
    step({command(cw::kCmdEnableOperation, mode)});
    for (int i = 0; i < 50 && rig.joint.phase() != Phase::kRunning; ++i) step();
  }
  // Enabled in PP, then a move to q_rad in duration_ms begun (set-point id 1).
  void enabled_and_moving_to(double q, uint16_t duration_ms) {
    run(10);
    enable(1);
    setpoint_id = 1;
    step({setpoint(q, duration_ms)});
    step({command(cw::kCmdEnableOperation | cw::kNewSetpoint, 1)});
  }
  double q_rad() const { return rig.drive.theta_rad / 100.0; }
  bool drive_enabled_seen() const {
    for (uint16_t w : rig.drive.controlwords_seen) {
      if (w == cw::kCmdEnableOperation) return true;
    }
    return false;
  }
};

TEST(CommandedJoint, DriveWaitsForTheSupervisorThenHoldsWhereTheJointIs) {
  CommandedRig r;
  r.rig.drive.theta_rad = 100.0 * 0.2;  // the joint stands at 0.2 rad, not at the trajectory's q0
  r.run(600);  // long past every bring-up timeout
  EXPECT_EQ(r.rig.joint.phase(), Phase::kStartDrive);
  EXPECT_EQ(r.rig.joint.fault(), FaultKind::kNone);
  EXPECT_FALSE(r.drive_enabled_seen());
  ASSERT_TRUE(r.have_status);
  EXPECT_EQ(r.rig.joint.command_port().state(), dp::cia402::State::kSwitchOnDisabled);
  r.enable(1);
  ASSERT_EQ(r.rig.joint.phase(), Phase::kRunning);
  EXPECT_TRUE(r.drive_enabled_seen());
  r.run(1500);  // the configured trajectory (0 -> 0.5 rad from 0.05 s, 1 s) is not followed
  EXPECT_NEAR(r.q_rad(), 0.2, 1e-3);
  EXPECT_NEAR(r.rig.out.telemetry.q_d_rad, r.rig.out.telemetry.q_rad, 1e-3);
  dp::cia402::State st;
  ASSERT_TRUE(dp::cia402::decode_statusword(r.status.statusword, st));
  EXPECT_EQ(st, dp::cia402::State::kOperationEnabled);
  EXPECT_EQ(r.status.mode_display, 1);
}

JointConfig on_bus_time() {
  JointConfig c = commanded_config();
  c.trajectory.bus_time = true;  // as the configurations `dservo run` generates
  return c;
}

class CommandedJointTimeBase : public ::testing::TestWithParam<bool> {};

TEST_P(CommandedJointTimeBase, PpMoveArrivesAndReportsTargetReached) {
  CommandedRig r(GetParam() ? on_bus_time() : commanded_config());
  r.run(10);
  r.enable(1);
  r.setpoint_id = 5;
  r.step({r.setpoint(0.4, 800)});
  r.step({r.command(cw::kCmdEnableOperation | cw::kNewSetpoint, 1)});
  EXPECT_EQ(r.status.statusword & dp::cia402::sw::kTargetReached, 0);
  double worst_dv = 0, last_v = r.rig.out.telemetry.v_c_V;
  for (int i = 0; i < 1300; ++i) {
    r.step();
    worst_dv = std::fmax(worst_dv, std::fabs(r.rig.out.telemetry.v_c_V - last_v));
    last_v = r.rig.out.telemetry.v_c_V;
  }
  EXPECT_NEAR(r.q_rad(), 0.4, 1e-3);
  EXPECT_NE(r.status.statusword & dp::cia402::sw::kTargetReached, 0);
  EXPECT_NE(r.status.statusword & dp::cia402::sw::kSetpointAcknowledge, 0);
  EXPECT_LT(worst_dv, 1.0);  // quantised to the bus's 20 mV; the move's own per-cycle change
  EXPECT_EQ(r.rig.joint.counters().commands_refused, 0u);
}

INSTANTIATE_TEST_SUITE_P(EnableAndBusTime, CommandedJointTimeBase, ::testing::Bool());

TEST(CommandedJoint, SupervisorLostStopsHoldsAndSaysSo) {
  CommandedRig r;
  r.run(10);
  r.enable(1);
  r.setpoint_id = 1;
  r.step({r.setpoint(0.8, 1500)});
  r.step({r.command(cw::kCmdEnableOperation | cw::kNewSetpoint, 1)});
  r.run(200);
  const std::size_t from = r.rig.sent.size();
  r.hb_every = 0;  // the supervisor is gone
  r.run(600);
  EXPECT_EQ(r.rig.joint.phase(), Phase::kRunning);  // stopped with the loop closed, holding
  EXPECT_NE(r.status.statusword & dp::cia402::sw::kLinkStop, 0);
  const auto e = r.rig.emcys_since(from);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, 0x8130);
  const double held = r.q_rad();
  EXPECT_LT(held, 0.7);
  r.run(500);
  EXPECT_NEAR(r.q_rad(), held, 1e-3);
}

TEST(CommandedJoint, DisableOperationTurnsTheTorqueOffAndEnableBringsItBackHolding) {
  CommandedRig r;
  r.enabled_and_moving_to(0.3, 600);
  r.run(800);
  r.step({r.command(cw::kCmdDisableOperation, 1)});
  r.run(400);
  EXPECT_EQ(r.rig.joint.phase(), Phase::kStopping);  // torque off, not a fault
  EXPECT_EQ(r.rig.joint.fault(), FaultKind::kNone);
  EXPECT_EQ(r.rig.drive.controlwords_seen.back(), cw::kCmdDisableOperation);
  const double q_off = r.q_rad();
  r.step({r.command(cw::kCmdEnableOperation, 1)});
  for (int i = 0; i < 50 && r.rig.joint.phase() != Phase::kRunning; ++i) r.step();
  ASSERT_EQ(r.rig.joint.phase(), Phase::kRunning);
  r.run(300);
  EXPECT_NEAR(r.q_rad(), q_off, 1e-3);
}

TEST(CommandedJoint, FaultResetByControlwordRestartsFromWhereTheJointIs) {
  CommandedRig r;
  r.enabled_and_moving_to(0.3, 600);
  r.run(800);
  r.rig.drive.fault_present = true;  // the drive faults: the joint latches it
  r.run(50);
  ASSERT_EQ(r.rig.joint.phase(), Phase::kFault);
  dp::cia402::State st;
  ASSERT_TRUE(dp::cia402::decode_statusword(r.status.statusword, st));
  EXPECT_EQ(st, dp::cia402::State::kFault);
  r.rig.drive.fault_present = false;
  r.step({r.command(cw::kCmdFaultReset, 1)});
  r.run(5);
  EXPECT_EQ(r.rig.joint.fault(), FaultKind::kNone);
  EXPECT_EQ(r.rig.joint.command_port().state(), dp::cia402::State::kSwitchOnDisabled);
  const double q_reset = r.q_rad();
  EXPECT_GT(std::fabs(q_reset), 0.1) << "the reset is away from the configured q0 (0 rad)";
  // From the enable on, every cycle's |Δv_c| (the amplifier voltage command). Measured: 0 V
  // (the joint holds where it is, with no error to act on); with the loop started on the
  // configured trajectory from q0 instead (joint.cpp's hold flag forced off), 231 V in one
  // cycle and then a following-error fault.
  double worst_dv = 0, last_v = r.rig.out.telemetry.v_c_V, v_limit = 0;
  const auto watch = [&] {
    worst_dv = std::fmax(worst_dv, std::fabs(r.rig.out.telemetry.v_c_V - last_v));
    last_v = r.rig.out.telemetry.v_c_V;
  };
  r.step({r.command(cw::kCmdShutdown, 1)});
  watch();
  r.step({r.command(cw::kCmdSwitchOn, 1)});
  watch();
  r.step({r.command(cw::kCmdEnableOperation, 1)});
  watch();
  for (int i = 0; i < 550; ++i) {
    r.step();
    watch();
  }
  v_limit = r.rig.joint.config().servo.v_max_V;
  std::printf("fault reset at q = %.4f rad: worst |dv_c| per cycle %.4f V after the enable (limit %.1f V)\n", q_reset,
              worst_dv, v_limit);
  ASSERT_EQ(r.rig.joint.phase(), Phase::kRunning);
  EXPECT_LT(worst_dv, 0.1);
  EXPECT_NEAR(r.q_rad(), q_reset, 1e-3);
  EXPECT_EQ(r.rig.joint.counters().fault_resets, 1u);
}

// With a system bus apart from the drive bus (dservo-fw --system-bus), the controller's own
// EMCY and heartbeat also go out on it, in its own slot in TPDO2's place, so that a supervisor
// there hears them; on one bus (the default) they are on the drive bus only, never twice.
TEST(CommandedJoint, WithASystemBusApartItsEmcyAndHeartbeatGoThereInItsOwnSlot) {
  for (const bool apart : {false, true}) {
    SCOPED_TRACE(apart ? "system bus apart" : "one bus");
    JointConfig c = commanded_config();
    c.command.slot_period = 2;  // an own slot every second SYNC
    c.command.events_on_system_bus = apart;
    CommandedRig r(c);
    r.enabled_and_moving_to(0.3, 600);
    r.run(800);
    r.rig.drive.fault_present = true;  // the drive faults: the joint latches it, EMCY
    r.run(50);
    ASSERT_EQ(r.rig.joint.phase(), Phase::kFault);
    int heartbeats = 0, emcys = 0, drive_fault_emcys = 0, statuses = 0, positions = 0;
    for (const dp::Frame& f : r.system_log) {
      dp::nmt::Heartbeat h;
      uint8_t node = 0;
      dp::emcy::Emergency e;
      if (dp::nmt::decode_heartbeat(f, h)) {
        EXPECT_EQ(h.node_id, kNode);
        ++heartbeats;
      } else if (dp::emcy::decode_emcy(f, node, e)) {
        EXPECT_EQ(node, kNode);
        ++emcys;
        if (dp::emcy::controller_fault_kind(e) == static_cast<uint8_t>(FaultKind::kDriveFault)) ++drive_fault_emcys;
      } else if (f.id == sys::system_cob_id(sys::kCobStatus, kNode)) {
        ++statuses;
      } else if (f.id == sys::system_cob_id(sys::kCobPosition, kNode)) {
        ++positions;
      }
    }
    // Every own slot carries TPDO1 and one more frame: TPDO2, or an event in its place.
    EXPECT_GT(statuses, 400);
    EXPECT_EQ(positions + heartbeats + emcys, statuses);
    // Drive-bus frames of the controller, as before: EMCY and heartbeat there in both cases.
    int drive_bus_heartbeats = 0;
    for (const dp::Frame& f : r.rig.sent) {
      dp::nmt::Heartbeat h;
      if (dp::nmt::decode_heartbeat(f, h) && h.node_id == r.rig.joint.config().controller_node_id) {
        ++drive_bus_heartbeats;
      }
    }
    EXPECT_GE(drive_bus_heartbeats, 8);  // every 100 ms of about 0.9 s
    const auto& k = r.rig.joint.command_port().counters();
    if (apart) {
      // The heartbeats of the run (a newer one replaces one still waiting) and the fault's EMCY.
      EXPECT_GE(heartbeats, drive_bus_heartbeats - 1);
      EXPECT_LE(heartbeats, drive_bus_heartbeats + 1);  // the boot-up: a heartbeat frame as well
      EXPECT_EQ(drive_fault_emcys, 1);
      EXPECT_EQ(k.events_sent, static_cast<uint32_t>(heartbeats + emcys));
      EXPECT_EQ(k.events_dropped, 0u);
    } else {
      EXPECT_EQ(heartbeats, 0);
      EXPECT_EQ(emcys, 0);
      EXPECT_EQ(k.events_sent, 0u);
    }
    std::printf("%s: system bus heartbeats %d, EMCY %d (drive fault %d), TPDO1 %d, TPDO2 %d; drive bus heartbeats %d\n",
                apart ? "apart" : "one bus", heartbeats, emcys, drive_fault_emcys, statuses, positions,
                drive_bus_heartbeats);
  }
}

// The controller's own SDO server (0x600 + node in, 0x580 + node out), answered from the object
// dictionary of firmware/protocol controller_od: the identity and the live statusword read
// back; a write at standstill changes what the next move uses (a trapezoid within the written
// profile velocity, not the configured 1 rad/s); state and time-base rules refuse with their
// CiA 301 aborts.
TEST(CommandedJoint, SdoServerAnswersAndAWrittenProfileVelocityLimitsTheNextMove) {
  using dp::sdo::Kind;
  namespace ix = dp::controller_od::index;
  CommandedRig r;
  r.run(10);
  dp::sdo::Message a = r.sdo(Kind::kUploadRequest, ix::kIdentity, 2);
  EXPECT_EQ(a.kind, Kind::kUploadResponse);
  EXPECT_EQ(a.data, dp::controller_od::kProductCode);
  a = r.sdo(Kind::kDownloadRequest, ix::kMotionProfileType, 0, 0, 2);  // trapezoid
  EXPECT_EQ(a.kind, Kind::kDownloadResponse);
  a = r.sdo(Kind::kDownloadRequest, ix::kProfileVelocity, 0, 200000);  // 0.2 rad/s
  EXPECT_EQ(a.kind, Kind::kDownloadResponse);
  EXPECT_EQ(r.rig.joint.command_port().config().profile_velocity_rad_s, 0.2);
  a = r.sdo(Kind::kDownloadRequest, ix::kSyncCounterOverflow, 0, 120, 1);  // pre-operational only
  EXPECT_EQ(a.kind, Kind::kAbort);
  EXPECT_EQ(a.data, dp::sdo::abort_code::kDeviceState);

  r.enable(1);
  ASSERT_EQ(r.rig.joint.phase(), Phase::kRunning);
  r.step();
  a = r.sdo(Kind::kUploadRequest, ix::kStatusword, 0);
  EXPECT_EQ(a.kind, Kind::kUploadResponse);
  EXPECT_EQ(a.data, r.rig.joint.command_port().statusword());
  a = r.sdo(Kind::kDownloadRequest, ix::kQuickStopDeceleration, 0, 1000);  // not while enabled
  EXPECT_EQ(a.kind, Kind::kAbort);
  EXPECT_EQ(a.data, dp::sdo::abort_code::kDeviceState);

  r.setpoint_id = 1;
  r.step({r.setpoint(0.4, 0)});
  r.step({r.command(cw::kCmdEnableOperation | cw::kNewSetpoint, 1)});
  double peak = 0, last = r.rig.out.telemetry.q_d_rad;
  for (int i = 0; i < 2400; ++i) {
    r.step();
    peak = std::fmax(peak, std::fabs(r.rig.out.telemetry.q_d_rad - last) / 1e-3);
    last = r.rig.out.telemetry.q_d_rad;
  }
  EXPECT_LE(peak, 0.2 + 1e-9);  // the written limit (the configured one is 1 rad/s)
  EXPECT_GT(peak, 0.19);
  EXPECT_NEAR(r.q_rad(), 0.4, 1e-3);
  const CommandPortCounters& k = r.rig.joint.command_port().counters();
  EXPECT_EQ(k.sdo_requests, 6u);
  EXPECT_EQ(k.sdo_aborts, 2u);
  EXPECT_EQ(k.sdo_writes, 2u);
  EXPECT_EQ(r.rig.joint.counters().commands_refused, 0u);
}

// 0x1019 is the time base's, which the joint counts its cycles by from its configuration: in
// pre-operational, where the dictionary allows the write, another value is refused with "local
// control" (0x08000021) and the port keeps the configured one; the same value is taken.
TEST(CommandedJoint, SyncOverflowOtherThanTheConfiguredOneIsRefusedAtRunTime) {
  CommandPort p;
  CommandPortConfig c;
  c.node_id = kNode;
  c.slot_start = kNode;
  p.configure(c);
  const auto answer = [&p](uint32_t value) {
    dp::sdo::Message m;
    m.kind = dp::sdo::Kind::kDownloadRequest;
    m.index = dp::controller_od::index::kSyncCounterOverflow;
    m.size = 1;
    m.data = value;
    dp::Frame f;
    EXPECT_TRUE(dp::sdo::encode_request(kNode, m, f));
    p.receive_sdo(f, dp::nmt::NodeState::kPreOperational);
    PortOutputs out;
    p.at_sync(0, kNode, JointSituation{}, out);  // the own slot (start value = node id)
    dp::sdo::Message a;
    for (std::size_t i = 0; i < out.count; ++i) {
      if (dp::sdo::decode_response(kNode, out.frames[i], a) == dp::sdo::DecodeStatus::kOk) return a;
    }
    ADD_FAILURE() << "no SDO answer in the own slot";
    return a;
  };
  dp::sdo::Message a = answer(120);
  EXPECT_EQ(a.kind, dp::sdo::Kind::kAbort);
  EXPECT_EQ(a.data, 0x08000021u);
  EXPECT_EQ(p.config().overflow, 240);
  EXPECT_EQ(dp::controller_od::value_or(p.objects(), dp::controller_od::index::kSyncCounterOverflow, 0, 0), 240);
  a = answer(240);
  EXPECT_EQ(a.kind, dp::sdo::Kind::kDownloadResponse);
}

}  // namespace
}  // namespace dservo::joint
