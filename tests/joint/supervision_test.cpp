// Supervision of the closed loop and the fault reactions, against the drive in the test process
// (scripted_drive.hpp): each fault kind detected in a stated number of cycles, from the drive's
// true state or the stand-in fault; SS1 bumpless and on the configured ramp (against the ramp's
// closed form); STO in the cycle of the fault; escalation; the refusal of ss1 where the loop
// has no valid feedback; NMT stop/reset during motion and a fault reset that hold where the
// joint is. Time is the cycle number only.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "dservo/joint/joint.hpp"
#include "joint_rig.hpp"
#include "textbook_joint.hpp"

namespace dservo::joint {
namespace {

using dservo::testing::textbook_config;
namespace cw = dp::cia402::cw;

constexpr double kKr = 100;  // textbook_config's gear ratio: the drive's theta is motor side

std::size_t idx(FaultKind k) {
  return static_cast<std::size_t>(k);
}

uint16_t last_controlword(const Rig<>& r) {
  for (std::size_t i = r.sent.size(); i-- > 0;) {
    if (r.sent[i].id == 0x201) return static_cast<uint16_t>(r.sent[i].data[2] | (r.sent[i].data[3] << 8));
  }
  return 0xFFFF;
}

// Runs until the trajectory time reaches t_s (the loop closed all the way).
void run_to_time(Rig<>& r, double t_s) {
  for (int i = 0; i < 5000 && r.out.telemetry.t_s < t_s - 1e-9; ++i) r.run(1);
  ASSERT_EQ(r.joint.phase(), Phase::kRunning);
}

// Following error: the voltage limit (30 V) leaves the joint far behind a 0.3 s move; the
// fault comes in the 20th consecutive cycle (0x6066 20 ms at 1 ms) of |q_d - q| > 0.25 rad
// (0x6065), q from the drive's true state.
TEST(JointSupervision, FollowingErrorFiresInTheTwentiethCycleBeyondTheWindow) {
  JointConfig c = textbook_config();
  c.servo.v_max_V = 30;
  c.trajectory.duration_s = 0.3;
  c.supervision.saturation_time_s = 10;  // saturation out of the way
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  int64_t first_over = -1;
  for (int k = 0; k < 1000 && r.joint.fault() == FaultKind::kNone; ++k) {
    r.run(1);
    const Telemetry& tm = r.out.telemetry;
    const double e = std::fabs(tm.q_d_rad - r.drive.theta_rad / kKr);
    if (first_over < 0 && e > c.supervision.following_error_window_rad) first_over = tm.cycle;
  }
  ASSERT_EQ(r.joint.fault(), FaultKind::kFollowingError);
  ASSERT_GE(first_over, 0);
  const Counters n = r.joint.counters();
  EXPECT_EQ(n.faults_by_kind[idx(FaultKind::kFollowingError)], 1u);
  const int64_t fired = n.fault_first_cycle[idx(FaultKind::kFollowingError)];
  EXPECT_EQ(fired, r.out.telemetry.cycle);
  EXPECT_NEAR(static_cast<double>(fired - first_over + 1), 20.0, 1.0);  // quantisation: +-1
  EXPECT_EQ(r.emcys_since(0).back().error_code, 0x8611);
  EXPECT_EQ(r.joint.phase(), Phase::kStopping);  // default reaction: ss1
  EXPECT_EQ(r.out.telemetry.reaction, ReactionState::kSs1);
}

// Saturation: with 20 V against a 0.3 s move every command is clipped; the fault comes when the
// supervisor has seen 50 clipped commands in a row (50 ms at 1 ms).
TEST(JointSupervision, SaturationFiresAfterTheConfiguredTimeAtTheLimit) {
  JointConfig c = textbook_config();
  c.servo.v_max_V = 20;
  c.trajectory.duration_s = 0.3;
  c.supervision.following_error_window_rad = 100;  // following error out of the way
  c.supervision.saturation_time_s = 0.05;
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  int64_t first_clipped = -1;
  for (int k = 0; k < 1000 && r.joint.fault() == FaultKind::kNone; ++k) {
    r.run(1);
    const Telemetry& tm = r.out.telemetry;
    if (first_clipped < 0 && tm.saturated && std::fabs(tm.v_c_V) >= 20 - 1e-9) {
      first_clipped = tm.cycle;
    }
  }
  ASSERT_EQ(r.joint.fault(), FaultKind::kSaturation);
  ASSERT_GE(first_clipped, 0);
  const int64_t fired = r.joint.counters().fault_first_cycle[idx(FaultKind::kSaturation)];
  // The commands of cycles first .. first + 49 are seen in cycles first + 1 .. first + 50.
  EXPECT_EQ(fired - first_clipped, 50);
  EXPECT_EQ(r.emcys_since(0).back().error_code, 0x2310);
}

// Feedback jump: at 5 rad/s and 1 ms the joint moves at most 5 mrad per cycle; a step above
// 2 x that (+ 2 counts) is implausible. 8 mrad passes, 50 mrad is torque off in its cycle.
TEST(JointSupervision, FeedbackJumpIsTorqueOffInTheCycleItArrives) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 0.3);
  r.drive.theta_rad += 0.008 * kKr;
  r.run(1);
  EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
  r.run(20);
  r.drive.theta_rad += 0.05 * kKr;
  const std::size_t mark = r.sent.size();
  const uint32_t jump_cycle = r.cycle;
  r.run(1);
  ASSERT_EQ(r.joint.fault(), FaultKind::kFeedbackJump);
  EXPECT_EQ(r.joint.counters().fault_first_cycle[idx(FaultKind::kFeedbackJump)], jump_cycle);
  EXPECT_EQ(r.joint.phase(), Phase::kFault);
  EXPECT_EQ(r.out.telemetry.reaction, ReactionState::kSto);
  // STO: this cycle's RPDO1 is disable voltage with a zero setpoint.
  const auto rpdo = r.sent_since(mark, 0x201);
  ASSERT_EQ(rpdo.size(), 1u);
  EXPECT_EQ(rpdo[0].data[2] | (rpdo[0].data[3] << 8), cw::kCmdDisableVoltage);
  EXPECT_EQ(rpdo[0].data[4] | (rpdo[0].data[5] << 8), 0);
  EXPECT_EQ(r.emcys_since(mark).at(0).error_code, 0x7300);
  EXPECT_EQ(r.joint.counters().sto_stops, 1u);
}

