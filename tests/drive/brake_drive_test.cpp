// The drive's brake and power stage in SimCore (drive_node.hpp, "Brake and power stage"),
// against the plant's true state in the telemetry rows: the brake opens only after its
// release delay with the motor at 0 V meanwhile, a drive fault opens the power stage at once
// (i = 0) and engages the brake after its engage delay, the joint then comes to rest; with
// dynamic braking the disabled armature is shorted, i = −k_v ω_m / R_a.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dservo/protocol/protocol.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/sim_core.hpp"
#include "dservo/sim/sim_fault.hpp"

namespace {

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
using dservo::sim::SimCore;
using dservo::sim::SimCoreConfig;
using dservo::sim::TelemetryRow;

// Joint 1 of the two-link arm driven, joint 2 held; shipped brake: engage 20 ms, release 30 ms.
SimCoreConfig joint1(bool dynamic_braking, const std::string& fault) {
  SimCoreConfig c;
  c.model =
      dservo::sim::load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/textbook-2link.yaml");
  c.model.joints[0].drive.dynamic_braking = dynamic_braking;
  c.joints = {1};
  c.period_s = 0.001;
  if (!fault.empty()) {
    dservo::sim::SimFault f;
    std::string why;
    EXPECT_TRUE(dservo::sim::parse_sim_fault(fault, f, why)) << why;
    c.faults.push_back(f);
  }
  return c;
}

// The drives boot, joint `joint`'s controller announces itself (heartbeat, Pre-operational)
// and starts every node (NMT Start).
void boot_and_start(SimCore& core, int joint) {
  core.boot();
  dp::Frame hb;
  dp::nmt::encode_heartbeat(dp::controller_node_id(static_cast<std::uint8_t>(joint)), dp::nmt::NodeState::kPreOperational, hb);
  core.on_frame(hb);
  dp::Frame start;
  dp::nmt::encode_nmt({dp::nmt::Command::kStart, 0}, start);
  core.on_frame(start);
}

// A controller for drive 1: enables it from its feedback and applies `volts`; from cycle
// `disable_at` on it commands Disable voltage (so a faulted drive stays off).
// `reported`: the drive state each cycle's feedback gave the controller (-1: none).
std::vector<TelemetryRow> run(SimCore& core, int cycles, float volts, int disable_at,
                              int silent_at = 1 << 30, std::vector<int>* reported = nullptr) {
  std::vector<TelemetryRow> rows;
  boot_and_start(core, 1);
  std::uint16_t cw = 0;
  dp::E2ECheckerState fb_rx;
  for (int k = 0; k < cycles; ++k) {
    const SimCore::Frames& f = core.begin_cycle();
    if (reported != nullptr) reported->push_back(-1);
    for (const dp::Frame& x : f) {
      dp::Feedback fb;
      if (dp::receive_feedback_bound(1, dp::feedback_checker_config(1), fb_rx, x,
                                     core.sync_counter(), fb)
              .status == dp::CodecStatus::kOk) {
        if (reported != nullptr) reported->back() = static_cast<int>(fb.state);
        cw = k >= disable_at ? c4::cw::kCmdDisableVoltage
                             : c4::controlword_toward_operation_enabled(fb.state, cw);
      }
    }
    dp::Frame cmd;
    dp::encode_command_bound(1, {cw, dp::SetpointKind::kVoltage, dp::voltage_to_raw(volts).raw},
                             core.sync_counter(), cmd);
    if (k < silent_at) core.on_frame(cmd);  // a silent controller: the cycle is stale
    rows.push_back(core.end_cycle().rows[0]);
  }
  return rows;
}

constexpr int kOperationEnabled = static_cast<int>(c4::State::kOperationEnabled);
constexpr int kOpen = static_cast<int>(dservo::sim::PowerStage::kOpen);
constexpr int kOn = static_cast<int>(dservo::sim::PowerStage::kOn);
constexpr int kShorted = static_cast<int>(dservo::sim::PowerStage::kShorted);

int first_enabled(const std::vector<TelemetryRow>& rows) {
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (rows[k].drive_state == kOperationEnabled) return static_cast<int>(k);
  }
  return -1;
}

