// dservo-sim run as a process on the loopback bus, against the stand-in controller process:
// broker, simulator and controller are each their own program. The only wall-clock assertion
// is the lockstep real-time factor > 1.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dservo/hal/loopback.h"
#include "process.hpp"

namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l)) out.push_back(l);
  return out;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string x;
  while (std::getline(ss, x, sep)) out.push_back(x);
  return out;
}

const std::string kModel = std::string(DSERVO_SIM_MODELS_DIR) + "/textbook-2link.yaml";
constexpr const char* kTarget = "-1.0";

class SimRun : public ::testing::Test {
 protected:
  void SetUp() override {
    static int serial = 0;  // bus names are at most 64 characters: no test names in them
    name_ = "drv" + std::to_string(getpid()) + "-" + std::to_string(serial++);
    dir_ = ::testing::TempDir();
    broker_ = spawn({DSERVO_CANBUS_EXE, name_, "--die-with-parent"}, dir_ + name_ + ".broker");
    for (int i = 0; i < 500; ++i) {
      dservo::hal::BusStats s;
      if (dservo::hal::query_loopback_stats(name_, s, dservo::hal::Timeout::from_ms(200)) ==
          dservo::hal::Status::ok) {
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    FAIL() << "broker did not come up";
  }
  void TearDown() override {
    if (broker_.pid > 0) {
      kill(broker_.pid, SIGTERM);
      wait_exit(broker_);
    }
  }
  std::string bus() const { return "loopback:" + name_ + "?wait_ms=5000"; }
  std::string path(const std::string& tag, const char* ext) const {
    return dir_ + name_ + "." + tag + ext;
  }

  Child sim(const std::string& tag, const std::string& mode, const std::string& duration_s,
            std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {DSERVO_SIM_EXE, "run",
                                     "--model",      kModel,
                                     "--bus",        bus(),
                                     "--joints",     "1",
                                     "--mode",       mode,
                                     "--duration-s", duration_s,
                                     "--initial-q",  "-1.5707963267948966,0.3",
                                     "--telemetry",  path(tag, ".csv"),
                                     "--summary",    path(tag, ".json"),
                                     "--candump",    path(tag, ".log")};
    args.insert(args.end(), extra.begin(), extra.end());
    return spawn(args, path(tag, ".sim"));
  }
  Child controller(const std::string& tag) {
    return spawn({STANDIN_CONTROLLER_EXE, "--bus", bus(), "--joint", "1", "--target-rad", kTarget},
                 path(tag, ".ctl"));
  }
  // Simulator and controller to the end; the controller must exit 0, the simulator with
  // `sim_status` (< 0: returned, for the caller to judge).
  int run_pair(const std::string& tag, const std::string& mode, const std::string& duration_s, int sim_status = 0) {
    Child s = sim(tag, mode, duration_s);
    Child c = controller(tag);
    const int st = wait_exit(s);
    if (sim_status >= 0) {
      EXPECT_EQ(st, sim_status) << slurp(s.out_path);
    }
    EXPECT_EQ(wait_exit(c), 0) << slurp(c.out_path);
    return st;
  }
  nlohmann::json summary(const std::string& tag) {
    return nlohmann::json::parse(slurp(path(tag, ".json")));
  }

  std::string name_, dir_;
  Child broker_;
};

// The telemetry's last row of joint 1: q_rad.
double final_q(const std::string& csv) {
  const auto rows = lines_of(csv);
  EXPECT_GT(rows.size(), 1u);
  const auto cols = split(rows.back(), ',');
  EXPECT_EQ(cols.size(), 13u);
  return cols.size() > 3 ? std::stod(cols[3]) : 0.0;
}

}  // namespace

// The held joint (2) is only listed here: plant.csv has rows of the driven joints alone, so
// whether it stays still is checked in one process (tests/drive/locked_joints_test.cpp).
TEST_F(SimRun, LockstepJointReachesItsTargetUnderStandInControlAndHeldJointIsListed) {
  run_pair("a", "lockstep", "3");
  const auto js = summary("a");
  EXPECT_EQ(js["mode"], "lockstep");
  EXPECT_EQ(js["cycles"], 3000);
  EXPECT_EQ(js["held_joints"], nlohmann::json::array({2}));
  const auto& j1 = js["joints"][0];
  EXPECT_EQ(j1["joint"], 1);
  EXPECT_EQ(j1["missed_cycles"], 0);
  EXPECT_EQ(j1["frames_rejected"]["total"], 0);
  EXPECT_EQ(j1["drive_faults"], 0);
  EXPECT_EQ(j1["final_drive_state"], 4) << "Operation enabled";
  EXPECT_GT(js["real_time_factor"].get<double>(), 1.0) << "lockstep runs faster than real time";
  std::printf("lockstep 3 s: wall %.3f s, real-time factor %.2f, %.2f frames/cycle, load %.1f %%\n",
              js["wall_time_s"].get<double>(), js["real_time_factor"].get<double>(),
              js["bus_frames_per_cycle"].get<double>(), js["bus_load_percent"].get<double>());

  const std::string csv = slurp(path("a", ".csv"));
  const auto rows = lines_of(csv);
  ASSERT_EQ(rows.size(), 3001u) << "header + one row per cycle for the one driven joint";
  EXPECT_EQ(rows[0],
            "cycle,t_s,joint,q_rad,qd_rad_s,q_motor_rad,v_c_V,v_a_V,current_A,d_Nm,"
            "drive_state,brake_engaged,power_stage");
  EXPECT_NEAR(final_q(csv), -1.0, 5e-3);
  // The stand-in saw the same angle through TPDO1 (encoder counts, 4096 per motor rev).
  const std::string ctl = slurp(path("a", ".ctl"));
  EXPECT_NE(ctl.find("RESULT joint=1 cycles=3000"), std::string::npos) << ctl;

  // candump: every frame of the run, replayable; SYNC counter starts at 1 at time 0.
  const auto log = lines_of(slurp(path("a", ".log")));
  EXPECT_EQ(log.size(), js["bus_frames"].get<std::size_t>());
  bool first_sync = false;
  for (const std::string& l : log) {
    if (l.find(" 080#") != std::string::npos) {
      EXPECT_EQ(l.substr(0, 11), "(0.000000) ") << l;
      EXPECT_NE(l.find("080#01"), std::string::npos) << l;
      first_sync = true;
      break;
    }
  }
  EXPECT_TRUE(first_sync);
  EXPECT_EQ(log.back().find("(3.000000) "), 0u) << log.back();
}

TEST_F(SimRun, TwoLockstepRunsGiveByteIdenticalTelemetry) {
  run_pair("one", "lockstep", "1");
  run_pair("two", "lockstep", "1");
  const std::string a = slurp(path("one", ".csv")), b = slurp(path("two", ".csv"));
  ASSERT_GT(a.size(), 1000u);
  EXPECT_TRUE(a == b) << "telemetry differs between two identical lockstep runs";
}

// Cycles of a candump log between one SYNC and the next (and after the last) in which no
// frame with `id` came: the log's own count of late commands.
long cycles_without(const std::vector<std::string>& log, const std::string& id) {
  long late = 0, syncs = 0;
  bool seen = true;
  for (const std::string& l : log) {
    if (l.find(" 080#") != std::string::npos) {
      if (syncs++ > 0 && !seen) ++late;
      seen = false;
    } else if (l.find(" " + id + "#") != std::string::npos) {
      seen = true;
    }
  }
  return late + (syncs > 0 && !seen ? 1 : 0);
}

// Real time on a shared machine: some cycles get no command in time. The simulator counts
// them (late_commands), at least the cycles the bus log shows without any command, and the
// run then exits 3 (a joint lagged), 0 only when there were none.
TEST_F(SimRun, RealTimeRunReportsLateCommandsAndReachesTheTarget) {
  const int status = run_pair("rt", "realtime", "2", -1);
  const auto js = summary("rt");
  EXPECT_EQ(js["mode"], "realtime");
  EXPECT_EQ(js["cycles"], 2000);
  const auto& j1 = js["joints"][0];
  const long late = j1["late_commands"].get<long>();
  // Every cycle in which no RPDO1 (0x201) came at all is late; so is one whose only RPDO1 was
  // an earlier cycle's (the drive's E2E check rejects its counter), which the log cannot tell.
  const long without = cycles_without(lines_of(slurp(path("rt", ".log"))), "201");
  EXPECT_GE(late, without);
  EXPECT_LE(late, 2000);
  EXPECT_EQ(status, late > 0 ? 3 : 0) << late << " late commands";
  EXPECT_GE(js["deadline_misses"].get<long>(), 0);
  std::printf("realtime 2 s: late commands %ld (%ld cycles without any RPDO1 on the bus), sim deadline misses %d, wall %.3f s\n",
              late, without, js["deadline_misses"].get<int>(), js["wall_time_s"].get<double>());
  EXPECT_NEAR(final_q(slurp(path("rt", ".csv"))), -1.0, 0.05);
}

TEST_F(SimRun, SigtermEndsTheRunCleanlyWithASummary) {
  Child s = sim("term", "lockstep", "1000");
  Child c = controller("term");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(s.pid, SIGTERM);
  EXPECT_EQ(wait_exit(s), 0) << slurp(s.out_path);
  EXPECT_EQ(wait_exit(c), 0) << "the controller saw the drive's Stopped heartbeat";
  const auto js = summary("term");
  EXPECT_TRUE(js["interrupted"].get<bool>());
  EXPECT_GT(js["cycles"].get<int>(), 0);
  EXPECT_LT(js["cycles"].get<int>(), 1000000);
}

TEST_F(SimRun, MissingControllerEndsWithAStartTimeoutNamingTheJoint) {
  Child s = sim("nobody", "lockstep", "1", {"--start-timeout-s", "0.3"});
  EXPECT_EQ(wait_exit(s), 1);
  const std::string out = slurp(s.out_path);
  EXPECT_NE(out.find("--start-timeout-s"), std::string::npos) << out;
  EXPECT_NE(out.find("joint 1 (0x741)"), std::string::npos) << out;
}

TEST_F(SimRun, BadInputExitsTwoNamingTheFlag) {
  struct Case {
    std::vector<std::string> args;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {{"--joints", "3"}, "--joints: joint 3 is outside 1..2"},
      {{"--joints", "1,1"}, "--joints: joint 1 is listed twice"},
      {{"--joints", "1", "--initial-q", "5,0"}, "--initial-q: value 1 (joint 1) = 5"},
      {{"--joints", "1", "--initial-q", "0"}, "--initial-q: expected 2 values"},
      {{"--joints", "1", "--mode", "fast"}, "--mode = 'fast'"},
      {{"--joints", "1", "--period-s", "0.0000015"}, "--period-s"},
      {{"--joints", "1", "--payload-change", "x"}, "--payload-change = 'x'"},
      {{"--joints", "1", "--payload-change", "5:1"}, "--payload-change time = 5"},
      {{"--joints", "1", "--inject-fault", "stall:joint=1"}, "--inject-fault 'stall:joint=1'"},
      {{"--joints", "1", "--inject-fault", "stall:joint=2,cycle=5"},
       "--inject-fault 'stall:joint=2,cycle=5': joint 2 is not in --joints"},
  };
  int i = 0;
  for (const Case& c : cases) {
    std::vector<std::string> args = {DSERVO_SIM_EXE, "run", "--model",      kModel,
                                     "--bus",        bus(), "--duration-s", "1"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    Child s = spawn(args, path("bad" + std::to_string(i++), ".out"));
    EXPECT_EQ(wait_exit(s), 2) << c.expect;
    const std::string out = slurp(s.out_path);
    EXPECT_NE(out.find(c.expect), std::string::npos) << out;
  }
  Child b = spawn({DSERVO_SIM_EXE, "run", "--model", kModel, "--bus", "nowhere:x", "--joints", "1",
                   "--duration-s", "1"},
                  path("badbus", ".out"));
  EXPECT_EQ(wait_exit(b), 2);
  EXPECT_NE(slurp(b.out_path).find("--bus nowhere:x"), std::string::npos) << slurp(b.out_path);
  Child s = spawn({DSERVO_SIM_EXE, "run", "--model", "/nonexistent.yaml", "--bus", bus(),
                   "--joints", "1", "--duration-s", "1"},
                  path("badmodel", ".out"));
  EXPECT_EQ(wait_exit(s), 2);
  EXPECT_NE(slurp(s.out_path).find("/nonexistent.yaml"), std::string::npos);
}
