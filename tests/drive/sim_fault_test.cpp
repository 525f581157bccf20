// Fault injection of the simulator (host_sim/drive/include/dservo/sim/sim_fault.hpp): the
// parser, and each fault in SimCore against a fault-free run of the same commands (the truth:
// the same core without the fault, and the plant's own state).
#include "dservo/sim/sim_fault.hpp"

#include <gtest/gtest.h>

#include "dservo/sim/injected_frame.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "dservo/protocol/protocol.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/sim_core.hpp"

namespace {

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
using dservo::sim::parse_sim_fault;
using dservo::sim::SimCore;
using dservo::sim::SimCoreConfig;
using dservo::sim::SimFault;
using dservo::sim::SimFaultKind;
using dservo::sim::InjectedFrame;
using dservo::sim::parse_injected_frame;

TEST(ParseSimFault, ReadsEachKind) {
  SimFault f;
  std::string why;
  ASSERT_TRUE(parse_sim_fault("frozen_encoder:joint=2,cycle=500,cycles=20", f, why)) << why;
  EXPECT_EQ(f.kind, SimFaultKind::kFrozenEncoder);
  EXPECT_EQ(f.joint, 2);
  EXPECT_EQ(f.cycle, 500u);
  EXPECT_EQ(f.cycles, 20u);
  ASSERT_TRUE(parse_sim_fault("jump_encoder:joint=1,cycle=7,rad=-0.25", f, why)) << why;
  EXPECT_EQ(f.kind, SimFaultKind::kJumpEncoder);
  EXPECT_EQ(f.jump_rad, -0.25);
  ASSERT_TRUE(parse_sim_fault("stall:cycle=3,joint=6", f, why)) << why;
  EXPECT_EQ(f.kind, SimFaultKind::kStall);
  EXPECT_EQ(f.joint, 6);
  ASSERT_TRUE(parse_sim_fault("drive_fault:joint=1,cycle=0,code=0x5530", f, why)) << why;
  EXPECT_EQ(f.error_code, 0x5530u);
  EXPECT_EQ(dservo::sim::describe(f), "drive_fault:joint=1,cycle=0,code=0x5530");
  ASSERT_TRUE(parse_sim_fault("drive_reset:joint=3,cycle=10", f, why)) << why;
  EXPECT_EQ(f.kind, SimFaultKind::kDriveReset);
}

TEST(ParseSimFault, RefusesBadInputNamingTheKey) {
  struct Bad {
    const char* text;
    const char* says;
  };
  for (const Bad& b :
       {Bad{"melt:joint=1,cycle=1", "kind must be one of"}, Bad{"stall:joint=1", "needs 'cycle='"},
        Bad{"stall:joint=7,cycle=1", "joint = '7' must be an integer in [1, 6]"},
        Bad{"stall:joint=1,cycle=-1", "cycle = '-1'"},
        Bad{"stall:joint=1,cycle=1,rad=1", "unknown key 'rad'"},
        Bad{"stall:joint=1,joint=2,cycle=1", "given twice"},
        Bad{"frozen_encoder:joint=1,cycle=1,cycles=0", "cycles = '0'"},
        Bad{"jump_encoder:joint=1,cycle=1,rad=0", "non-zero"},
        Bad{"jump_encoder:joint=1,cycle=1,rad=nan", "rad = 'nan'"},
        Bad{"drive_fault:joint=1,cycle=1,code=0x0FFF", "[0x1000, 0xFFFF]"},
        Bad{"drive_fault:joint=1,cycle=1", "needs 'code='"}, Bad{"stall:joint", "not key=value"}}) {
    SimFault f;
    f.joint = 99;
    std::string why;
    EXPECT_FALSE(parse_sim_fault(b.text, f, why)) << b.text;
    EXPECT_NE(why.find(b.says), std::string::npos) << b.text << ": " << why;
    EXPECT_EQ(f.joint, 99) << "untouched on failure";
  }
}

SimCoreConfig joint1(std::vector<std::string> faults) {
  SimCoreConfig c;
  c.model =
      dservo::sim::load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/textbook-2link.yaml");
  c.joints = {1};
  c.period_s = 0.001;
  for (const std::string& t : faults) {
    SimFault f;
    std::string why;
    EXPECT_TRUE(parse_sim_fault(t, f, why)) << why;
    c.faults.push_back(f);
  }
  return c;
}

// One controller for drive 1: enables it from its feedback and then applies `volts`.
struct FaultRun {
  std::vector<std::int32_t> reported;  // TPDO1 position counts per cycle (0 if none)
  std::vector<double> q_rad, current_A, v_c_V;
  std::vector<int> state;
  std::vector<std::uint16_t> error_code;  // the drive's 0x603F after each cycle
  std::vector<std::vector<dp::Frame>> begin_frames;
};

FaultRun run(SimCore& core, int cycles, float volts) {
  FaultRun r;
  core.boot();
  dp::Frame hb;
  dp::nmt::encode_heartbeat(dp::controller_node_id(1), dp::nmt::NodeState::kPreOperational, hb);
  core.on_frame(hb);
  dp::Frame start;
  dp::nmt::encode_nmt({dp::nmt::Command::kStart, 0}, start);
  core.on_frame(start);
  uint16_t cw = 0;
  dp::E2ECheckerState fb_rx;
  for (int k = 0; k < cycles; ++k) {
    const SimCore::Frames& f = core.begin_cycle();
    std::vector<dp::Frame> fr(f.begin(), f.end());
    r.begin_frames.push_back(fr);
    std::int32_t pos = 0;
    for (const dp::Frame& x : fr) {
      dp::Feedback fb;
      if (dp::receive_feedback_bound(1, dp::feedback_checker_config(1), fb_rx, x,
                                     core.sync_counter(), fb)
              .status == dp::CodecStatus::kOk) {
        pos = fb.position_counts;
        cw = c4::controlword_toward_operation_enabled(fb.state, cw);
      }
    }
    r.reported.push_back(pos);
    dp::Frame cmd;
    dp::encode_command_bound(1, {cw, dp::SetpointKind::kVoltage, dp::voltage_to_raw(volts).raw},
                             core.sync_counter(), cmd);
    core.on_frame(cmd);
    const SimCore::CycleEnd& e = core.end_cycle();
    r.q_rad.push_back(e.rows[0].q_rad);
    r.current_A.push_back(e.rows[0].current_A);
    r.v_c_V.push_back(e.rows[0].v_c_V);
    r.error_code.push_back(core.drive(0).error_code());
    r.state.push_back(static_cast<int>(core.drive(0).state()));
  }
  return r;
}

constexpr int kCycles = 60;
constexpr float kVolts = 20.0f;  // moves joint 1 of the textbook arm visibly within 60 ms

TEST(SimFaults, FrozenEncoderReportsTheLastCountForItsCyclesThenTheTrueOne) {
  SimCore clean_core(joint1({}));
  const FaultRun clean = run(clean_core, kCycles, kVolts);
  SimCore core(joint1({"frozen_encoder:joint=1,cycle=30,cycles=10"}));
  const FaultRun r = run(core, kCycles, kVolts);
  ASSERT_NE(clean.reported[29], clean.reported[39]) << "the joint moves in the window";
  for (int k = 0; k < kCycles; ++k) {
    const int expect_k = (k >= 30 && k < 40) ? 29 : k;
    EXPECT_EQ(r.reported[static_cast<std::size_t>(k)],
              clean.reported[static_cast<std::size_t>(expect_k)])
        << "cycle " << k;
  }
  // The controller here does not close a loop: the plant moves exactly as without the fault.
  EXPECT_EQ(r.q_rad, clean.q_rad);
}

TEST(SimFaults, JumpingEncoderAddsTheJumpFromItsCycleOn) {
  SimCore clean_core(joint1({}));
  const FaultRun clean = run(clean_core, kCycles, kVolts);
  SimCore core(joint1({"jump_encoder:joint=1,cycle=25,rad=0.01"}));
  const FaultRun r = run(core, kCycles, kVolts);
  const SimCoreConfig cfg = joint1({});
  const auto& d = cfg.model.joints[0].drive;
  const double per_rad = d.gear_ratio * static_cast<double>(d.encoder_cpr) / 6.283185307179586;
  for (int k = 0; k < kCycles; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double jump = static_cast<double>(r.reported[i] - clean.reported[i]);
    EXPECT_NEAR(jump, k >= 25 ? 0.01 * per_rad : 0.0, 0.5) << "cycle " << k;
  }
}

TEST(SimFaults, StallHoldsTheJointAndTheMotorDrawsItsStallCurrent) {
  SimCore clean_core(joint1({}));
  const FaultRun clean = run(clean_core, kCycles, kVolts);
  SimCore core(joint1({"stall:joint=1,cycle=30"}));
  const FaultRun r = run(core, kCycles, kVolts);
  ASSERT_GT(std::fabs(clean.q_rad[59] - clean.q_rad[29]), 1e-4) << "free, it moves on";
  for (int k = 30; k < kCycles; ++k) {
    EXPECT_EQ(r.q_rad[static_cast<std::size_t>(k)], r.q_rad[29]) << "cycle " << k;
  }
  // At standstill no back EMF: i = sat(G_v v_c / R_a, I_max) (armature inductance neglected),
  // with v_c as the drive applied it (clamped to its voltage limit 0x2011).
  const SimCoreConfig cfg = joint1({});
  const auto& d = cfg.model.joints[0].drive;
  ASSERT_GT(std::fabs(r.v_c_V[59]), 1.0);
  const double v_a = std::clamp(d.G_v * r.v_c_V[59], -d.V_max_V, d.V_max_V);
  const double i_stall = std::clamp(v_a / d.R_a_ohm, -d.I_max_A, d.I_max_A);
  EXPECT_NEAR(r.current_A[59], i_stall, 1e-9 * std::fabs(i_stall));
  EXPECT_GT(std::fabs(r.current_A[59] - clean.current_A[59]), 0.1) << "the free motor's differs";
}

TEST(SimFaults, DriveFaultSendsItsEmcyAndEndsInFaultWithTheCode) {
  SimCore core(joint1({"drive_fault:joint=1,cycle=30,code=0x5530"}));
  const FaultRun r = run(core, kCycles, kVolts);
  EXPECT_EQ(r.state[29], static_cast<int>(c4::State::kOperationEnabled));
  int emcy_cycle = -1;
  for (int k = 0; k < kCycles; ++k) {
    for (const dp::Frame& f : r.begin_frames[static_cast<std::size_t>(k)]) {
      std::uint8_t node = 0;
      dp::emcy::Emergency e;
      if (dp::emcy::decode_emcy(f, node, e) && e.error_code == 0x5530 && emcy_cycle < 0) {
        emcy_cycle = k;
      }
    }
  }
  EXPECT_EQ(emcy_cycle, 30);
  EXPECT_EQ(r.state[30], static_cast<int>(c4::State::kFaultReactionActive));
  EXPECT_EQ(r.state[31], static_cast<int>(c4::State::kFault));
  EXPECT_EQ(r.error_code[31], 0x5530u);
  EXPECT_EQ(r.v_c_V[30], 0.0) << "the power stage is off";
  EXPECT_EQ(core.drive(0).counters().faults, 1u);
  // This controller resets the fault and enables again (a fault reset clears the code).
}

TEST(SimFaults, DriveResetBootsTheDriveAgain) {
  SimCore core(joint1({"drive_reset:joint=1,cycle=30"}));
  const FaultRun r = run(core, kCycles, kVolts);
  EXPECT_EQ(r.state[29], static_cast<int>(c4::State::kOperationEnabled));
  bool boot_up = false, tpdo1 = false;
  for (const dp::Frame& f : r.begin_frames[30]) {
    boot_up = boot_up || (f.id == 0x701 && f.len == 1 && f.data[0] == 0);
    tpdo1 = tpdo1 || f.id == 0x181;
  }
  EXPECT_TRUE(boot_up) << "boot-up before the SYNC of cycle 30";
  EXPECT_FALSE(tpdo1) << "Pre-operational: no PDOs";
  EXPECT_EQ(core.drive(0).nmt_state(), dp::nmt::NodeState::kPreOperational);
  EXPECT_EQ(r.state[59], static_cast<int>(c4::State::kSwitchOnDisabled));
}

TEST(SimFaults, AFaultOnAJointThatIsNotDrivenIsRefused) {
  EXPECT_THROW(SimCore core(joint1({"stall:joint=2,cycle=1"})), std::invalid_argument);
}

// --- Frames another node sends, injected at a cycle (injected_frame.hpp) ---------------------

TEST(ParseInjectedFrame, ReadsCycleIdAndData) {
  InjectedFrame f;
  std::string why;
  ASSERT_TRUE(parse_injected_frame("800:000#8100", f, why)) << why;
  EXPECT_EQ(f.cycle, 800u);
  EXPECT_EQ(f.frame.id, 0x000u);
  ASSERT_EQ(f.frame.len, 2u);
  EXPECT_EQ(f.frame.data[0], 0x81u);
  EXPECT_EQ(f.frame.data[1], 0x00u);
  ASSERT_TRUE(parse_injected_frame("5:602#2312200064000000", f, why)) << why;
  EXPECT_EQ(f.frame.id, 0x602u);
  ASSERT_EQ(f.frame.len, 8u);
  EXPECT_EQ(f.frame.data[1], 0x12u);
  EXPECT_EQ(f.frame.data[4], 0x64u);
  EXPECT_EQ(dservo::sim::describe(f), "5:602#2312200064000000");
  ASSERT_TRUE(parse_injected_frame("0:7f#", f, why)) << why;
  EXPECT_EQ(f.frame.id, 0x7Fu);
  EXPECT_EQ(f.frame.len, 0u);
}

TEST(ParseInjectedFrame, RefusesEachBadPartByName) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"800:000", "must be CYCLE:ID#DATA"},
      {"000#8100", "must be CYCLE:ID#DATA"},
      {"x:000#81", "cycle = 'x' must be an integer in [0, 1e9]"},
      {"-1:000#81", "cycle = '-1'"},
      {"2000000000:000#81", "cycle = '2000000000'"},
      {"800:800#81", "id = '800' must be a standard id"},
      {"800:0000#81", "id = '0000'"},
      {"800:#81", "id = ''"},
      {"800:0g0#81", "id = '0g0'"},
      {"800:000#8", "data = '8' must be 0 to 8 bytes"},
      {"800:000#zz", "data = 'zz'"},
      {"800:000#000102030405060708", "data = '000102030405060708'"},
  };
  for (const auto& [text, message] : bad) {
    InjectedFrame f;
    std::string why;
    EXPECT_FALSE(parse_injected_frame(text, f, why)) << text;
    EXPECT_NE(why.find(message), std::string::npos) << text << ": " << why;
  }
}

