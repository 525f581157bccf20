// Commanded motion in the joint's control step (control_step.hpp, motion_source.hpp): profile
// moves planned from the reference in force, the setpoint stream's Hermite segments with the
// torque offset, and the commanded stop, each closed around a motor integrated exactly over the
// period (the textbook joint: scheme 2, omega_n 10 rad/s, k_r 100).
//
// Independent truths: the quintic the knots were sampled from (Hermite interpolation is exact
// for a quintic), the paper's disturbance channel (bias = R_a/(k_t G_v) d, Fig. 3, with d the
// torque at the motor: the joint's torque over k_r), and the stop ramp's closed-form rest
// position (stop_ramp.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "dservo/joint/command_port.hpp"
#include "dservo/joint/control_step.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/trajectory/trajectory.hpp"
#include "textbook_joint.hpp"

namespace dservo::joint {
namespace {

using S = control::FloatScalars<double>;
using Sample = trajectory::Sample<double>;
namespace dp = dservo::protocol;

// k_m / (s (1 + s T_m)) of the textbook joint (G_v = 1: k_m = 1/k_v; T_m = R_a I / (k_v k_t),
// I = I_m + b_avg / k_r^2), integrated exactly for the voltage held over each period.
struct Loop {
  ControlStep<S> cs;
  JointConfig cfg = testing::textbook_config();
  Encoder enc = Encoder::make(cfg.encoder_cpr, cfg.k_r);
  double k_m = 0.5, T_m_s = 0.0375;
  double theta_rad = 0, omega_rad_s = 0;
  std::vector<double> v_V, q_d_rad, q_rad;
  uint32_t cycle = 0;

