// The joint application against a drive in the same process (tests/joint/scripted_drive.hpp):
// start-up, CiA 402 sequencing, watchdog, latched faults, NMT, bad frames, limits, allocation.
// Time is the cycle number only: no wall clock anywhere.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "dservo/app/alloc_count.hpp"
#include "dservo/joint/joint.hpp"
#include "joint_rig.hpp"
#include "textbook_joint.hpp"

namespace dservo::joint {
namespace {

namespace dp = dservo::protocol;
using dservo::testing::ScriptedDrive;
using D = control::FloatScalars<double>;

using dservo::testing::textbook_config;

TEST(JointStartup, SendsBootUpThenConfiguresDriveBySdoInOrderThenStartsIt) {
  Rig<> r(textbook_config());
  ASSERT_FALSE(r.sent.empty());
  EXPECT_EQ(r.sent[0].id, 0x741u);  // boot-up of controller node 0x41
  EXPECT_EQ(r.sent[0].data[0], 0x00);
  EXPECT_EQ(r.joint.phase(), Phase::kWaitDrive);
  r.run(2);
  EXPECT_EQ(r.joint.phase(), Phase::kConfigure);  // the drive's heartbeat came in cycle 0
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  ASSERT_EQ(r.drive.sdo_writes_seen.size(), 5u);
  const auto& w = r.drive.sdo_writes_seen;
  EXPECT_EQ(w[0].index, 0x6060);
  EXPECT_EQ(w[0].data, 0xFFu);  // -1: cyclic synchronous voltage
  EXPECT_EQ(w[1].index, 0x2012);
  EXPECT_EQ(w[1].data, 20000u);
  EXPECT_EQ(w[2].index, 0x2011);
  EXPECT_EQ(w[2].data, 25000u);  // 500 V at 20 mV
  EXPECT_EQ(w[3].index, 0x1017);
  EXPECT_EQ(w[4].index, 0x1016);
  EXPECT_EQ(r.drive.get(0x2012), 20000);
  EXPECT_EQ(r.drive.get(0x2011), 25000);
  EXPECT_EQ(r.drive.nmt.state, dp::nmt::NodeState::kOperational);
  EXPECT_EQ(r.joint.node_view(), NodeView::kEnabled);
  const auto nmts = r.sent_since(0, 0x000);
  ASSERT_EQ(nmts.size(), 1u);
  EXPECT_EQ(nmts[0].data[0], 0x01);  // NMT start
  EXPECT_EQ(nmts[0].data[1], 0x01);  // of drive 1
}

TEST(JointStartup, Cia402SequenceIsShutdownSwitchOnEnableOperation) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  // Disable voltage while the drive starts, then Shutdown (2), Switch on (3), Enable (4).
  const std::vector<uint16_t> expect{0x0000, 0x0006, 0x0007, 0x000F};
  EXPECT_EQ(r.drive.controlwords_seen, expect);
  EXPECT_EQ(r.drive.fsa.state, dp::cia402::State::kOperationEnabled);
}

TEST(JointStartup, ResetsADriveThatStartsInFault) {
  Rig<> r(textbook_config());
  r.drive.fault_present = true;
  r.run(30);
  EXPECT_EQ(r.drive.fsa.state, dp::cia402::State::kFault);
  EXPECT_EQ(r.joint.phase(), Phase::kEnabling);
  r.drive.fault_present = false;
  ASSERT_TRUE(r.run_until(Phase::kRunning, 100));
  bool saw_reset = false;
  for (uint16_t cw : r.drive.controlwords_seen) saw_reset |= (cw & 0x80) != 0;
  EXPECT_TRUE(saw_reset);
}

TEST(JointStartup, EachTimeoutFaultsWithItsEmcy) {
  {  // no drive at all
    JointConfig c = textbook_config();
    c.drive_boot_timeout_cycles = 50;
    Joint<D> j;
    ASSERT_TRUE(j.init(c).ok());
    StepOutputs o;
    j.start(o);
    std::size_t emcy_at = 0;
    for (uint32_t k = 0; k < 60; ++k) {
      j.step({k, nullptr, 0, false, false, 0}, o);
      for (std::size_t i = 0; i < o.count; ++i) {
        if (o.frames[i].id == 0x0C1) emcy_at = k;
      }
    }
    EXPECT_EQ(j.fault(), FaultKind::kDriveHeartbeat);
    EXPECT_EQ(emcy_at, 50u);
  }
  {  // the drive never answers SDO
    JointConfig c = textbook_config();
    c.sdo_timeout_cycles = 20;
    Rig<> r(c);
    r.tamper = [](std::vector<dp::Frame>& v) {
      std::erase_if(v, [](const dp::Frame& f) { return f.id == 0x581; });
    };
    r.run(40);
    EXPECT_EQ(r.joint.fault(), FaultKind::kSdoTimeout);
  }
  {  // the drive stays disabled: the CiA 402 sequence times out
    JointConfig c = textbook_config();
    c.enable_timeout_cycles = 30;
    Rig<> r(c);
    r.drive.initialised = false;  // stuck in Not ready to switch on
    r.run(60);
    EXPECT_EQ(r.joint.fault(), FaultKind::kEnableTimeout);
    const auto e = r.emcys_since(0);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(e[0].error_code, 0xFF00);
  }
}

TEST(JointStartup, RefusedSdoWriteFaults) {
  JointConfig c = textbook_config();
  c.drive_heartbeat_period_ms = 100;
  Rig<> r(c);
  // A drive whose 0x2012 does not exist: answer its write with "object does not exist".
  r.tamper = [](std::vector<dp::Frame>& v) {
    for (auto& f : v) {
      if (f.id == 0x581 && f.data[1] == 0x12 && f.data[2] == 0x20) {
        dp::sdo::encode_response(1, {dp::sdo::Kind::kAbort, 0x2012, 0, 0, 0x06020000u}, f);
      }
    }
  };
  r.run(30);
  EXPECT_EQ(r.joint.fault(), FaultKind::kSdoAbort);
  const auto e = r.emcys_since(0);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].manufacturer[1] | (e[0].manufacturer[2] << 8), 0x2012);
}