// The first cycle with the loop closed is judged against the feedback it closed on.
TEST(JointSupervision, FeedbackJumpInTheFirstClosedCycleIsCaught) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  r.drive.theta_rad += 0.05 * kKr;
  r.run(1);
  EXPECT_EQ(r.joint.fault(), FaultKind::kFeedbackJump);
}

// Frozen encoder mid-move: the count repeats while the reference moves on; torque off once 50
// readings are equal (the last good one and 49 repeats).
TEST(JointSupervision, FrozenEncoderFiresWithinFiftyCycles) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 0.4);
  r.drive.freeze_encoder = true;
  const uint32_t frozen_from = r.cycle;
  for (int k = 0; k < 200 && r.joint.fault() == FaultKind::kNone; ++k) r.run(1);
  ASSERT_EQ(r.joint.fault(), FaultKind::kFeedbackFrozen);
  const uint32_t fired = r.joint.counters().fault_first_cycle[idx(FaultKind::kFeedbackFrozen)];
  EXPECT_EQ(fired - frozen_from, 48u);  // readings of cycles frozen_from - 1 .. fired: 50 equal
  EXPECT_EQ(r.joint.phase(), Phase::kFault);
  EXPECT_EQ(last_controlword(r), cw::kCmdDisableVoltage);
  EXPECT_EQ(r.emcys_since(0).back().error_code, 0x7300);
}

// A joint holding against a constant load (gravity's stand-in) reads one count for long runs:
// the frozen rule is reached and judged, and never fires (the reference and the drive's
// velocity stand still).
TEST(JointSupervision, HoldingAgainstALoadIsNotFrozenFeedback) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 1.2);  // the move has ended
  r.drive.load_V = 150;
  r.run(5000);
  EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
  EXPECT_EQ(r.joint.phase(), Phase::kRunning);
  EXPECT_GE(r.joint.supervision_peaks().frozen_cycles, 50u);  // the rule's length was reached
  EXPECT_NEAR(r.drive.theta_rad / kKr, 0.5, 1e-3);            // and the joint holds
}