TEST(DriveBrake, ReleasedOnEnableAfterItsDelayWithTheMotorAtZeroVolts) {
  SimCore core(joint1(false, ""));
  const std::vector<TelemetryRow> r = run(core, 100, 20.0f, 1 << 30);
  const int e = first_enabled(r);
  ASSERT_GE(e, 1);
  const double q0 = r[0].q_rad;
  for (int k = 0; k < e; ++k) {
    const auto& row = r[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.brake_engaged, 1) << "cycle " << k;
    EXPECT_EQ(row.power_stage, kOpen) << "cycle " << k;
    EXPECT_EQ(row.current_A, 0.0) << "cycle " << k;
  }
  // Released at the SYNC of cycle e; the 30 ms delay ends with cycle e + 29 (its row is the
  // state at t = (e + 30) ms). The drive gives 0 V until then: the joint does not move (the
  // brake holds it against gravity, 990 N·m at q = 0 < 20000 N·m).
  for (int k = e; k < e + 30; ++k) {
    const auto& row = r[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.power_stage, kOn) << "cycle " << k;
    EXPECT_EQ(row.v_c_V, 0.0) << "cycle " << k;
    EXPECT_EQ(row.q_rad, q0) << "cycle " << k;
    EXPECT_EQ(row.brake_engaged, k < e + 29 ? 1 : 0) << "cycle " << k;
  }
  EXPECT_GT(r[static_cast<std::size_t>(e + 30)].v_c_V, 1.0) << "the setpoint from cycle e + 30";
  EXPECT_NE(r[99].q_rad, q0);
}

// The controller is told Operation enabled only once the brake is open: its feedback says
// Switched on while the brake opens, Operation enabled first in the cycle whose setpoint the
// drive applies (so a loop and a trajectory started on it never run against a closed brake).
TEST(DriveBrake, OperationEnabledIsReportedOnlyOnceTheBrakeIsOpen) {
  SimCore core(joint1(false, ""));
  std::vector<int> reported;
  const std::vector<TelemetryRow> r = run(core, 100, 20.0f, 1 << 30, 1 << 30, &reported);
  const int e = first_enabled(r);
  ASSERT_GE(e, 1);
  int first_reported = -1;
  for (std::size_t k = 0; k < reported.size() && first_reported < 0; ++k) {
    if (reported[k] == kOperationEnabled) first_reported = static_cast<int>(k);
  }
  for (int k = e + 1; k < e + 30; ++k) {
    EXPECT_EQ(reported[static_cast<std::size_t>(k)], static_cast<int>(c4::State::kSwitchedOn)) << "cycle " << k;
    EXPECT_EQ(r[static_cast<std::size_t>(k - 1)].v_c_V, 0.0) << "cycle " << k - 1;
  }
  ASSERT_EQ(first_reported, e + 30) << "the feedback of the cycle the setpoint first applies";
  // Its row shows the setpoint applied with the brake open (released by the end of e + 29).
  EXPECT_GT(r[static_cast<std::size_t>(first_reported)].v_c_V, 1.0);
  EXPECT_EQ(r[static_cast<std::size_t>(first_reported - 1)].brake_engaged, 0);
}

TEST(DriveBrake, DriveFaultOpensThePowerStageAtOnceAndTheBrakeStopsTheJoint) {
  const int c = 80;  // well after the brake opened (enabled at about cycle 3, + 30)
  SimCore core(joint1(false, "drive_fault:joint=1,cycle=80,code=0x5530"));
  const std::vector<TelemetryRow> r = run(core, 400, 20.0f, c);
  ASSERT_EQ(r[static_cast<std::size_t>(c - 1)].brake_engaged, 0);
  ASSERT_GT(std::fabs(r[static_cast<std::size_t>(c - 1)].qd_rad_s), 0.05) << "moving";
  ASSERT_NE(r[static_cast<std::size_t>(c - 1)].current_A, 0.0);
  for (int k = c; k < 400; ++k) {
    const auto& row = r[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.power_stage, kOpen) << "cycle " << k;
    EXPECT_EQ(row.current_A, 0.0) << "open: no current from the cycle the drive disables";
    // Engaged at the SYNC of cycle c, holding 20 ms later: from the end of cycle c + 19.
    EXPECT_EQ(row.brake_engaged, k >= c + 19 ? 1 : 0) << "cycle " << k;
  }
  for (int k = c; k < c + 19; ++k) {
    EXPECT_NE(r[static_cast<std::size_t>(k)].qd_rad_s, 0.0) << "coasting before the brake holds";
  }
  // At rest some cycles after the brake holds (kinetic torque 20000 N·m against at most 1226),
  // then held exactly.
  int rest = -1;
  for (int k = c + 19; k < 400 && rest < 0; ++k) {
    if (r[static_cast<std::size_t>(k)].qd_rad_s == 0.0) rest = k;
  }
  ASSERT_GT(rest, c + 19);
  EXPECT_LT(rest, c + 120);
  for (int k = rest; k < 400; ++k) {
    EXPECT_EQ(r[static_cast<std::size_t>(k)].qd_rad_s, 0.0) << "cycle " << k;
    EXPECT_EQ(r[static_cast<std::size_t>(k)].q_rad, r[static_cast<std::size_t>(rest)].q_rad);
  }
}