SimCoreConfig joint1_frames(const std::vector<std::string>& frames) {
  SimCoreConfig c = joint1({});
  for (const std::string& t : frames) {
    InjectedFrame f;
    std::string why;
    EXPECT_TRUE(parse_injected_frame(t, f, why)) << why;
    c.injected_frames.push_back(f);
  }
  return c;
}

// The frame goes out in its cycle after the SYNC burst; the drive receives it as every node
// does: a broadcast NMT reset node resets it (boot-up, Pre-operational: no PDOs, the power
// stage off).
TEST(InjectedFrames, ABroadcastNmtResetInItsCycleResetsTheDrive) {
  SimCore clean_core(joint1({}));
  const FaultRun clean = run(clean_core, kCycles, kVolts);
  SimCore core(joint1_frames({"30:000#8100"}));
  const FaultRun r = run(core, kCycles, kVolts);
  for (int k = 0; k < 30; ++k) {
    EXPECT_EQ(r.q_rad[static_cast<std::size_t>(k)], clean.q_rad[static_cast<std::size_t>(k)]) << k;
  }
  const std::vector<dp::Frame>& b = r.begin_frames[30];
  std::size_t sync_at = b.size(), nmt_at = b.size(), boot_at = b.size();
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (b[i].id == dp::kSyncCobId && sync_at == b.size()) sync_at = i;
    if (b[i].id == 0x000 && b[i].len == 2 && b[i].data[0] == 0x81 && b[i].data[1] == 0) nmt_at = i;
    if (b[i].id == 0x701 && b[i].len == 1 && b[i].data[0] == 0) boot_at = i;
  }
  ASSERT_LT(nmt_at, b.size()) << "the injected frame is on the bus in cycle 30";
  EXPECT_LT(sync_at, nmt_at) << "after the SYNC";
  EXPECT_LT(nmt_at, boot_at) << "the drive's boot-up answers it";
  for (std::size_t k = 0; k < r.begin_frames.size(); ++k) {
    if (k == 30) continue;
    for (const dp::Frame& f : r.begin_frames[k]) EXPECT_NE(f.id, 0x000u) << "only in cycle 30, cycle " << k;
  }
  EXPECT_EQ(clean.state[59], static_cast<int>(c4::State::kOperationEnabled));
  EXPECT_EQ(r.state[29], static_cast<int>(c4::State::kOperationEnabled));
  EXPECT_EQ(r.state[30], static_cast<int>(c4::State::kSwitchOnDisabled));
  EXPECT_EQ(r.v_c_V[30], 0.0);
  EXPECT_EQ(core.drive(0).nmt_state(), dp::nmt::NodeState::kPreOperational);
}