TEST(JointSupervision, SyncLostAndBusLostAreTorqueOffAtOnce) {
  for (const bool sync : {true, false}) {
    Rig<> r(textbook_config());
    ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
    run_to_time(r, 0.5);
    StepInputs in;
    in.sync_lost = sync;
    in.bus_lost = !sync;
    const std::size_t mark = r.sent.size();
    r.step(r.drive.produce(), in);
    const FaultKind k = sync ? FaultKind::kSyncLost : FaultKind::kBusLost;
    EXPECT_EQ(r.joint.fault(), k);
    EXPECT_EQ(r.joint.phase(), Phase::kFault);
    const auto rpdo = r.sent_since(mark, 0x201);
    ASSERT_EQ(rpdo.size(), 1u);
    EXPECT_EQ(rpdo[0].data[2] | (rpdo[0].data[3] << 8), cw::kCmdDisableVoltage);
    EXPECT_EQ(r.emcys_since(mark).at(0).error_code, 0x8100);
  }
}

// Feedback quality: more than K cycles without valid feedback in the last N faults, in the
// first cycle with valid feedback that finds them there, even though no gap lasts
// feedback_missing_cycles. With N = 20, K = 3: a TPDO1 lost every 5th cycle puts 4 in a
// window of 20 and fires in the cycle after the 4th loss; every 7th puts at most 3 in any
// window and never fires.
TEST(JointSupervision, FeedbackQualityFiresWhenTheWindowHoldsMoreThanItsMax) {
  for (const uint32_t every : {5u, 7u}) {
    JointConfig c = textbook_config();
    c.supervision.feedback_window_cycles = 20;
    c.supervision.feedback_window_bad_max = 3;
    Rig<> r(c);
    ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
    r.run(30);
    const std::size_t mark = r.sent.size();
    uint32_t k = 0, lost = 0;
    int64_t fourth_loss = -1;
    r.tamper = [&](std::vector<dp::Frame>& v) {
      if (k++ % every != 0) return;
      v.erase(std::remove_if(v.begin(), v.end(), [](const dp::Frame& f) { return f.id == 0x181; }), v.end());
      if (++lost == 4) fourth_loss = r.cycle;
    };
    for (int n = 0; n < 500 && r.joint.fault() == FaultKind::kNone; ++n) r.run(1);
    if (every == 7) {
      EXPECT_EQ(r.joint.fault(), FaultKind::kNone) << "at most 3 lost in any 20 cycles";
      EXPECT_EQ(r.joint.phase(), Phase::kRunning);
      continue;
    }
    ASSERT_EQ(r.joint.fault(), FaultKind::kFeedbackQuality);
    const Counters n = r.joint.counters();
    EXPECT_EQ(n.faults_by_kind[idx(FaultKind::kFeedbackQuality)], 1u);
    EXPECT_EQ(n.fault_first_cycle[idx(FaultKind::kFeedbackQuality)], fourth_loss + 1);
    const auto e = r.emcys_since(mark);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(e[0].error_code, 0xFF01);
    EXPECT_EQ(r.joint.phase(), Phase::kStopping) << "default reaction: ss1 (the loop keeps most feedback)";
  }
}

// The defaults (N = 200, K = 15; firmware/app/README.md): 10 % of the feedback lost at random
// fires (median 160 cycles, 99th percentile 373 for a Bernoulli loss); 1 % does not in a run
// of 5000 cycles (per 2000-cycle run below 4.3e-8). One fixed random sequence each, so the
// test is deterministic.
TEST(JointSupervision, FeedbackQualityDefaultsFireAtTenPercentNotAtOne) {
  for (const double rate : {0.10, 0.01}) {
    Rig<> r(textbook_config());
    ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
    std::mt19937 rng(12345);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    uint32_t lost = 0;
    r.tamper = [&](std::vector<dp::Frame>& v) {
      if (u(rng) >= rate) return;
      ++lost;
      v.erase(std::remove_if(v.begin(), v.end(), [](const dp::Frame& f) { return f.id == 0x181; }), v.end());
    };
    const uint32_t start = r.cycle;
    for (int n = 0; n < 5000 && r.joint.fault() == FaultKind::kNone; ++n) r.run(1);
    std::printf("%.0f %% lost: %u lost in %u cycles, fault %s\n", rate * 100, lost, r.cycle - start,
                to_string(r.joint.fault()));
    if (rate > 0.05) {
      EXPECT_EQ(r.joint.fault(), FaultKind::kFeedbackQuality);
      EXPECT_LT(r.cycle - start, 600u);
    } else {
      EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
      EXPECT_GT(lost, 20u);
    }
  }
}