  explicit Loop(double disturbance_V_per_Nm = 0) {
    cfg.servo.disturbance_V_per_Nm = disturbance_V_per_Nm;
    EXPECT_TRUE(cs.init(cfg, enc).ok());
    cs.start(0, 0, /*hold=*/true);
  }
  dp::Feedback feedback() const {
    const double counts_per_rad = cfg.encoder_cpr / (2 * M_PI);
    dp::Feedback fb;
    fb.position_counts = dp::position_to_raw(theta_rad * counts_per_rad).raw;
    fb.velocity_raw = dp::velocity_to_raw(static_cast<float>(omega_rad_s * counts_per_rad)).raw;
    return fb;
  }
  // One cycle: the loop on this cycle's feedback, then the motor over the period.
  double step() {
    const dp::Feedback fb = feedback();
    DriveCommand cmd;
    EXPECT_TRUE(cs.apply(cycle, &fb, cmd));
    const double v = cmd.v_c_V, w_inf = k_m * v, a = std::exp(-cfg.servo.period_s / T_m_s);
    theta_rad += w_inf * cfg.servo.period_s + (omega_rad_s - w_inf) * T_m_s * (1 - a);
    omega_rad_s = w_inf + (omega_rad_s - w_inf) * a;
    v_V.push_back(v);
    q_d_rad.push_back(cs.q_d_rad());
    q_rad.push_back(theta_rad / cfg.k_r);
    ++cycle;
    return v;
  }
  void run(int n) {
    for (int i = 0; i < n; ++i) step();
  }
  // The largest |v_c(k) - v_c(k-1)| over cycles [from, to).
  double max_dv(std::size_t from, std::size_t to) const {
    double m = 0;
    for (std::size_t k = from < 1 ? 1 : from; k < to && k < v_V.size(); ++k) {
      m = std::fmax(m, std::fabs(v_V[k] - v_V[k - 1]));
    }
    return m;
  }
  Sample ref() const { return cs.reference(cycle); }
};

// A new move issued in the middle of a move is planned from the reference in force: position,
// velocity and acceleration go on, and the command changes per cycle no more than it does
// along a smooth move. The same new move planned from rest at the measured position (what a
// firmware that restarts its trajectory would do) steps the command: the check can fail.
TEST(CommandedMotion, NewMoveMidMoveGoesOnFromTheReferenceWithoutAStep) {
  Loop l;
  l.run(10);
  ASSERT_EQ(l.cs.begin_move_quintic(l.cycle, 0.5, 1.0), trajectory::Status::kOk);
  l.run(400);  // 0.4 s into the move: near its peak velocity
  const Sample before = l.ref();
  ASSERT_GT(std::fabs(before.qd), 0.5);
  const std::size_t k_switch = l.v_V.size();
  ASSERT_EQ(l.cs.begin_move_quintic(l.cycle, -0.2, 0.8), trajectory::Status::kOk);
  const Sample after = l.ref();
  EXPECT_NEAR(after.q, before.q, 1e-12);
  EXPECT_NEAR(after.qd, before.qd, 1e-12);
  EXPECT_NEAR(after.qdd, before.qdd, 1e-9);
  l.run(1200);
  const double smooth = l.max_dv(20, k_switch - 1);  // along the first move
  const double across = l.max_dv(k_switch - 2, k_switch + 20);
  std::printf("max |dv_c| per cycle: along the move %.4g V, across the new move %.4g V\n", smooth,
              across);
  EXPECT_LE(across, 1.5 * smooth + 1e-3);
  EXPECT_NEAR(l.q_rad.back(), -0.2, 2e-3);  // it arrived and rests at the new target
  EXPECT_NEAR(l.q_d_rad.back(), -0.2, 1e-12);

  Loop restart;  // the same switch, the new move planned from rest at the measured position
  restart.run(10);
  ASSERT_EQ(restart.cs.begin_move_quintic(restart.cycle, 0.5, 1.0), trajectory::Status::kOk);
  restart.run(400);
  restart.cs.start(restart.cycle, restart.feedback().position_counts, /*hold=*/true);
  ASSERT_EQ(restart.cs.begin_move_quintic(restart.cycle, -0.2, 0.8), trajectory::Status::kOk);
  restart.run(50);
  EXPECT_GT(restart.max_dv(k_switch - 2, k_switch + 20), 3 * across);
}

// A trapezoid move issued while moving: continuous position and velocity, every profile limit
// kept, at rest at the target when the profile says.
TEST(CommandedMotion, TrapezoidMoveFromAMovingStateKeepsItsLimitsAndArrives) {
  Loop l;
  ASSERT_EQ(l.cs.begin_move_quintic(l.cycle, 0.6, 1.0), trajectory::Status::kOk);
  l.run(300);
  const Sample before = l.ref();
  const trajectory::ProfileLimits<double> lim{0.4, 2.0, 1.0};
  ASSERT_EQ(l.cs.begin_move_trapezoid(l.cycle, -0.3, lim), trajectory::Status::kOk);
  EXPECT_NEAR(l.ref().q, before.q, 1e-12);
  EXPECT_NEAR(l.ref().qd, before.qd, 1e-12);
  const double end_s = static_cast<double>(l.cs.source().end_s());
  const uint32_t end_cycle = static_cast<uint32_t>(std::ceil(end_s / 0.001));
  double peak_qd_after_braking = 0;
  for (uint32_t c = l.cycle; c <= end_cycle + 10; ++c) {
    const Sample s = l.cs.reference(c);
    EXPECT_LE(std::fabs(s.qdd), 2.0 + 1e-12) << c;
    if (s.qd < 0) peak_qd_after_braking = std::fmax(peak_qd_after_braking, -s.qd);
  }
  EXPECT_LE(peak_qd_after_braking, 0.4 + 1e-12);
  EXPECT_GT(peak_qd_after_braking, 0.39);  // the move is long enough to cruise
  l.run(static_cast<int>(end_cycle - l.cycle) + 600);
  EXPECT_NEAR(l.q_d_rad.back(), -0.3, 1e-12);
  EXPECT_NEAR(l.q_rad.back(), -0.3, 2e-3);
  EXPECT_TRUE(l.cs.source().at_rest(static_cast<double>(l.cs.time_s(l.cycle))));
}

// Knots sampled every 4 cycles from a quintic: the stream's reference is the quintic at every
// cycle (Hermite interpolation is exact for a quintic), and the torque offset is linear
// between the knots.
TEST(CommandedMotion, StreamOfKnotsFromAQuinticIsThatQuinticAtEveryCycle) {
  Loop l;
  trajectory::Quintic<double> q;
  ASSERT_EQ(trajectory::Quintic<double>::make(0.0, 0.4, 0.0, 0.8, q), trajectory::Status::kOk);
  const uint32_t P = 4, first = 20;
  auto knot = [&](uint32_t c) { return q.at(0.001 * (c - first)); };
  auto tau = [](uint32_t c) { return 0.01 * c; };
  double worst = 0, worst_offset = 0;
  l.run(static_cast<int>(first));
  // The first segment blends from the held reference into the first knot ahead.
  ASSERT_EQ(l.cs.stream_to(l.cycle, first + P, knot(first + P), tau(first + P)), trajectory::Status::kOk);
  l.run(static_cast<int>(P));
  for (uint32_t a = first + P; a < first + 900; a += P) {
    ASSERT_EQ(l.cycle, a);
    ASSERT_EQ(l.cs.stream_segment(a, knot(a), tau(a), a + P, knot(a + P), tau(a + P)),
              trajectory::Status::kOk);
    for (uint32_t c = a; c < a + P; ++c) {
      const Sample s = l.cs.reference(c), t = knot(c);
      worst = std::fmax(worst, std::fabs(s.q - t.q));
      worst = std::fmax(worst, std::fabs(s.qd - t.qd) * 1e-3);
      worst = std::fmax(worst, std::fabs(s.qdd - t.qdd) * 1e-6);
      worst_offset = std::fmax(worst_offset, std::fabs(l.cs.torque_offset_Nm(c) - tau(c)));
    }
    l.run(static_cast<int>(P));
  }
  std::printf("stream against the quintic: worst %.3g (rad, rad/ms, rad/ms^2), offset %.3g N m\n",
              worst, worst_offset);
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worst_offset, 1e-12);
  EXPECT_NEAR(l.q_rad.back(), 0.4, 2e-3);
}

// The torque offset reaches the loop through the paper's disturbance channel: from the same
// loop state, an offset tau at the joint changes the command by R_a/(k_t G_v) * tau / k_r.
// Without a stream the planned table is used (here: none, so no bias).
TEST(CommandedMotion, TorqueOffsetEntersAsTheDisturbanceCompensationAtTheMotor) {
  const double Rd = 10.0 / 2.0;  // R_a / (k_t G_v) of the textbook joint
  const double tau_Nm = 30.0;
  double v[2] = {0, 0};
  for (int with = 0; with < 2; ++with) {
    Loop l(Rd);
    l.run(5);
    Sample b;
    b.q = 0;
    ASSERT_EQ(l.cs.stream_to(l.cycle, l.cycle + 4, b, with ? tau_Nm : 0.0), trajectory::Status::kOk);
    // An offset constant from the first knot on: that of the knot, at both ends.
    ASSERT_EQ(l.cs.stream_segment(l.cycle, b, with ? tau_Nm : 0.0, l.cycle + 4, b, with ? tau_Nm : 0.0),
              trajectory::Status::kOk);
    v[with] = l.step();
  }
  EXPECT_NEAR(v[1] - v[0], Rd * tau_Nm / 100.0, 1e-9);
  EXPECT_GT(std::fabs(v[1] - v[0]), 1.0);
}

// A stream that stops (a gap, a quick stop) keeps the offset in force at the switch through
// the stop and the hold that follows: the coupling torque it compensated does not vanish in a
// step; the reference comes to rest where the ramp's closed form says, and holds there.
TEST(CommandedMotion, CommandedStopKeepsTheOffsetAndRestsWhereTheRampSays) {
  Loop l(5.0);
  Sample b;
  b.q = 0.2;
  b.qd = 0.5;
  ASSERT_EQ(l.cs.stream_to(l.cycle, 200, b, 20.0), trajectory::Status::kOk);
  l.run(100);
  const double offset_at_stop = l.cs.torque_offset_Nm(l.cycle);
  EXPECT_NEAR(offset_at_stop, 10.0, 1e-9);  // half way along the segment
  const Sample from = l.ref();
  ASSERT_EQ(l.cs.begin_commanded_stop(l.cycle, {2.0, 50.0}), trajectory::Status::kOk);
  EXPECT_NEAR(l.ref().q, from.q, 1e-12);
  EXPECT_NEAR(l.ref().qd, from.qd, 1e-12);
  const double rest_q = static_cast<double>(l.cs.source().ramp().rest_position());
  const double stop_end_s = static_cast<double>(l.cs.source().ramp().end_s());
  l.run(static_cast<int>(std::ceil(stop_end_s / 0.001)) - static_cast<int>(l.cycle) + 1);
  EXPECT_NEAR(l.cs.torque_offset_Nm(l.cycle), offset_at_stop, 1e-12);
  EXPECT_NEAR(l.ref().q, rest_q, 1e-12);
  EXPECT_EQ(l.ref().qd, 0.0);
  l.cs.hold_reference(l.cycle);
  EXPECT_NEAR(l.cs.torque_offset_Nm(l.cycle), offset_at_stop, 1e-12);
  l.run(500);
  EXPECT_NEAR(l.q_rad.back(), rest_q, 2e-3);
  // Start-up (a fault reset, NMT start) returns to no offset.
  l.cs.start(l.cycle, l.feedback().position_counts, true);
  EXPECT_EQ(l.cs.torque_offset_Nm(l.cycle), 0.0);
}

}  // namespace
}  // namespace dservo::joint