TEST(JointWatchdog, FiresOnExactlyTheConfiguredCycle) {
  for (uint32_t n : {1u, 3u, 7u}) {
    JointConfig c = textbook_config();
    c.feedback_missing_cycles = n;
    Rig<> r(c);
    ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
    r.run(20);
    const std::size_t mark = r.sent.size();
    const uint32_t first_missing = r.cycle;
    r.tamper = [](std::vector<dp::Frame>& v) {
      std::erase_if(v, [](const dp::Frame& f) { return f.id == 0x181; });
    };
    for (uint32_t k = 0; k + 1 < n; ++k) {
      r.run(1);
      EXPECT_EQ(r.joint.phase(), Phase::kRunning) << "n=" << n << " k=" << k;
    }
    r.run(1);
    EXPECT_EQ(r.joint.fault(), FaultKind::kFeedbackMissing) << n;
    const auto e = r.emcys_since(mark);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(e[0].error_code, 0x8250);
    // The EMCY went out in the n-th missing cycle, before that cycle's command.
    for (std::size_t i = mark; i < r.sent.size(); ++i) {
      if (r.sent[i].id == 0x0C1) {
        EXPECT_EQ(r.sent_cycle[i], first_missing + n - 1);
      }
    }
    // The command of that cycle: disable voltage, zero setpoint.
    const auto cmds = r.sent_since(mark, 0x201);
    dp::Command last;
    ASSERT_EQ(dp::unpack_command(1, cmds.back(), last), dp::CodecStatus::kOk);
    EXPECT_EQ(last.controlword, 0x0000);
    EXPECT_EQ(last.setpoint_raw, 0);
  }
}