// The SS1 from the middle of the move (the reference's q'' is 0 there): an NMT stop.
struct Ss1Run {
  std::vector<Telemetry> rows;  // from 300 cycles before the stop
  std::vector<double> qdot;     // the drive's true joint velocity, per row
  std::size_t stop_row = 0;     // the row of the stop's first cycle
  StopRecord record{};
};

// `load_V` comes on `load_lead` cycles before the stop (0: none): the joint is off its
// reference when the stop begins.
Ss1Run run_ss1(const JointConfig& c, double stop_at_s, int cycles_after, double load_V = 0,
               int load_lead = 0) {
  Ss1Run s;
  Rig<> r(c);
  EXPECT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, stop_at_s - 0.3);
  for (int k = 0; k < 300; ++k) {
    if (load_lead > 0 && k == 300 - load_lead) r.drive.load_V = load_V;
    r.run(1);
    s.rows.push_back(r.out.telemetry);
    s.qdot.push_back(r.drive.omega_rad_s / kKr);
  }
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x02, 0x41));
  r.step(in);
  s.stop_row = s.rows.size();
  s.rows.push_back(r.out.telemetry);
  s.qdot.push_back(r.drive.omega_rad_s / kKr);
  for (int k = 0; k < cycles_after; ++k) {
    r.run(1);
    s.rows.push_back(r.out.telemetry);
    s.qdot.push_back(r.drive.omega_rad_s / kKr);
  }
  EXPECT_GE(r.joint.stops().log_size(), 1u);
  if (r.joint.stops().log_size() > 0) s.record = r.joint.stops().log()[0];
  return s;
}

double max_step_V(const Ss1Run& s, std::size_t from, std::size_t to) {
  double m = 0;
  for (std::size_t i = from + 1; i < to; ++i) {
    m = std::max(m, std::fabs(s.rows[i].v_c_V - s.rows[i - 1].v_c_V));
  }
  return m;
}

// Bumpless: the step of v_c into the stop's first cycle is a small fraction of the loop's
// largest per-cycle change over the 300 cycles before; then the joint decelerates at the
// configured 5 rad/s^2 and comes to rest where the ramp's closed form says, in its time.
TEST(JointSafeStop, Ss1IsBumplessAndFollowsTheConfiguredRamp) {
  const JointConfig c = textbook_config();
  const Ss1Run s = run_ss1(c, 0.55, 800);
  ASSERT_EQ(s.record.reaction, FaultReaction::kSs1);
  ASSERT_EQ(s.record.outcome, StopOutcome::kRest);
  const double normal = max_step_V(s, 0, s.stop_row);
  const double step = std::fabs(s.rows[s.stop_row].v_c_V - s.rows[s.stop_row - 1].v_c_V);
  EXPECT_GT(normal, 0.0);
  EXPECT_LT(step, 0.5 * normal) << "step " << step << " V, normal " << normal << " V";
  EXPECT_NEAR(s.record.step_V, step, 1e-12);

  // The ramp's closed form from (u0, 0) with u0 >= d^2 / j: time u0/d + d/j, distance
  // u0^2/(2d) + u0 d/(2j).
  const double d = c.stop.deceleration_rad_s2, j = c.stop.jerk_rad_s3;
  const double u0 = s.record.start_qdot_rad_s;
  ASSERT_GT(u0, d * d / j);
  const double T_stop = u0 / d + d / j, dist = u0 * u0 / (2 * d) + u0 * d / (2 * j);
  EXPECT_NEAR(s.record.ramp_time_s, T_stop, 2e-3);  // the reference's q'' is ~0, not exactly
  EXPECT_NEAR(s.record.distance_rad, dist, 2e-3);
  // In the constant-deceleration phase (d/j .. T_stop - d/j) the true velocity falls at d.
  const std::size_t a = s.stop_row + static_cast<std::size_t>((d / j + 0.02) / 1e-3);
  const std::size_t b = s.stop_row + static_cast<std::size_t>((T_stop - d / j - 0.02) / 1e-3);
  ASSERT_LT(a + 20, b);
  const double decel = (s.qdot[a] - s.qdot[b]) / (static_cast<double>(b - a) * 1e-3);
  EXPECT_NEAR(decel, d, 0.05 * d);
  std::printf("ss1: step %.4g V (normal max %.4g V), u0 %.4f rad/s, time %.4f s (closed form "
              "%.4f), distance %.5f rad (closed form %.5f), deceleration %.4f rad/s^2\n",
              step, normal, u0, s.record.ramp_time_s, T_stop, s.record.distance_rad, dist, decel);
  // At rest, torque off by disable operation within the ramp's time + rest_cycles + 50 ms.
  const double took_s = static_cast<double>(s.record.end_cycle - s.record.cycle) * 1e-3;
  EXPECT_LT(took_s, T_stop + c.stop.rest_cycles * 1e-3 + 0.05);
  EXPECT_GE(took_s, T_stop);
}