TEST(DriveBrake, LostCommandsFaultTheDriveWhichBrakes) {
  // The controller falls silent at cycle 80: the drive holds the setpoint 1 cycle, gives 0 V
  // (power stage on) and faults with the RPDO timeout after 20 stale cycles (cycle 99):
  // open from that cycle, brake holding 20 ms later.
  SimCore core(joint1(false, ""));
  const std::vector<TelemetryRow> r = run(core, 300, 20.0f, 1 << 30, 80);
  ASSERT_EQ(r[79].brake_engaged, 0);
  for (int k = 80; k < 300; ++k) {
    const auto& row = r[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.power_stage, k < 99 ? kOn : kOpen) << "cycle " << k;
    EXPECT_EQ(row.brake_engaged, k < 99 + 19 ? 0 : 1) << "cycle " << k;
  }
  EXPECT_EQ(core.drive(0).error_code(), dp::emcy::code::kRpdoTimeout);
  EXPECT_EQ(r[299].qd_rad_s, 0.0) << "at rest, held by the brake";
}

TEST(DriveBrake, DynamicBrakingShortsTheArmatureWhenTheDriveDisables) {
  const int c = 80;
  const SimCoreConfig cfg = joint1(true, "drive_fault:joint=1,cycle=80,code=0x5530");
  SimCore core(cfg);
  const std::vector<TelemetryRow> r = run(core, 120, 20.0f, c);
  const auto& d = cfg.model.joints[0].drive;
  for (int k = c; k < c + 19; ++k) {
    const auto& row = r[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.power_stage, kShorted) << "cycle " << k;
    // 0 V across the armature: i = −k_v ω_m / R_a with ω_m = k_r q̇ at the row's instant.
    const double i = -d.k_v_V_s_rad * d.gear_ratio * row.qd_rad_s / d.R_a_ohm;
    ASSERT_LT(std::fabs(i), d.I_max_A);
    ASSERT_GT(std::fabs(i), 1e-3);
    EXPECT_NEAR(row.current_A, i, 1e-12 * std::fabs(i)) << "cycle " << k;
  }
}

// --- The end of a controlled stop: torque until the brake holds ------------------------------

// The PUMA's shoulder (joint 2) alone driven, the others held, in the default scenario's start
// pose (gravity loaded: about 50 N·m at the link). A stand-in loop holds it where it is (PI on
// the TRUE angle, the truth of the plant: this is a test of the drive, not of a controller);
// at cycle `stop_at` it sends `stop_cw` (Disable operation: the end of a controlled stop at
// rest, transition 5; or Disable voltage: STO) with its last setpoint from then on.
std::vector<TelemetryRow> hold_then_stop(std::uint16_t stop_cw, int stop_at, int cycles) {
  SimCoreConfig c;
  c.model = dservo::sim::load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/puma560.yaml");
  c.joints = {2};
  c.period_s = 0.001;
  dservo::sim::JointVector q0(6);
  q0 << 0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0;
  c.initial_q_rad = q0;
  SimCore core(c);
  std::vector<TelemetryRow> rows;
  boot_and_start(core, 2);
  std::uint16_t cw = 0;
  dp::E2ECheckerState fb_rx;
  double q = q0[1], qd = 0.0, integral = 0.0;
  float volts = 0.0f;
  for (int k = 0; k < cycles; ++k) {
    for (const dp::Frame& x : core.begin_cycle()) {
      dp::Feedback fb;
      if (dp::receive_feedback_bound(2, dp::feedback_checker_config(2), fb_rx, x,
                                     core.sync_counter(), fb)
              .status == dp::CodecStatus::kOk) {
        cw = k >= stop_at ? stop_cw : c4::controlword_toward_operation_enabled(fb.state, cw);
      }
    }
    if (k < stop_at) {
      const bool driving = !rows.empty() && rows.back().power_stage == kOn && rows.back().brake_engaged == 0;
      const double e = q0[1] - q;
      if (driving) integral += e * c.period_s;
      volts = driving ? static_cast<float>(400.0 * e + 8000.0 * integral - 2.0 * qd) : 0.0f;
    }
    dp::Frame cmd;
    dp::encode_command_bound(2, {cw, dp::SetpointKind::kVoltage, dp::voltage_to_raw(volts).raw},
                             core.sync_counter(), cmd);
    core.on_frame(cmd);
    rows.push_back(core.end_cycle().rows[0]);
    q = rows.back().q_rad;
    qd = rows.back().qd_rad_s;
  }
  return rows;
}