TEST(JointWatchdog, InvalidFeedbackFaultsAsProtocolError) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.tamper = [](std::vector<dp::Frame>& v) {
    for (auto& f : v) {
      if (f.id == 0x181) f.data[3] ^= 0x10;  // one bit: CRC fails
    }
  };
  r.run(5);
  EXPECT_EQ(r.joint.fault(), FaultKind::kFeedbackInvalid);
  const auto e = r.emcys_since(0);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, 0x8200);
  EXPECT_EQ(e[0].manufacturer[1], static_cast<uint8_t>(dp::E2EStatus::kWrongCrc));
  EXPECT_EQ(r.joint.counters().feedback.wrong_crc, 5u);
  EXPECT_EQ(r.joint.counters().frames_rejected, 5u);
}

TEST(JointFaults, LatchUntilFaultResetThenStartUpAgain) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.tamper = [](std::vector<dp::Frame>& v) {
    std::erase_if(v, [](const dp::Frame& f) { return f.id == 0x181; });
  };
  r.run(5);
  ASSERT_EQ(r.joint.phase(), Phase::kFault);
  r.tamper = nullptr;
  r.run(300);  // good feedback again: the fault stays
  EXPECT_EQ(r.joint.phase(), Phase::kFault);
  EXPECT_EQ(r.joint.node_view(), NodeView::kFault);
  EXPECT_NE(r.drive.fsa.state, dp::cia402::State::kOperationEnabled);  // disabled by cw 0
  const std::size_t mark = r.sent.size();
  StepInputs reset;
  reset.fault_reset = true;
  r.step(r.drive.produce(), reset);
  const auto e = r.emcys_since(mark);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, 0x0000);  // error reset
  EXPECT_TRUE(r.run_until(Phase::kRunning, 400));
  EXPECT_EQ(r.joint.counters().faults, 1u);
}

TEST(JointFaults, DriveReportingFaultIsAJointFault) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.drive.fault_present = true;
  r.run(3);
  EXPECT_EQ(r.joint.fault(), FaultKind::kDriveFault);
  r.drive.fault_present = false;
  r.run(50);
  EXPECT_EQ(r.joint.phase(), Phase::kFault);  // latched
}

TEST(JointNmt, StopSilencesPdosStartRestartsTheSequence) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.run(10);
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x02, 0x41));  // cansend vcan0 000#0241
  const std::size_t mark = r.sent.size();
  r.step(in);
  // With the loop closed the stop comes first: a controlled stop (the joint is at rest, so
  // it ends after rest_cycles), torque off by disable operation, then NMT stop.
  EXPECT_EQ(r.joint.phase(), Phase::kStopping);
  EXPECT_EQ(r.joint.nmt_state(), dp::nmt::NodeState::kOperational);
  r.run(300);
  EXPECT_EQ(r.joint.nmt_state(), dp::nmt::NodeState::kStopped);
  EXPECT_EQ(r.joint.node_view(), NodeView::kStopped);
  EXPECT_EQ(r.joint.counters().nmt_stops, 1u);
  EXPECT_EQ(r.joint.counters().stops_at_rest, 1u);
  // RPDO1s only until the NMT stop took effect, the last one disable operation.
  const auto nmts = r.sent_since(mark, 0x000);
  ASSERT_EQ(nmts.size(), 1u);
  EXPECT_EQ(nmts[0].data[0], 0x80);
  std::size_t last_rpdo = 0, nmt_at = 0;
  for (std::size_t i = mark; i < r.sent.size(); ++i) {
    if (r.sent[i].id == 0x201) last_rpdo = i;
    if (r.sent[i].id == 0x000 && nmt_at == 0) nmt_at = i;
  }
  ASSERT_GT(last_rpdo, 0u);
  EXPECT_LT(last_rpdo, nmt_at);  // not one RPDO1 after the stop
  EXPECT_EQ(r.sent[last_rpdo].data[2] | (r.sent[last_rpdo].data[3] << 8),
            dp::cia402::cw::kCmdDisableOperation);
  EXPECT_EQ(r.drive.nmt.state, dp::nmt::NodeState::kPreOperational);
  // Heartbeats go on, reporting Stopped.
  const auto hb = r.sent_since(mark, 0x741);
  ASSERT_FALSE(hb.empty());
  EXPECT_EQ(hb.back().data[0], 0x04);
  // Start: the whole start-up again, up to running.
  in = r.drive.produce();
  in.push_back(nmt_frame(0x01, 0x41));
  r.step(in);
  EXPECT_TRUE(r.run_until(Phase::kRunning, 400));
}