// --- The command port (command_port.hpp): a scripted supervisor on the system bus, the port's
// intents applied to the loop above as the joint applies them.
namespace dservo::joint {
namespace {

namespace sys = dservo::protocol::system;

struct Supervisor {
  struct Node {
    dp::E2ESender cmd, sp, ka, kb;
  };
  Node nodes[8];
  uint8_t setpoint_id = 0;
  dp::Frame command(uint8_t node, uint16_t cw, int8_t mode, uint8_t start = 0) {
    sys::Command c{cw, mode, start, setpoint_id};
    dp::Frame f;
    EXPECT_EQ(sys::encode_command(node, c, nodes[node & 7].cmd, f), dp::CodecStatus::kOk);
    return f;
  }
  dp::Frame setpoint(uint8_t node, double target_rad, uint16_t duration_ms) {
    sys::Setpoint p{setpoint_id, sys::position_to_raw(target_rad).raw, duration_ms};
    dp::Frame f;
    EXPECT_EQ(sys::encode_setpoint(node, p, nodes[node & 7].sp, f), dp::CodecStatus::kOk);
    return f;
  }
  void knot(uint8_t node, uint8_t tag, const Sample& s, double tau_Nm, dp::Frame& a, dp::Frame& b) {
    sys::KnotPosition ka{static_cast<uint8_t>(tag & 0xF), sys::position_to_raw(s.q).raw,
                         sys::torque_offset_to_raw(tau_Nm, 10000).raw};
    sys::KnotVelocity kb{static_cast<uint8_t>(tag >> 4), sys::velocity_to_raw(s.qd).raw,
                         sys::acceleration_to_raw(s.qdd).raw};
    EXPECT_EQ(sys::encode_knot_position(node, ka, nodes[node & 7].ka, a), dp::CodecStatus::kOk);
    EXPECT_EQ(sys::encode_knot_velocity(node, kb, nodes[node & 7].kb, b), dp::CodecStatus::kOk);
  }
  static dp::Frame heartbeat() {
    dp::Frame f;
    dp::nmt::encode_heartbeat(sys::kSupervisorNodeId, dp::nmt::NodeState::kOperational, f);
    return f;
  }
};

// One joint: its port and its loop, stepped SYNC by SYNC with the frames of the window before.
struct PortRig {
  CommandPort port;
  Loop loop{5.0};
  uint8_t node;
  uint8_t sync = 0;
  std::vector<uint32_t> move_cycles, stop_cycles;
  std::vector<uint8_t> move_syncs;
  std::vector<StopReason> stops;
  PortOutputs out;
  uint32_t emcy = 0;

