// The supervisor core (tools/supervisor) against three joint controllers' command ports
// (firmware/joint command_port.hpp) in one process: every frame the core sends at a SYNC goes to
// every port, the ports' status frames come back. The ports are the independent side: they
// decide by the protocol's rules alone (start_rule, the E2E checks, the state machine).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dservo/joint/command_port.hpp"
#include "dservo/joint/states.hpp"
#include "dservo/trajectory/trajectory.hpp"
#include "dservo/supervisor/supervisor_core.hpp"

namespace {

namespace dp = dservo::protocol;
namespace dj = dservo::joint;
using dservo::supervisor::MoveTarget;
using dservo::supervisor::SupervisorCore;

// A stream segment a port asked its joint for: the knot and the cycle at which it holds.
struct Segment {
  uint32_t at_cycle = 0;
  double q = 0, qd = 0, qdd = 0, tau = 0;
};

struct Bench {
  std::vector<dj::CommandPort> ports;
  std::vector<std::vector<uint8_t>> move_syncs;  // per port: the SYNC counters of its moves
  std::vector<std::vector<Segment>> segments;    // per port: the stream segments taken
  std::vector<std::vector<dj::StopReason>> stops;
  bool simulate_moves = false;       // a move keeps its joint from rest for its duration
  std::vector<uint32_t> busy_until;  // per port: a move is under way until this cycle
  std::vector<bool> fault;           // per port: a fault latched in the joint
  std::size_t max_knot_frames_per_sync = 0;
  std::vector<double> targets;
  uint8_t sync = 0;
  uint32_t cycle = 0;
  std::size_t max_frames_per_sync = 0;