TEST(JointNmt, CommandsForOtherNodesAreIgnoredBroadcastIsObeyed) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x02, 0x42));  // joint 2's controller
  r.step(in);
  EXPECT_EQ(r.joint.nmt_state(), dp::nmt::NodeState::kOperational);
  in = r.drive.produce();
  in.push_back(nmt_frame(0x80, 0x00));  // all nodes: pre-operational
  r.step(in);
  EXPECT_EQ(r.joint.phase(), Phase::kStopping);  // a controlled stop first
  r.run(50);
  EXPECT_EQ(r.joint.nmt_state(), dp::nmt::NodeState::kPreOperational);
  EXPECT_EQ(r.joint.node_view(), NodeView::kPreOperational);
}

TEST(JointNmt, ResetNodeSendsBootUpAndClearsTheFault) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.tamper = [](std::vector<dp::Frame>& v) {
    std::erase_if(v, [](const dp::Frame& f) { return f.id == 0x181; });
  };
  r.run(5);
  ASSERT_EQ(r.joint.phase(), Phase::kFault);
  r.tamper = nullptr;
  // Reset communication keeps the fault latched (only the application reset clears it).
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x82, 0x41));
  std::size_t mark = r.sent.size();
  r.step(in);
  ASSERT_FALSE(r.sent_since(mark, 0x741).empty());
  EXPECT_EQ(r.sent_since(mark, 0x741)[0].data[0], 0x00);  // boot-up again
  r.run(50);
  EXPECT_EQ(r.joint.phase(), Phase::kFault);
  in = r.drive.produce();
  in.push_back(nmt_frame(0x81, 0x41));
  mark = r.sent.size();
  r.step(in);
  ASSERT_FALSE(r.sent_since(mark, 0x741).empty());
  EXPECT_EQ(r.sent_since(mark, 0x741)[0].data[0], 0x00);
  EXPECT_EQ(r.joint.counters().boot_ups, 3u);
  EXPECT_TRUE(r.run_until(Phase::kRunning, 400));
}

// Two identical rigs; one also receives bad frames. The commands must be identical.
TEST(JointBadFrames, AreCountedAndNeverActedOn) {
  Rig<> a(textbook_config()), b(textbook_config());
  ASSERT_TRUE(a.run_until(Phase::kRunning, 200));
  ASSERT_TRUE(b.run_until(Phase::kRunning, 200));
  ASSERT_EQ(a.cycle, b.cycle);
  dp::Frame previous{};
  int n = 0;
  for (int k = 0; k < 600; ++k) {
    auto fa = a.drive.produce();
    auto fb = b.drive.produce();
    std::vector<dp::Frame> bad;
    for (const auto& f : fb) {
      if (f.id != 0x181) continue;
      dp::Frame c = f;  // a corrupted copy claiming a far-away position
      c.data[5] ^= 0x40;
      bad.push_back(c);
      dp::Frame l = f;  // wrong length
      l.len = 7;
      bad.push_back(l);
      if (previous.len) bad.push_back(previous);  // a replay of the last cycle's frame: late
      bad.push_back(f);  // a duplicate of this cycle's own: one of the two is repeated
      previous = f;
    }
    if (k % 7 == 3) {
      fb.insert(fb.begin(), bad.begin(), bad.end());
      n += static_cast<int>(bad.size());
    }
    a.step(fa);
    b.step(fb);
    ASSERT_EQ(a.out.count, b.out.count);
    for (std::size_t i = 0; i < a.out.count; ++i) ASSERT_EQ(a.out.frames[i], b.out.frames[i]);
  }
  const Counters cb = b.joint.counters();
  EXPECT_EQ(cb.frames_rejected, static_cast<uint32_t>(n));
  EXPECT_GT(cb.feedback.wrong_crc, 0u);
  EXPECT_GT(cb.feedback.wrong_length, 0u);
  EXPECT_GT(cb.feedback.repeated, 0u);
  EXPECT_GT(cb.feedback.late, 0u);
  EXPECT_EQ(a.joint.counters().frames_rejected, 0u);
  EXPECT_EQ(b.joint.phase(), Phase::kRunning);
}