// Bumpless with the joint off its reference when the stop begins (a load came on 20 cycles
// before): the ramp starts at the measured state, so the position error term drops at once;
// the integrator takes the difference and v_c goes on without a step.
TEST(JointSafeStop, Ss1FromATrackingErrorIsBumpless) {
  const JointConfig c = textbook_config();
  const Ss1Run s = run_ss1(c, 0.55, 600, 100.0, 20);
  ASSERT_EQ(s.record.reaction, FaultReaction::kSs1);
  const std::size_t k = s.stop_row;
  const double e_before = std::fabs(s.rows[k - 1].q_d_rad - s.rows[k - 1].q_rad);
  // The loop's own per-cycle change while it fights the load, and the stop's first cycle
  // against the straight continuation of the two cycles before it.
  const double normal = max_step_V(s, k - 20, k);
  const double continued = 2 * s.rows[k - 1].v_c_V - s.rows[k - 2].v_c_V;
  const double jump = std::fabs(s.rows[k].v_c_V - continued);
  std::printf("ss1 off the reference: |e| %.4g rad before, |dv_c| %.4g V at the stop, %.4g V "
              "off the continuation (loop's max per-cycle change %.4g V)\n",
              e_before, std::fabs(s.rows[k].v_c_V - s.rows[k - 1].v_c_V), jump, normal);
  EXPECT_GT(e_before, 1e-3);
  EXPECT_LT(jump, 0.25 * normal);
  EXPECT_EQ(s.record.outcome, StopOutcome::kRest);
}

// Escalation: a load beyond what the drive can counter during the ramp: the joint does not
// follow, the stop ends in STO (disable voltage).
TEST(JointSafeStop, JointNotFollowingTheRampEscalatesToSto) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 0.55);
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x02, 0x41));
  r.step(in);
  ASSERT_EQ(r.joint.phase(), Phase::kStopping);
  r.drive.load_V = 2000;  // 4x the 500 V limit
  for (int k = 0; k < 500 && r.joint.stops().log_size() == 0; ++k) r.run(1);
  ASSERT_EQ(r.joint.stops().log_size(), 1u);
  const StopRecord& s = r.joint.stops().log()[0];
  EXPECT_EQ(s.outcome, StopOutcome::kEscalated);
  EXPECT_TRUE(s.escalated_by == FaultKind::kFollowingError ||
              s.escalated_by == FaultKind::kSaturation);
  EXPECT_EQ(r.joint.counters().escalations, 1u);
  EXPECT_EQ(last_controlword(r), cw::kCmdDisableVoltage);
}

TEST(JointSafeStop, StopNotAtRestByTheTimeoutEscalatesToSto) {
  JointConfig c = textbook_config();
  c.stop.timeout_s = 0.05;  // the ramp from 0.94 rad/s takes 0.29 s
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 0.55);
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x02, 0x41));
  const uint32_t start = r.cycle;
  r.step(in);
  for (int k = 0; k < 200 && r.joint.stops().log_size() == 0; ++k) r.run(1);
  ASSERT_EQ(r.joint.stops().log_size(), 1u);
  const StopRecord& s = r.joint.stops().log()[0];
  EXPECT_EQ(s.outcome, StopOutcome::kTimeout);
  EXPECT_EQ(s.end_cycle - start, 50u);
  EXPECT_EQ(last_controlword(r), cw::kCmdDisableVoltage);
}