  explicit Bench(int n) : ports(static_cast<std::size_t>(n)), move_syncs(static_cast<std::size_t>(n)),
                          segments(static_cast<std::size_t>(n)), stops(static_cast<std::size_t>(n)),
                          busy_until(static_cast<std::size_t>(n), 0), fault(static_cast<std::size_t>(n), false),
                          targets(static_cast<std::size_t>(n)) {
    for (int j = 1; j <= n; ++j) {
      dj::CommandPortConfig c;
      c.node_id = dp::controller_node_id(static_cast<uint8_t>(j));
      c.slot_start = static_cast<uint8_t>(j);
      c.slot_period = static_cast<uint8_t>(n);
      ports[static_cast<std::size_t>(j - 1)].configure(c);
    }
  }
  void step(SupervisorCore& core) {
    sync = dp::system::sync_add(sync, 1, 240);
    ++cycle;
    const std::vector<dp::Frame> out = core.at_sync(sync);
    std::size_t non_hb = 0, knots = 0;
    for (const dp::Frame& f : out) {
      const bool knot = (f.id & 0x780u) == 0x400u || (f.id & 0x780u) == 0x500u;
      knots += knot ? 1 : 0;
      non_hb += f.id == 0x77F || knot ? 0 : 1;
    }
    max_frames_per_sync = std::max(max_frames_per_sync, non_hb);
    max_knot_frames_per_sync = std::max(max_knot_frames_per_sync, knots);
    for (std::size_t k = 0; k < ports.size(); ++k) {
      for (const dp::Frame& f : out) ports[k].receive(f);
    }
    for (std::size_t k = 0; k < ports.size(); ++k) {
      dj::JointSituation js;
      js.drive_ready = true;
      // The loop is not simulated: the joint is at rest (with simulate_moves, but while a
      // move is under way).
      js.at_rest = !simulate_moves || cycle >= busy_until[k];
      js.fault = fault[k];
      js.q_rad = targets[k];
      js.q_d_rad = targets[k];
      dj::PortOutputs po;
      const dj::CommandIntent in = ports[k].at_sync(cycle, sync, js, po);
      if (in.move) {
        move_syncs[k].push_back(sync);
        targets[k] = in.target_rad;
        busy_until[k] = cycle + static_cast<uint32_t>(in.duration_s * 1000);
      }
      if (in.segment) {
        segments[k].push_back({cycle + in.knot_in_cycles, in.knot_q_rad, in.knot_qd_rad_s, in.knot_qdd_rad_s2,
                               in.knot_torque_Nm});
        targets[k] = in.knot_q_rad;  // the joint is taken to follow its reference exactly
      }
      if (in.stop != dj::StopReason::kNone) stops[k].push_back(in.stop);
      for (std::size_t i = 0; i < po.count; ++i) core.receive(po.frames[i]);
    }
  }
  void run(SupervisorCore& core, int n) {
    for (int i = 0; i < n; ++i) step(core);
  }
  // A few SYNCs for the status, then Shutdown, Switch on, Enable operation in `mode`: true
  // once every joint reports Operation enabled.
  bool enable(SupervisorCore& core, int8_t mode) {
    run(core, 5);
    core.enable(mode);
    run(core, 30);
    return core.all_in(dp::cia402::State::kOperationEnabled);
  }
};

TEST(SupervisorCore, EnablesThreeJointsAndStartsTheirMoveInOneSyncCycle) {
  Bench b(3);
  SupervisorCore core({1, 2, 3});
  b.run(core, 5);
  core.enable(1);
  b.run(core, 40);
  ASSERT_TRUE(core.all_in(dp::cia402::State::kOperationEnabled));
  ASSERT_TRUE(core.move({{1, 0.3}, {2, -0.2}, {3, 0.1}}, 800));
  const uint8_t start = core.move_start();
  b.run(core, 60);
  for (std::size_t k = 0; k < 3; ++k) {
    ASSERT_EQ(b.move_syncs[k].size(), 1u) << "joint " << k + 1;
    EXPECT_EQ(b.move_syncs[k][0], start) << "joint " << k + 1;  // 0 cycles skew
  }
  EXPECT_NEAR(b.targets[0], 0.3, 1e-7);
  EXPECT_NEAR(b.targets[1], -0.2, 1e-7);
  EXPECT_LE(b.max_frames_per_sync, 1u);  // the slot rule: one frame besides the heartbeat
  EXPECT_EQ(core.frames_rejected(), 0u);
  EXPECT_TRUE(core.all_reached_after(0));
}

// A second supervisor session (a new terminal command) joins running joints with its alive
// counters at 0: its first frame of each PDO goes out twice, so its move is taken even where
// the joint's receiver last saw counter 0.
TEST(SupervisorCore, ASecondSessionIsHeardByJointsTheFirstOneCommanded) {
  Bench b(2);
  {
    SupervisorCore first({1, 2});
    b.run(first, 3);
    first.enable(1);
    b.run(first, 30);
    ASSERT_TRUE(first.all_in(dp::cia402::State::kOperationEnabled));
  }
  for (int session = 0; session < 3; ++session) {
    SupervisorCore next({1, 2});
    b.run(next, 3);
    const double q = 0.1 * (session + 1);
    ASSERT_TRUE(next.move({{1, q}, {2, -q}}, 500));
    b.run(next, 40);
    EXPECT_EQ(b.move_syncs[0].size(), static_cast<std::size_t>(session + 1)) << "session " << session;
    EXPECT_EQ(b.move_syncs[0].back(), b.move_syncs[1].back());
    EXPECT_NEAR(b.targets[0], q, 1e-7);
    EXPECT_NEAR(b.targets[1], -q, 1e-7);
  }
}

TEST(SupervisorCore, QuickStopAndBackAndTheStatusLine) {
  Bench b(1);
  SupervisorCore core({1});
  b.run(core, 3);
  core.enable(1);
  b.run(core, 20);
  core.quick_stop();
  b.run(core, 10);
  EXPECT_TRUE(core.all_in(dp::cia402::State::kQuickStopActive));
  const std::string line = dservo::supervisor::describe(core.joints()[0]);
  EXPECT_EQ(line.rfind("joint 1: Quick stop active, PP", 0), 0u) << line;
  core.enable(1);  // Enable operation from Quick stop active: transition 16
  b.run(core, 20);
  EXPECT_TRUE(core.all_in(dp::cia402::State::kOperationEnabled));
}

// A coordinated CSP stream: the knots of three quintics with a torque offset each. Every joint
// takes every knot (the opening copy, then knot 0 .. N-1), bound to the same cycles: knot i
// holds at the cycle of the stream's start counter + i P on every joint, with the values the
// plan gave (to the protocol's resolution). The joints then hold, and a PP move afterwards is
// taken (the stream has ended at rest, so the mode changes back).
TEST(SupervisorCore, StreamsKnotsThatEveryJointBindsToTheSameCycles) {
  Bench b(3);
  SupervisorCore core({1, 2, 3});
  ASSERT_TRUE(b.enable(core, 1));
  const uint8_t P = 4;
  const double T = 1.2, goal[3] = {0.6, 1.2, -1.0};
  dservo::supervisor::StreamPlan plan;
  plan.period = P;
  const int n = static_cast<int>(std::lround(T / (P * 1e-3))) + 1;  // 301 knots, 0 .. T
  for (int i = 0; i < n; ++i) {
    std::vector<dservo::supervisor::Knot> row;
    for (int r = 0; r < 3; ++r) {
      dservo::trajectory::Quintic<double> q;
      EXPECT_EQ(dservo::trajectory::Quintic<double>::make(0.0, goal[r], 0.0, T, q), dservo::trajectory::Status::kOk);
      const auto s = q.at(i * P * 1e-3);
      const bool end = i == 0 || i == n - 1;  // exactly at rest at both ends
      row.push_back({end ? (i == 0 ? 0.0 : goal[r]) : s.q, end ? 0.0 : s.qd, end ? 0.0 : s.qdd,
                     1.5 * (r + 1) * std::sin(3.0 * i * P * 1e-3)});
    }
    plan.knots.push_back(row);
  }
  ASSERT_TRUE(core.stream(plan));
  const uint32_t queued_cycle = b.cycle;
  const uint8_t start = core.stream_start();
  b.run(core, 1400);
  EXPECT_FALSE(core.streaming());
  // The cycle whose SYNC counter is the start (the first after the request).
  uint32_t start_cycle = 0;
  {
    uint8_t c = dp::system::sync_add(0, queued_cycle, 240);  // the bench's counter at queued_cycle
    uint32_t k = queued_cycle;
    while (c != start) {
      c = dp::system::sync_add(c, 1, 240);
      ++k;
    }
    start_cycle = k;
  }
  for (std::size_t k = 0; k < 3; ++k) {
    SCOPED_TRACE("joint " + std::to_string(k + 1));
    const auto& seg = b.segments[k];
    ASSERT_EQ(seg.size(), static_cast<std::size_t>(n) + 1);  // the opening copy and every knot
    EXPECT_EQ(seg[0].at_cycle + P, start_cycle);
    double worst_q = 0, worst_qd = 0, worst_qdd = 0, worst_tau = 0;
    for (int i = 0; i < n; ++i) {
      const Segment& g = seg[static_cast<std::size_t>(i) + 1];
      const dservo::supervisor::Knot& want = plan.knots[static_cast<std::size_t>(i)][k];
      ASSERT_EQ(g.at_cycle, start_cycle + static_cast<uint32_t>(i) * P) << "knot " << i;
      worst_q = std::fmax(worst_q, std::fabs(g.q - want.q_rad));
      worst_qd = std::fmax(worst_qd, std::fabs(g.qd - want.qd_rad_s));
      worst_qdd = std::fmax(worst_qdd, std::fabs(g.qdd - want.qdd_rad_s2));
      worst_tau = std::fmax(worst_tau, std::fabs(g.tau - want.torque_Nm));
    }
    // Half an LSB each: 1e-7 rad, 1e-6 rad/s, 1e-3 rad/s^2, 10000 uN m.
    EXPECT_LE(worst_q, 0.5e-7 + 1e-15);
    EXPECT_LE(worst_qd, 0.5e-6 + 1e-15);
    EXPECT_LE(worst_qdd, 0.5e-3 + 1e-12);
    EXPECT_LE(worst_tau, 0.5e-2 + 1e-12);
    EXPECT_TRUE(b.stops[k].empty());
    EXPECT_EQ(b.ports[k].counters().stream_gaps, 0u);
    const auto& sc = b.ports[k].stream_counters();
    EXPECT_EQ(sc.incomplete + sc.rejected_frames + sc.late_or_early + sc.bad_tag + sc.duplicate + sc.overflowed, 0u);
  }
  EXPECT_LE(b.max_frames_per_sync, 1u);        // besides the knots, one frame per cycle
  EXPECT_LE(b.max_knot_frames_per_sync, 2u);   // 6 knot frames spread over P = 4 cycles
  EXPECT_EQ(core.stream_knots_sent(), 2u * 3u * (static_cast<uint64_t>(n) + 1));
  // After the stream: a PP move is taken (the mode changes back while the joints hold).
  ASSERT_TRUE(core.move({{1, 0.5}, {2, 1.0}, {3, -0.8}}, 400));
  b.run(core, 60);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(b.move_syncs[k].size(), 1u) << "joint " << k + 1;
  EXPECT_NEAR(b.targets[2], -0.8, 1e-7);
}

// Halt in mid-move: every joint takes the halt stop; the release plans the same target again
// from the held state: a second move on every joint, to the same target, in the same cycle on
// both (the release's start counter), though their releases come in different SYNC windows.
TEST(SupervisorCore, HaltStopsEveryJointInMidMoveAndTheReleaseGoesOnInOneCycle) {
  Bench b(2);
  b.simulate_moves = true;
  SupervisorCore core({1, 2});
  ASSERT_TRUE(b.enable(core, 1));
  ASSERT_TRUE(core.move({{1, 0.4}, {2, -0.3}}, 800));
  b.run(core, 200);
  ASSERT_EQ(b.move_syncs[0].size(), 1u);
  core.halt(true);
  b.run(core, 20);
  for (std::size_t k = 0; k < 2; ++k) {
    ASSERT_EQ(b.stops[k].size(), 1u) << "joint " << k + 1;
    EXPECT_EQ(b.stops[k][0], dj::StopReason::kHalt);
  }
  core.halt(false);
  const uint8_t start = core.move_start();
  b.run(core, 30);
  for (std::size_t k = 0; k < 2; ++k) {
    ASSERT_EQ(b.move_syncs[k].size(), 2u) << "joint " << k + 1;
    EXPECT_EQ(b.move_syncs[k].back(), start) << "joint " << k + 1;  // 0 cycles skew
  }
  EXPECT_NEAR(b.targets[0], 0.4, 1e-7);
  EXPECT_NEAR(b.targets[1], -0.3, 1e-7);
}

// Fault reset goes to the joints in Fault only: a running joint is not disabled by it.
TEST(SupervisorCore, FaultResetGoesOnlyToTheJointsInFault) {
  Bench b(2);
  SupervisorCore core({1, 2});
  ASSERT_TRUE(b.enable(core, 1));
  b.fault[0] = true;  // joint 1 latches a fault; its reaction has run
  b.run(core, 10);
  EXPECT_EQ(core.joints()[0].state(), dp::cia402::State::kFault);
  EXPECT_EQ(core.fault_reset(), 1u);  // joint 1 only
  b.run(core, 20);
  EXPECT_EQ(core.joints()[0].state(), dp::cia402::State::kFault);  // the cause is still there
  b.fault[0] = false;
  EXPECT_EQ(core.fault_reset(), 1u);
  b.run(core, 20);
  EXPECT_EQ(core.joints()[0].state(), dp::cia402::State::kSwitchOnDisabled);
  EXPECT_EQ(core.joints()[1].state(), dp::cia402::State::kOperationEnabled);
  EXPECT_EQ(core.fault_reset(), 0u);  // nobody in Fault: nothing sent
  EXPECT_TRUE(core.queue_empty());
}

// A plan the joints could not follow smoothly is refused and nothing is queued.
TEST(SupervisorCore, StreamThatDoesNotBeginAndEndAtRestIsRefused) {
  Bench b(1);
  SupervisorCore core({1});
  dservo::supervisor::StreamPlan plan;
  plan.knots = {{{0.0, 0.0, 0.0, 0.0}}, {{0.1, 0.2, 0.0, 0.0}}};
  EXPECT_FALSE(core.stream(plan));  // no SYNC seen yet
  b.run(core, 3);
  EXPECT_FALSE(core.stream(plan));  // ends moving
  plan.knots.push_back({{0.2, 0.0, 0.0, 0.0}});
  plan.period = 7;                  // does not divide 240
  EXPECT_FALSE(core.stream(plan));
  plan.period = 4;
  plan.knots[1][0].q_rad = 300.0;   // beyond +-214.7 rad
  EXPECT_FALSE(core.stream(plan));
  EXPECT_TRUE(core.queue_empty());
  plan.knots[1][0].q_rad = 0.1;
  EXPECT_TRUE(core.stream(plan));
}

// A joint in Fault says why: the supervisor reads the fault kind and detail of the joint's EMCY
// (manufacturer bytes 3..5, as the firmware's emit_emcy writes them) and names it, and an error
// reset clears it. The kinds the protocol README lists are the firmware's, number by number.
TEST(SupervisorCore, NamesTheFaultAJointsEmcyCarries) {
  SupervisorCore core({2});
  dp::emcy::Emergency e;
  e.error_code = dj::emcy_code(dj::FaultKind::kDriveFault);
  e.error_register = dp::emcy::error_register_bits(e.error_code);
  e.manufacturer[0] = static_cast<uint8_t>(dj::FaultKind::kDriveFault);
  e.manufacturer[1] = 0x50;  // the drive's 0x603F, 0x8250 (RPDO timeout)
  e.manufacturer[2] = 0x82;
  dp::Frame f;
  ASSERT_TRUE(dp::emcy::encode_emcy(0x42, e, f));
  core.receive(f);
  const auto& v = core.joints()[0];
  EXPECT_EQ(v.emcy, 1u);
  EXPECT_EQ(dservo::supervisor::emcy_cause(v.last_emcy), ", EMCY 0xFF00 drive_fault (detail 0x8250)");
  e.manufacturer = {static_cast<uint8_t>(dj::FaultKind::kFollowingError), 0, 0, 0, 0};
  e.error_code = dj::emcy_code(dj::FaultKind::kFollowingError);
  ASSERT_TRUE(dp::emcy::encode_emcy(0x42, e, f));
  core.receive(f);
  EXPECT_EQ(dservo::supervisor::emcy_cause(core.joints()[0].last_emcy), ", EMCY 0x8611 following_error");
  e = dp::emcy::Emergency{};  // error reset
  ASSERT_TRUE(dp::emcy::encode_emcy(0x42, e, f));
  core.receive(f);
  EXPECT_EQ(dservo::supervisor::emcy_cause(core.joints()[0].last_emcy), "");
  e.error_code = 0x1000;
  e.manufacturer = {200, 0, 0, 0, 0};
  EXPECT_EQ(dservo::supervisor::emcy_cause(e), ", EMCY 0x1000 unknown fault kind");

  std::ifstream in(std::string(DSERVO_SOURCE_DIR) + "/firmware/protocol/README.md");
  std::stringstream text;
  text << in.rdbuf();
  std::string words = text.str();
  for (char& c : words) c = c == '\n' ? ' ' : c;
  for (std::size_t k = 1; k < dj::kFaultKinds; ++k) {
    const std::string entry = " " + std::to_string(k) + " " + dj::to_string(static_cast<dj::FaultKind>(k));
    EXPECT_NE(words.find(entry), std::string::npos) << entry;
  }
}

// The joints' heartbeats (and boot-ups): counted per joint with the NMT state of the last and
// the SYNC it came at; another node's, or a frame that is not a heartbeat, changes nothing.
TEST(SupervisorCore, KeepsEachJointsHeartbeatAndItsNmtState) {
  SupervisorCore core({1, 3});
  dp::Frame f;
  ASSERT_TRUE(dp::nmt::encode_boot_up(0x43, f));
  core.receive(f);
  EXPECT_EQ(core.joints()[1].heartbeats, 1u);
  EXPECT_STREQ(dservo::supervisor::nmt_state_name(core.joints()[1].nmt_state), "Initialising");
  for (uint8_t c = 1; c <= 5; ++c) core.at_sync(c);
  ASSERT_TRUE(dp::nmt::encode_heartbeat(0x43, dp::nmt::NodeState::kOperational, f));
  core.receive(f);
  ASSERT_TRUE(dp::nmt::encode_heartbeat(0x42, dp::nmt::NodeState::kStopped, f));  // not supervised
  core.receive(f);
  f.id = 0x741;
  f.len = 2;  // not a heartbeat (DLC 1)
  core.receive(f);
  EXPECT_EQ(core.joints()[0].heartbeats, 0u);
  EXPECT_EQ(core.joints()[1].heartbeats, 2u);
  EXPECT_EQ(core.joints()[1].nmt_state, dp::nmt::NodeState::kOperational);
  EXPECT_EQ(core.joints()[1].heartbeat_cycle, core.cycle());
  EXPECT_EQ(core.cycle(), 4u);
  EXPECT_FALSE(core.joints()[1].lost);
  EXPECT_STREQ(dservo::supervisor::nmt_state_name(dp::nmt::NodeState::kPreOperational), "Pre-operational");
}

// A joint whose heartbeat stops is lost after the timeout in SYNC periods (a SYNC the
// supervisor missed counts: the counter's step), and found again by its next heartbeat; a
// joint never heard is not lost (it may not produce heartbeats).
TEST(SupervisorCore, AJointSilentBeyondTheHeartbeatTimeoutIsLost) {
  SupervisorCore core({1, 2});
  core.set_joint_heartbeat_timeout(50);
  dp::Frame hb;
  ASSERT_TRUE(dp::nmt::encode_heartbeat(0x41, dp::nmt::NodeState::kOperational, hb));
  uint8_t c = 1;
  core.at_sync(c);
  core.receive(hb);
  for (int i = 0; i < 50; ++i) core.at_sync(c = static_cast<uint8_t>(c % 240 + 1));
  EXPECT_EQ(core.first_lost(), nullptr) << "50 periods silent: not yet";
  core.at_sync(c = static_cast<uint8_t>(c % 240 + 1));
  ASSERT_NE(core.first_lost(), nullptr);
  EXPECT_EQ(core.first_lost()->joint, 1);
  EXPECT_EQ(core.first_lost()->silent_periods, 51u);
  EXPECT_FALSE(core.joints()[1].lost) << "joint 2 never sent a heartbeat";
  EXPECT_NE(dservo::supervisor::describe(core.joints()[0]).find("lost"), std::string::npos)
      << "a joint with no status yet is described as such";
  core.receive(hb);
  core.at_sync(c = static_cast<uint8_t>(c % 240 + 1));
  EXPECT_EQ(core.first_lost(), nullptr) << "heard again";
  // Skipped SYNCs count by the counter: 60 periods in one step, after the one since it was heard.
  core.at_sync(c = static_cast<uint8_t>((c + 59) % 240 + 1));
  ASSERT_NE(core.first_lost(), nullptr);
  EXPECT_EQ(core.first_lost()->silent_periods, 61u);
}

}  // namespace