// An SDO write of the voltage resolution (0x2012: 1000 -> 100 uV per LSB, the commands 10x)
// in Operation enabled is refused with 0x08000022 and counted, and the plant moves exactly as
// without it; the same write before the drive is enabled is taken (and rescales the commands).
TEST(InjectedFrames, AnSdoWriteInMotionIsRefusedAndChangesNothing) {
  SimCore clean_core(joint1({}));
  const FaultRun clean = run(clean_core, kCycles, kVolts);
  SimCore core(joint1_frames({"30:601#2312200064000000"}));
  const FaultRun r = run(core, kCycles, kVolts);
  ASSERT_EQ(r.state[29], static_cast<int>(c4::State::kOperationEnabled));
  bool abort_seen = false;
  for (const dp::Frame& f : r.begin_frames[30]) {
    dp::sdo::Message m;
    if (dp::sdo::decode_response(1, f, m) == dp::sdo::DecodeStatus::kOk) {
      abort_seen |= m.kind == dp::sdo::Kind::kAbort && m.data == dp::sdo::abort_code::kDeviceState &&
                   m.index == 0x2012;
    }
  }
  EXPECT_TRUE(abort_seen) << "abort 0x08000022 for 0x2012 in cycle 30";
  EXPECT_EQ(core.drive(0).counters().sdo_refused_in_motion, 1u);
  EXPECT_EQ(r.q_rad, clean.q_rad);

  SimCore early(joint1_frames({"0:601#2312200064000000"}));
  const FaultRun e = run(early, kCycles, kVolts);
  EXPECT_EQ(early.drive(0).counters().sdo_refused_in_motion, 0u);
  EXPECT_NE(e.q_rad[kCycles - 1], clean.q_rad[kCycles - 1]) << "at standstill the write is taken";
}

TEST(InjectedFrames, AnIdentifierTheSimulatorSendsItselfIsRefused) {
  EXPECT_THROW(SimCore core(joint1_frames({"3:080#"})), std::invalid_argument);       // SYNC
  EXPECT_THROW(SimCore core(joint1_frames({"3:181#0000"})), std::invalid_argument);   // TPDO1
  EXPECT_THROW(SimCore core(joint1_frames({"3:581#00"})), std::invalid_argument);     // SDO answer
  EXPECT_NO_THROW(SimCore core(joint1_frames({"3:182#0000"})));  // not a drive of this run
}

}  // namespace