TEST(JointLoop, TracksTheQuinticOnTheMotor) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  double max_e = 0;
  for (int k = 0; k < 1500; ++k) {
    r.run(1);
    ASSERT_EQ(r.joint.phase(), Phase::kRunning);
    max_e = std::max(max_e, std::fabs(r.out.telemetry.e_rad));
  }
  EXPECT_NEAR(r.out.telemetry.q_rad, 0.5, 2e-4);
  EXPECT_LT(max_e, 5e-3);  // feedforward on: a small fraction of the 0.5 rad move
  EXPECT_GT(max_e, 0.0);
}

TEST(JointLoop, FixedPointBuildStartsAndTracks) {
  Rig<control::FixedScalars> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.run(1500);
  EXPECT_EQ(r.joint.phase(), Phase::kRunning);
  EXPECT_NEAR(r.out.telemetry.q_rad, 0.5, 5e-4);
}

TEST(JointLimits, PositionOutsideRangeFaultsWithReferenceLimit) {
  JointConfig c = textbook_config();
  c.limits.q_max_rad = 0.3;
  c.trajectory.q1_rad = 0.29;
  c.supervision.following_error_window_rad = 1.0;  // the limit, not the lag, is under test
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  // The joint is pushed beyond its limit at 8 mrad per cycle: a motion the joint can make (a
  // larger step in one cycle is implausible feedback, not a limit).
  for (int k = 0; k < 300 && r.joint.fault() == FaultKind::kNone; ++k) {
    r.drive.theta_rad += 0.008 * 100;
    r.run(1);
  }
  EXPECT_EQ(r.joint.fault(), FaultKind::kPositionLimit);
  EXPECT_GT(r.drive.theta_rad / 100, 0.3);
  EXPECT_LT(r.drive.theta_rad / 100, 0.3 + 0.008 + 1e-3);
  const auto e = r.emcys_since(0);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, 0x8612);
}

TEST(JointLimits, VelocityAboveLimitFaults) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.drive.omega_rad_s = 6.0 * 100;  // 6 rad/s at the joint, limit 5
  r.run(1);
  EXPECT_EQ(r.joint.fault(), FaultKind::kVelocityLimit);
  EXPECT_EQ(r.emcys_since(0).at(0).error_code, 0x8400);
}

TEST(JointLimits, VoltageSaturatesAtTheLimit) {
  JointConfig c = textbook_config();
  c.servo.v_max_V = 20;
  c.limits.qdot_max_rad_s = 100;
  c.trajectory.duration_s = 0.3;  // far too fast for 20 V
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  double peak = 0;
  bool sat = false;
  for (int k = 0; k < 400; ++k) {
    r.run(1);
    peak = std::max(peak, std::fabs(r.out.telemetry.v_c_V));
    sat |= r.out.telemetry.saturated;
  }
  EXPECT_TRUE(sat);
  EXPECT_LE(peak, 20.0 + 1e-9);
  EXPECT_GE(peak, 19.98);
}