// The largest |q(k) - q(stop_at - 1)| over the cycles from stop_at on.
double sag_rad(const std::vector<TelemetryRow>& r, int stop_at) {
  double m = 0.0;
  for (std::size_t k = static_cast<std::size_t>(stop_at); k < r.size(); ++k) {
    m = std::max(m, std::fabs(r[k].q_rad - r[static_cast<std::size_t>(stop_at - 1)].q_rad));
  }
  return m;
}

// Disable operation at rest (a controlled stop's end): the power stage keeps the loop's last
// voltage for the brake's 20 ms engage delay and opens once the brake holds; the joint does
// not sag. Disable voltage (STO) opens at once and the joint falls for those 20 ms. Measured
// 2026-12-15 (this test prints them): sag 0.0002 mrad after Disable operation, 1.135 mrad
// after Disable voltage; before the drive held torque for the engage delay, Disable operation
// opened at once and sagged the same 1.135 mrad.
TEST(DriveBrake, AControlledDisableHoldsTorqueUntilTheBrakeHolds) {
  const int stop = 1200, cycles = 1300;
  const std::vector<TelemetryRow> ss1 = hold_then_stop(c4::cw::kCmdDisableOperation, stop, cycles);
  const std::vector<TelemetryRow> sto = hold_then_stop(c4::cw::kCmdDisableVoltage, stop, cycles);
  ASSERT_EQ(ss1[stop - 1].drive_state, kOperationEnabled);
  ASSERT_EQ(ss1[stop - 1].brake_engaged, 0);
  ASSERT_GT(std::fabs(ss1[stop - 1].current_A), 0.5) << "the loop holds gravity";
  ASSERT_LT(std::fabs(ss1[stop - 1].qd_rad_s), 1e-4) << "at rest";
  const double hold_V = ss1[stop - 1].v_c_V;
  for (int k = stop; k < cycles; ++k) {
    const auto& row = ss1[static_cast<std::size_t>(k)];
    EXPECT_EQ(row.drive_state, static_cast<int>(c4::State::kSwitchedOn)) << "cycle " << k;
    // On with the last voltage for 20 cycles (the brake holding from the end of cycle stop + 19),
    // open from then on.
    EXPECT_EQ(row.power_stage, k < stop + 20 ? kOn : kOpen) << "cycle " << k;
    EXPECT_EQ(row.v_c_V, k < stop + 20 ? hold_V : 0.0) << "cycle " << k;
    EXPECT_EQ(row.brake_engaged, k >= stop + 19 ? 1 : 0) << "cycle " << k;
    const auto& s = sto[static_cast<std::size_t>(k)];
    EXPECT_EQ(s.power_stage, kOpen) << "STO: open at once, cycle " << k;
    EXPECT_EQ(s.current_A, 0.0) << "cycle " << k;
  }
  const double sag_ss1 = sag_rad(ss1, stop), sag_sto = sag_rad(sto, stop);
  std::printf("sag after the stop: controlled disable %.4f mrad, STO %.4f mrad\n", sag_ss1 * 1e3,
              sag_sto * 1e3);
  EXPECT_GT(sag_sto, 1e-3) << "the unpowered joint falls for the engage delay";
  EXPECT_LT(sag_ss1, 0.02 * sag_sto);
  EXPECT_EQ(ss1[cycles - 1].qd_rad_s, 0.0) << "held by the brake";
}

}  // namespace