TEST(JointSafeStop, Ss1IsRefusedForKindsWithoutValidFeedback) {
  for (std::size_t i = 1; i < kFaultKinds; ++i) {
    const auto k = static_cast<FaultKind>(i);
    JointConfig c = textbook_config();
    c.reactions[i] = FaultReaction::kSs1;
    const ConfigCheck chk = check_config(c);
    if (ss1_allowed(k)) {
      EXPECT_TRUE(chk.ok()) << to_string(k);
    } else {
      EXPECT_EQ(chk.status, ConfigStatus::kBadReaction) << to_string(k);
      EXPECT_STREQ(chk.field, to_string(k));
    }
  }
  EXPECT_FALSE(ss1_allowed(FaultKind::kFeedbackJump));
  EXPECT_FALSE(ss1_allowed(FaultKind::kFeedbackFrozen));
  EXPECT_FALSE(ss1_allowed(FaultKind::kSyncLost));
  EXPECT_TRUE(ss1_allowed(FaultKind::kFollowingError));
}

// A following error configured to sto: torque off in the cycle it fires, no ramp.
TEST(JointSafeStop, ConfiguredStoReactionIsTakenInsteadOfSs1) {
  JointConfig c = textbook_config();
  c.servo.v_max_V = 30;
  c.trajectory.duration_s = 0.3;
  c.supervision.saturation_time_s = 10;
  c.reactions[idx(FaultKind::kFollowingError)] = FaultReaction::kSto;
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  for (int k = 0; k < 1000 && r.joint.fault() == FaultKind::kNone; ++k) r.run(1);
  ASSERT_EQ(r.joint.fault(), FaultKind::kFollowingError);
  EXPECT_EQ(r.joint.phase(), Phase::kFault);
  EXPECT_EQ(r.joint.counters().ss1_stops, 0u);
  EXPECT_EQ(last_controlword(r), cw::kCmdDisableVoltage);
}

// NMT reset node mid-move: a controlled stop first, then the reset; the node comes back and
// holds where it is, never rejoining the trajectory (which would carry it on to 0.5 rad).
TEST(JointNmtDuringMotion, ResetStopsFirstAndTheNodeComesBackHolding) {
  Rig<> r(textbook_config());
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  run_to_time(r, 0.45);
  std::vector<dp::Frame> in = r.drive.produce();
  in.push_back(nmt_frame(0x81, 0x41));
  r.step(in);
  EXPECT_EQ(r.joint.phase(), Phase::kStopping);
  EXPECT_EQ(r.joint.counters().nmt_resets, 0u);  // not yet
  ASSERT_TRUE(r.run_until(Phase::kRunning, 2000));
  const Counters n = r.joint.counters();
  EXPECT_EQ(n.nmt_stops, 1u);
  EXPECT_EQ(n.nmt_resets, 1u);
  EXPECT_EQ(n.stops_at_rest, 1u);
  EXPECT_EQ(n.holds, 1u);
  r.run(1);
  const double q_hold = r.out.telemetry.q_d_rad;
  EXPECT_LT(q_hold, 0.45);
  EXPECT_EQ(r.out.telemetry.reaction, ReactionState::kHolding);
  r.run(1500);
  EXPECT_EQ(r.out.telemetry.q_d_rad, q_hold);
  EXPECT_NEAR(r.drive.theta_rad / kKr, q_hold, 1e-3);
  EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
}

// Fault reset after a following error's SS1: no extra step, the loop closes again holding.
TEST(JointNmtDuringMotion, FaultResetRestartsHoldingWhereTheJointIs) {
  JointConfig c = textbook_config();
  c.servo.v_max_V = 30;
  c.trajectory.duration_s = 0.3;
  c.supervision.saturation_time_s = 10;
  Rig<> r(c);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 200));
  for (int k = 0; k < 1000 && r.joint.fault() == FaultKind::kNone; ++k) r.run(1);
  ASSERT_EQ(r.joint.fault(), FaultKind::kFollowingError);
  ASSERT_TRUE(r.run_until(Phase::kFault, 3000));  // the ramp, then torque off
  StepInputs reset;
  reset.fault_reset = true;
  r.step(r.drive.produce(), reset);
  EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
  ASSERT_TRUE(r.run_until(Phase::kRunning, 400));
  r.run(1);
  const double q_hold = r.out.telemetry.q_d_rad;
  r.run(500);
  EXPECT_EQ(r.out.telemetry.reaction, ReactionState::kHolding);
  EXPECT_EQ(r.out.telemetry.q_d_rad, q_hold);
  EXPECT_EQ(r.joint.counters().fault_resets, 1u);
  EXPECT_EQ(r.joint.fault(), FaultKind::kNone);
}

}  // namespace
}  // namespace dservo::joint