TEST(JointLoop, DisturbanceFeedforwardShiftsTheCommandByRaOverKt) {
  JointConfig c = textbook_config();
  c.servo.disturbance_V_per_Nm = 10.0 / 2.0;
  static const double table[] = {0.0, 1.0, 2.0};
  c.disturbance_Nm = table;
  c.disturbance_count = 3;
  JointConfig c0 = c;
  c0.disturbance_count = 0;
  c0.disturbance_Nm = nullptr;
  Rig<> a(c), b(c0);
  ASSERT_TRUE(a.run_until(Phase::kRunning, 200));
  ASSERT_TRUE(b.run_until(Phase::kRunning, 200));
  // Cycle 0 of the loop: same state, d = 0 then 1 N m -> +5 V, the plant then diverges a bit.
  EXPECT_NEAR(a.out.telemetry.v_c_V - b.out.telemetry.v_c_V, 0.0, 1e-9);
  a.run(1);
  b.run(1);
  EXPECT_NEAR(a.out.telemetry.v_c_V - b.out.telemetry.v_c_V, 5.0, 0.05);
}

TEST(JointConfigCheck, RefusesBadValuesNamingTheField) {
  auto field = [](auto mutate) {
    JointConfig c = textbook_config();
    mutate(c);
    Joint<D> j;
    return std::string(j.init(c).field);
  };
  EXPECT_EQ(field([](JointConfig& c) { c.joint = 7; }), "joint");
  EXPECT_EQ(field([](JointConfig& c) { c.voltage_lsb_uV = 0; }), "voltage_lsb_uV");
  EXPECT_EQ(field([](JointConfig& c) { c.servo.v_max_V = 700; }), "v_max_V");  // > 655 V on bus
  EXPECT_EQ(field([](JointConfig& c) { c.limits.q_min_rad = 2; }), "position");
  EXPECT_EQ(field([](JointConfig& c) { c.trajectory.q1_rad = 1.5; }), "trajectory.q");
  EXPECT_EQ(field([](JointConfig& c) { c.encoder_cpr = 0; }), "encoder_cpr");
  EXPECT_EQ(field([](JointConfig& c) { c.feedback_missing_cycles = 0; }),
            "feedback_missing_cycles");
  EXPECT_EQ(field([](JointConfig& c) { c.trajectory.duration_s = -1; }), "trajectory.duration_s");
}

TEST(JointAllocation, StepNeverAllocates) {
  Rig<> r(textbook_config());
  std::vector<std::vector<dp::Frame>> frames;
  frames.reserve(3000);
  // Pre-produce the drive's side so only the joint runs inside the counted window.
  Joint<D>& j = r.joint;
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  StepOutputs out;
  std::vector<dp::Frame> in;
  in.reserve(16);
  long during = 0;
  for (int k = 0; k < 2000; ++k) {
    in = r.drive.produce();  // (allocates: outside the window)
    if (k == 1000) in.push_back(nmt_frame(0x02, 0x41));
    if (k == 1100) in.push_back(nmt_frame(0x81, 0x41));
    if (k == 1700) r.drive.theta_rad += 5;  // feedback jump: STO (the stop paths allocate nothing)
    StepInputs si;
    si.fault_reset = k == 1800;
    si.cycle = r.cycle++;
    si.sync_counter = r.drive.sync_counter;
    si.frames = in.data();
    si.frame_count = in.size();
    const long before = dservo::alloc_count::total();
    j.step(si, out);
    during += dservo::alloc_count::total() - before;
    for (std::size_t i = 0; i < out.count; ++i) r.drive.receive(out.frames[i]);
  }
  EXPECT_EQ(during, 0);
  const Counters n = j.counters();
  EXPECT_EQ(n.ss1_stops, 1u);  // the NMT stop mid-run (the reset comes to a stopped node)
  EXPECT_EQ(n.faults_by_kind[static_cast<std::size_t>(FaultKind::kFeedbackJump)], 1u);
  EXPECT_EQ(n.fault_resets, 1u);
}

}  // namespace
}  // namespace dservo::joint