  explicit PortRig(uint8_t n) : node(n) {
    CommandPortConfig c;
    c.node_id = n;
    c.slot_start = n;
    c.stop_jerk_rad_s3 = 50;  // the textbook joint's feedforward turns jerk into dv_c/dt
    port.configure(c);
  }
  // `skip`: the joint misses that many SYNCs before this one (skipped cycles: never stepped).
  void step(const std::vector<dp::Frame>& window, uint32_t skip = 0) {
    for (const dp::Frame& f : window) port.receive(f);
    sync = sys::sync_add(sync, 1 + skip, 240);
    loop.cycle += skip;
    const double t = loop.cs.time_s(loop.cycle);
    JointSituation js;
    js.drive_ready = true;
    js.at_rest = loop.cs.source().at_rest(t);
    js.q_rad = loop.theta_rad / loop.cfg.k_r;
    js.q_d_rad = loop.cs.reference(loop.cycle).q;
    const CommandIntent in = port.at_sync(loop.cycle, sync, js, out);
    if (out.emcy_supervisor_lost) ++emcy;
    if (in.stop != StopReason::kNone) {
      EXPECT_EQ(loop.cs.begin_commanded_stop(loop.cycle, {in.stop_deceleration_rad_s2, in.stop_jerk_rad_s3}),
                trajectory::Status::kOk);
      stop_cycles.push_back(loop.cycle);
      stops.push_back(in.stop);
    }
    if (in.move) {
      EXPECT_EQ(loop.cs.begin_move_quintic(loop.cycle - in.move_late_cycles, in.target_rad, in.duration_s),
                trajectory::Status::kOk);
      move_cycles.push_back(loop.cycle);
      move_syncs.push_back(sync);
    }
    if (in.segment) {
      Sample k;
      k.q = in.knot_q_rad;
      k.qd = in.knot_qd_rad_s;
      k.qdd = in.knot_qdd_rad_s2;
      EXPECT_EQ(loop.cs.stream_to(loop.cycle, loop.cycle + in.knot_in_cycles, k, in.knot_torque_Nm),
                trajectory::Status::kOk);
    }
    loop.step();
  }
  // Shutdown, Switch on, Enable operation in `mode`, one SYNC each (a heartbeat with them).
  void enable(Supervisor& sup, int8_t mode) {
    step({Supervisor::heartbeat()});  // power-on: Not ready to switch on -> Switch on disabled
    step({sup.command(node, 0x06, mode)});
    step({sup.command(node, 0x07, mode)});
    step({sup.command(node, 0x0F, mode)});
    step({});
    ASSERT_EQ(port.state(), dp::cia402::State::kOperationEnabled);
    ASSERT_EQ(port.mode(), mode);
  }
};

// Three joints given one coordinated move, their commands sent in different SYNC windows (one
// joint per cycle, as the slot rule spreads them): all three moves begin in the same cycle,
// the one the start counter names, and arrive together.
TEST(CommandPort, CoordinatedMoveStartsInTheSameCycleOnEveryJoint) {
  Supervisor sup;
  std::vector<PortRig> j;
  for (uint8_t n = 0x41; n <= 0x43; ++n) j.emplace_back(n);
  for (auto& r : j) r.enable(sup, 1);
  const uint8_t start = sys::sync_add(j[0].sync, 30, 240);
  sup.setpoint_id = 1;
  for (int c = 0; c < 40; ++c) {
    for (std::size_t k = 0; k < j.size(); ++k) {
      std::vector<dp::Frame> w;
      if (c == 2 * static_cast<int>(k)) w.push_back(sup.setpoint(j[k].node, 0.3, 800));
      if (c == 2 * static_cast<int>(k) + 1) w.push_back(sup.command(j[k].node, 0x0F | 0x10, 1, start));
      j[k].step(w);
    }
  }
  for (auto& r : j) {
    ASSERT_EQ(r.move_cycles.size(), 1u);
    EXPECT_EQ(r.move_cycles[0], j[0].move_cycles[0]);  // 0 cycles skew
    EXPECT_NE(r.port.statusword() & dp::cia402::sw::kSetpointAcknowledge, 0);
  }
  for (auto& r : j) {
    EXPECT_EQ(r.move_syncs[0], start);  // at the SYNC the start counter names
    for (int c = 0; c < 1200; ++c) r.step({Supervisor::heartbeat()});
    EXPECT_NEAR(r.loop.q_rad.back(), 0.3, 2e-3);
    EXPECT_NE(r.port.statusword() & dp::cia402::sw::kTargetReached, 0);
  }
}

// A joint that misses the start SYNC itself (a skipped cycle: it never stepped that SYNC) starts
// in the next one as of the start cycle: from then on its reference is the on-time joint's.
TEST(CommandPort, AJointThatMissesTheStartSyncFollowsTheSameTrajectory) {
  Supervisor sup;
  PortRig on_time(0x41), skipped(0x42);
  on_time.enable(sup, 1);
  skipped.enable(sup, 1);
  sup.setpoint_id = 1;
  const uint8_t start = sys::sync_add(on_time.sync, 7, 240);
  on_time.step({sup.setpoint(0x41, 0.3, 800)});
  skipped.step({sup.setpoint(0x42, 0.3, 800)});
  on_time.step({sup.command(0x41, 0x1F, 1, start)});
  skipped.step({sup.command(0x42, 0x1F, 1, start)});
  for (int c = 0; c < 3; ++c) {
    on_time.step({});
    skipped.step({});
  }
  on_time.step({});   // SYNC start - 1
  skipped.step({});
  on_time.step({});   // the start SYNC
  skipped.step({}, 1);  // misses it: steps start + 1
  on_time.step({});
  ASSERT_EQ(on_time.move_syncs.size(), 1u);
  ASSERT_EQ(skipped.move_syncs.size(), 1u);
  EXPECT_EQ(on_time.move_syncs[0], start);
  EXPECT_EQ(skipped.move_syncs[0], sys::sync_add(start, 1, 240));
  ASSERT_EQ(on_time.loop.cycle, skipped.loop.cycle);
  for (uint32_t c = skipped.loop.cycle; c < skipped.loop.cycle + 900; c += 50) {
    EXPECT_NEAR(skipped.loop.cs.reference(c).q, on_time.loop.cs.reference(c).q, 1e-12) << c;
  }
  EXPECT_GT(on_time.loop.cs.reference(on_time.loop.cycle + 400).q, 0.1);
}

// A start counter that has passed refuses the set-point (bit 14): no joint starts late.
TEST(CommandPort, StartCounterThatHasPassedIsRefused) {
  Supervisor sup;
  PortRig r(0x41);
  r.enable(sup, 1);
  sup.setpoint_id = 2;
  const uint8_t passed = sys::sync_add(r.sync, 240 - 3, 240);  // three SYNCs ago
  r.step({sup.setpoint(0x41, 0.3, 800)});
  r.step({sup.command(0x41, 0x1F, 1, passed)});
  r.step({});
  EXPECT_TRUE(r.move_cycles.empty());
  EXPECT_NE(r.port.statusword() & dp::cia402::sw::kSetpointRefused, 0);
  EXPECT_EQ(r.port.counters().setpoints_refused, 1u);
}

// The supervisor's heartbeat lost during a move (0x1016: 250 ms): a controlled stop and hold
// (bit 15, one EMCY), never a jump; a new set-point resumes.
TEST(CommandPort, SupervisorLostStopsTheMoveAndANewSetpointResumes) {
  Supervisor sup;
  PortRig r(0x41);
  r.enable(sup, 1);
  sup.setpoint_id = 3;
  const uint32_t last_hb = r.loop.cycle;  // the heartbeat arrives in this window
  r.step({Supervisor::heartbeat(), sup.setpoint(0x41, 0.8, 1500)});
  r.step({sup.command(0x41, 0x1F, 1)});
  ASSERT_EQ(r.move_cycles.size(), 1u);
  for (int c = 0; c < 400 && r.stops.empty(); ++c) r.step({});
  ASSERT_EQ(r.stops.size(), 1u);
  EXPECT_EQ(r.stops[0], StopReason::kSupervisorLost);
  const uint32_t after = r.stop_cycles[0] - last_hb;
  EXPECT_GE(after, 250u);
  EXPECT_LE(after, 252u);
  EXPECT_EQ(r.emcy, 1u);
  EXPECT_NE(r.port.statusword() & dp::cia402::sw::kLinkStop, 0);
  const std::size_t k = r.loop.v_V.size();
  for (int c = 0; c < 800; ++c) r.step({});
  EXPECT_LE(r.loop.max_dv(k - 2, k + 50), 1.5 * r.loop.max_dv(5, k - 2) + 1e-3);
  const double held = r.loop.q_rad.back();
  EXPECT_LT(held, 0.8 - 0.05);  // it stopped short of the target
  for (int c = 0; c < 500; ++c) r.step({});
  EXPECT_NEAR(r.loop.q_rad.back(), held, 1e-3);  // and holds
  sup.setpoint_id = 4;
  r.step({Supervisor::heartbeat(), sup.setpoint(0x41, 0.8, 1000)});
  r.step({sup.command(0x41, 0x0F, 1)});
  r.step({sup.command(0x41, 0x1F, 1)});
  EXPECT_EQ(r.port.statusword() & dp::cia402::sw::kLinkStop, 0);
  ASSERT_EQ(r.move_cycles.size(), 2u);
}

// A CSP stream of knots every 4 SYNCs, sent with the protocol's lead, followed; then the
// knots stop (the supervisor's stream is lost): past the gap limit (3 knots) the joint comes to
// rest along the quick stop ramp, at the rest position the ramp gives, and holds it within
// 1 mrad over the next 0.5 s.
TEST(CommandPort, StreamLossStopsAtTheRampsRestPositionAndHolds) {
  Supervisor sup;
  PortRig r(0x41);
  r.enable(sup, 8);
  trajectory::Quintic<double> q;
  ASSERT_EQ(trajectory::Quintic<double>::make(0.0, 1.0, 0.0, 2.0, q), trajectory::Status::kOk);
  const uint8_t P = 4;
  // Knot tagged t is sent in cycle t - 2P (the lead); the stream starts 12 SYNCs ahead.
  const uint32_t first = r.loop.cycle + 12, lost = first + 800;
  std::vector<std::vector<dp::Frame>> windows(first + 2000);
  for (uint32_t c = first; c < lost; c += P) {
    dp::Frame a, b;
    // r.sync is the counter of the last SYNC stepped (cycle r.loop.cycle - 1).
    const uint8_t tag = sys::sync_add(r.sync, c - r.loop.cycle + 1, 240);
    sup.knot(0x41, tag, q.at(0.001 * (c - first)), 0.0, a, b);
    windows[c - 2 * P].push_back(a);
    windows[c - 2 * P + 1].push_back(b);
  }
  double worst_e = 0;
  uint32_t c0 = r.loop.cycle;
  for (uint32_t c = c0; c < lost + 700; ++c) {
    auto w = windows[c];
    if (c % 50 == 0) w.push_back(Supervisor::heartbeat());
    r.step(w);
    if (c > first + 20 && c < lost) worst_e = std::fmax(worst_e, std::fabs(r.loop.q_d_rad.back() - q.at(0.001 * (c - first)).q));
  }
  std::printf("stream: reference against the quintic %.3g rad; stopped at cycle %u (last knot %u)\n",
              worst_e, r.stop_cycles.empty() ? 0u : r.stop_cycles[0], lost - P);
  EXPECT_LT(worst_e, 1e-6);  // the knots' 1e-7 rad resolution
  ASSERT_EQ(r.stops.size(), 1u);
  EXPECT_EQ(r.stops[0], StopReason::kStreamGap);
  EXPECT_NE(r.port.statusword() & dp::cia402::sw::kLinkStop, 0);
  EXPECT_EQ(r.port.counters().stream_gaps, 1u);
  // Rest where the ramp's closed form says, then held.
  const double rest = static_cast<double>(r.loop.cs.source().ramp().rest_position());
  const std::size_t end = r.loop.q_rad.size();
  double excursion = 0;
  for (int c = 0; c < 500; ++c) {
    r.step({});
    excursion = std::fmax(excursion, std::fabs(r.loop.q_rad.back() - r.loop.q_rad[end - 1]));
  }
  std::printf("stream loss: rest %.6f rad (ramp %.6f), excursion over 0.5 s %.3g rad\n",
              r.loop.q_rad[end - 1], rest, excursion);
  EXPECT_NEAR(r.loop.q_d_rad.back(), rest, 1e-9);
  EXPECT_NEAR(r.loop.q_rad.back(), rest, 1e-3);
  EXPECT_LE(excursion, 1e-3);
}

// Frames that fail their check are counted and never acted on.
TEST(CommandPort, CorruptedCommandIsCountedAndIgnored) {
  Supervisor sup;
  PortRig r(0x41);
  r.enable(sup, 1);
  dp::Frame bad = sup.command(0x41, 0x02, 1);  // a quick stop, corrupted on the way
  bad.data[0] = static_cast<uint8_t>(bad.data[0] ^ 0x40);
  r.step({bad});
  r.step({});
  EXPECT_EQ(r.port.state(), dp::cia402::State::kOperationEnabled);
  EXPECT_EQ(r.port.counters().frames_rejected, 1u);
  EXPECT_TRUE(r.stops.empty());
}

}  // namespace
// The controller's events for the system bus (events_on_system_bus): in the own slot after
// TPDO1, one per slot in TPDO2's place, EMCY before heartbeat and oldest first; a newer
// heartbeat replaces a waiting one, a fifth EMCY pushes out the oldest; with the events off
// nothing is queued.
TEST(CommandPort, EventsGoOutOnePerOwnSlotEmcyFirstAndTheQueueKeepsTheNewest) {
  for (const bool on : {true, false}) {
    SCOPED_TRACE(on ? "events on" : "events off");
    CommandPortConfig c;
    c.node_id = 0x41;
    c.slot_start = 0x41;
    c.slot_period = 1;
    c.events_on_system_bus = on;
    CommandPort port;
    port.configure(c);
    const auto heartbeat = [](dp::nmt::NodeState st) {
      dp::Frame f;
      EXPECT_TRUE(dp::nmt::encode_heartbeat(0x41, st, f));
      return f;
    };
    const auto emcy = [](uint16_t code) {
      dp::emcy::Emergency e;
      e.error_code = code;
      dp::Frame f;
      EXPECT_TRUE(dp::emcy::encode_emcy(0x41, e, f));
      return f;
    };
    port.queue_event(heartbeat(dp::nmt::NodeState::kPreOperational));
    port.queue_event(heartbeat(dp::nmt::NodeState::kOperational));  // replaces the waiting one
    for (int code : {0x1001, 0x1002, 0x1003, 0x1004}) port.queue_event(emcy(static_cast<uint16_t>(code)));  // 0x1001 pushed out
    std::vector<dp::Frame> second;  // the frame after TPDO1 in each slot
    uint8_t sync = 0;
    for (uint32_t cycle = 1; cycle <= 6; ++cycle) {
      sync = dp::system::sync_add(sync, 1, 240);
      PortOutputs out;
      port.at_sync(cycle, sync, JointSituation{}, out);
      ASSERT_EQ(out.count, 2u) << "cycle " << cycle;
      EXPECT_EQ(out.frames[0].id, dp::system::system_cob_id(dp::system::kCobStatus, 0x41));
      second.push_back(out.frames[1]);
    }
    std::vector<std::string> got;
    for (const dp::Frame& f : second) {
      dp::nmt::Heartbeat h;
      uint8_t node = 0;
      dp::emcy::Emergency e;
      char buf[32];
      if (dp::nmt::decode_heartbeat(f, h)) {
        std::snprintf(buf, sizeof buf, "hb %02X", static_cast<unsigned>(h.state));
      } else if (dp::emcy::decode_emcy(f, node, e)) {
        std::snprintf(buf, sizeof buf, "emcy %04X", static_cast<unsigned>(e.error_code));
      } else if (f.id == dp::system::system_cob_id(dp::system::kCobPosition, 0x41)) {
        std::snprintf(buf, sizeof buf, "tpdo2");
      } else {
        std::snprintf(buf, sizeof buf, "other %03X", static_cast<unsigned>(f.id));
      }
      got.emplace_back(buf);
    }
    const std::vector<std::string> expected =
        on ? std::vector<std::string>{"emcy 1002", "emcy 1003", "emcy 1004", "hb 05", "tpdo2", "tpdo2"}
           : std::vector<std::string>{"tpdo2", "tpdo2", "tpdo2", "tpdo2", "tpdo2", "tpdo2"};
    EXPECT_EQ(got, expected);
    EXPECT_EQ(port.counters().events_sent, on ? 4u : 0u);
    EXPECT_EQ(port.counters().events_dropped, on ? 1u : 0u);
  }
}

}  // namespace dservo::joint
