// The PUMA 560's first three joints as commanded joints, in real time: the simulator (the arm
// and its drives, the SYNC producer on its timer), three dservo-fw with a `command` section and
// `dservo move` as their supervisor, each its own process on the loopback bus. The firmware
// configurations are the ones `dservo run` generates for the default scenario, with the
// planned coupling table left out (a commanded joint takes its torque feedforward from its
// supervisor) and a `command` section added.
//
// What it shows: one coordinated move starts in the same SYNC cycle on every joint (0 cycles
// skew, read from each firmware's telemetry, whose cycle is the simulator's SYNC count) and
// ends in the same cycle, and the plant (the simulator's true state) arrives at the targets.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "csv.hpp"
#include "process.hpp"
#include "run_command.hpp"
#include "sanitizer.hpp"

namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

const std::string kSource = DSERVO_SOURCE_DIR;

// The generated configuration with the planned table left out and a `command` section added,
// and the generous feedback watchdog of the loaded-desktop example (joint1-realtime.yaml): this
// test is about the coordination, and a shared machine's scheduling must not stop a joint here
// (real-time quality is measured by EndToEnd.RealtimeFirmwareCyclesAreTheSimulatorsSyncs). The
// simulator's drives get the same room (kDriveRpdoTimeout).
std::string commanded(const std::string& generated) {
  std::istringstream in(generated);
  std::string out, line;
  bool skip = false;
  while (std::getline(in, line)) {
    if (line.rfind("disturbance_feedforward:", 0) == 0) {
      skip = true;
      continue;
    }
    if (skip && line.rfind("  ", 0) == 0) continue;
    skip = false;
    out += line + "\n";
  }
  return out + "command:\ntimeouts: {feedback_missing_cycles: 200}\n"
               "supervision: {feedback_window: {cycles: 1000, bad_max: 900}}\n";
}

// The first and the last cycle (from cycle `from` on) in which the firmware's reference moved.
std::pair<long, long> moving_cycles(const std::string& csv, long from = 0) {
  const dservo::test::CsvTable t = dservo::test::read_csv(csv);
  const std::size_t cyc = t.column("cycle"), qd = t.column("q_d_rad"), ph = t.column("phase");
  long first = -1, last = -1;
  double prev = 0;
  bool have = false;
  for (const auto& r : t.rows) {
    if (r[ph] != "running") {
      have = false;
      continue;
    }
    const double q = std::stod(r[qd]);
    const long c = std::stol(r[cyc]);
    if (have && q != prev && c >= from) {
      if (first < 0) first = c;
      last = c;
    }
    prev = q;
    have = true;
  }
  return {first, last};
}

// Stale cycles before a simulated drive faults with 0x8250, as generous as the firmware's
// feedback watchdog above: a fresh-clone CI run on a loaded machine had joints 2 and 3 go 20
// cycles (the default) without a command at once, and their drives faulted mid-move.
const char* const kDriveRpdoTimeout = "200";

// The arm in real time: the broker, the simulator (SYNC on its timer) and three commanded
// dservo-fw, each its own process, with the configurations `dservo run` generated in `dir`/gen.
// With `system_bus`, the controllers take their supervisor on a second bus of their own (its
// own broker): `supervisor` is the options a terminal command needs (--bus, --sync-bus).
struct Arm {
  std::string dir, bus, system, supervisor;
  std::string tag;
  Child broker, system_broker, sim;
  std::vector<Child> fws;

  Arm(const std::string& d, const std::string& t, bool system_bus = false) : dir(d), tag(t) {
    const std::string name = "carm" + tag + std::to_string(getpid());
    bus = "loopback:" + name + "?wait_ms=3000";
    broker = spawn({DSERVO_CANBUS, name, "--die-with-parent"}, dir + "/broker" + tag + ".log");
    supervisor = " --bus " + bus;
    if (system_bus) {
      system = "loopback:" + name + "s?wait_ms=3000";
      system_broker = spawn({DSERVO_CANBUS, name + "s", "--die-with-parent"}, dir + "/system-broker" + tag + ".log");
      supervisor = " --bus " + system + " --sync-bus " + bus;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    sim = spawn({DSERVO_SIM, "run", "--model", kSource + "/host_sim/models/puma560.yaml", "--bus", bus, "--joints",
                 "1,2,3", "--mode", "realtime", "--duration-s", "8", "--period-s", "0.001", "--initial-q",
                 "0,0.78539816339744828,-1.5707963267948966,0,0.78539816339744828,0", "--rpdo-timeout-cycles",
                 kDriveRpdoTimeout, "--telemetry",
                 dir + "/plant" + tag + ".csv", "--summary", dir + "/sim" + tag + ".json"},
                dir + "/sim" + tag + ".log");
    for (int j = 1; j <= 3; ++j) {
      const std::string cfg = dir + "/joint" + std::to_string(j) + ".yaml";
      std::ofstream(cfg) << commanded(slurp(dir + "/gen/joint" + std::to_string(j) + ".yaml"));
      const std::string f = dir + "/fw" + std::to_string(j) + tag;
      std::vector<std::string> args{DSERVO_FW, "--config", cfg, "--bus", bus, "--mode", "realtime", "--telemetry",
                                    f + ".csv", "--summary", f + ".json"};
      if (system_bus) {
        args.push_back("--system-bus");
        args.push_back(system);
      }
      fws.push_back(spawn(args, f + ".log"));
    }
  }
  void stop() {
    for (Child& f : fws) {
      kill(f.pid, SIGTERM);
      EXPECT_EQ(wait_exit(f), 0);
    }
    kill(sim.pid, SIGTERM);
    wait_exit(sim);
    // The simulator's account of the run: its cycles, and any joint's late commands or drive
    // faults (what a failed move below comes from).
    std::printf("%s", slurp(dir + "/sim" + tag + ".log").c_str());
    kill(broker.pid, SIGTERM);
    wait_exit(broker);
    if (system_broker.pid > 0) {
      kill(system_broker.pid, SIGTERM);
      wait_exit(system_broker);
    }
  }
};

// The configurations `dservo run` generates for the default scenario, in dir/gen.
std::string generate(const std::string& tag) {
  const std::string dir = ::testing::TempDir() + "commanded-arm-" + tag + std::to_string(getpid());
  mkdir(dir.c_str(), 0755);
  const auto gen = dservo::test::run_command_split(std::string(DSERVO_TOOL) + " run " + kSource +
                                                   "/host_sim/scenarios/puma560-scheme3-ff.yaml --engine inproc --no-plot --out " +
                                                   dir + "/gen");
  EXPECT_EQ(gen.status, 0) << gen.err;
  return dir;
}

// The plant's true joint positions at the end of a run.
std::vector<double> plant_end(const std::string& csv) {
  const dservo::test::CsvTable plant = dservo::test::read_csv(csv);
  const std::size_t jc = plant.column("joint"), qc = plant.column("q_rad");
  std::vector<double> q_end(3, 0.0);
  for (const auto& r : plant.rows) {
    const int j = std::stoi(r[jc]);
    if (j >= 1 && j <= 3) q_end[static_cast<std::size_t>(j - 1)] = std::stod(r[qc]);
  }
  return q_end;
}

// The largest |e| of the firmware's telemetry over the cycles first..last.
double max_error(const std::string& csv, long first, long last) {
  const dservo::test::CsvTable t = dservo::test::read_csv(csv);
  const std::size_t cyc = t.column("cycle"), e = t.column("e_rad");
  double m = 0;
  for (const auto& r : t.rows) {
    const long c = std::stol(r[cyc]);
    if (c >= first && c <= last) m = std::fmax(m, std::fabs(std::stod(r[e])));
  }
  return m;
}

// The cycles in which the three joints' references moved (from cycle `from` on), printed
// under `what`: every joint's move begins and ends in the same cycle (0 cycles skew) and lasts
// its 1200 cycles.
void expect_moving_together(const std::string& dir, const std::string& tag, long from, const char* what,
                            std::vector<std::pair<long, long>>& moving) {
  moving.clear();
  for (int j = 1; j <= 3; ++j) moving.push_back(moving_cycles(dir + "/fw" + std::to_string(j) + tag + ".csv", from));
  std::printf("%s (first, last cycle): joint 1 %ld..%ld, joint 2 %ld..%ld, joint 3 %ld..%ld\n", what,
              moving[0].first, moving[0].second, moving[1].first, moving[1].second, moving[2].first,
              moving[2].second);
  ASSERT_GT(moving[0].first, 0);
  for (std::size_t k = 1; k < 3; ++k) {
    EXPECT_EQ(moving[k].first, moving[0].first) << "joint " << k + 1;  // 0 cycles skew
    EXPECT_EQ(moving[k].second, moving[0].second) << "joint " << k + 1;
  }
  EXPECT_NEAR(static_cast<double>(moving[0].second - moving[0].first), 1200, 2);
}

TEST(CommandedArm, ThreeJointsStartInOneSyncCycleAndArriveTogetherInRealTime) {
  if (dservo::test::kAddressSanitizer) {
    // As EndToEnd.RealtimeFirmwareCyclesAreTheSimulatorsSyncs: five processes at 1 kHz in real
    // time at -O1 with ASan miss their commands; the coordination itself is tested without real
    // time in SupervisorCore.* and CommandPort.* under ASan too.
    GTEST_SKIP() << "five processes at 1 kHz in real time need an optimized build; this test runs in the release build";
  }
  const std::string dir = generate("move");
  const std::string dservo = DSERVO_TOOL;
  Arm arm(dir, "");
  const auto mv = dservo::test::run_command_split(dservo + " move" + arm.supervisor +
                                                  " --joints 1,2,3 --to 0.6,1.2,-1.0 --duration-s 1.2 --timeout-s 30");
  std::printf("%s", mv.out.c_str());
  EXPECT_EQ(mv.status, 0) << mv.err;
  arm.stop();

  std::vector<std::pair<long, long>> moving;
  ASSERT_NO_FATAL_FAILURE(expect_moving_together(dir, "", 0, "reference moving", moving));
  // The plant's true state at the end of the run.
  const std::vector<double> q_end = plant_end(dir + "/plant.csv");
  EXPECT_NEAR(q_end[0], 0.6, 2e-3);
  EXPECT_NEAR(q_end[1], 1.2, 2e-3);
  EXPECT_NEAR(q_end[2], -1.0, 2e-3);
}

// The default scenario's move as a CSP stream from its supervisor (`dservo plan --stream`, a
// knot every 4 ms) on a second bus (the system bus: on the drive bus with the stream, one bus
// of three joints is loaded beyond its 1 Mbit/s, 114 % measured, and its queue delays every
// frame): once with no torque offset, once with the offsets the supervisor computes online
// from the arm model (`dservo stream --model`). Both streams start in one SYNC cycle on every
// joint and the plant arrives; the tracking error of both is printed, side by side.
TEST(CommandedArm, StreamsTheDefaultMoveWithAndWithoutTheOnlineFeedforwardInRealTime) {
  if (dservo::test::kAddressSanitizer) {
    GTEST_SKIP() << "five processes at 1 kHz in real time need an optimized build; this test runs in the release build";
  }
  const std::string dir = generate("stream");
  const std::string dservo = DSERVO_TOOL;
  const auto plan = dservo::test::run_command_split(dservo + " plan " + kSource +
                                                    "/host_sim/scenarios/puma560-scheme3-ff.yaml --stream " + dir +
                                                    "/knots.csv");
  ASSERT_EQ(plan.status, 0) << plan.err;
  double worst[2][3] = {};
  for (int with_model = 0; with_model < 2; ++with_model) {
    SCOPED_TRACE(with_model ? "online feedforward" : "no torque offset");
    const std::string tag = with_model ? "-model" : "-none";
    Arm arm(dir, tag, true);
    const std::string extra = with_model ? " --model " + kSource +
                                               "/host_sim/models/puma560.yaml --arm-q 0,0.78539816339744828,-1.5707963267948966,0,0.78539816339744828,0"
                                         : "";
    const auto st = dservo::test::run_command_split(dservo + " stream " + dir + "/knots.csv" + arm.supervisor +
                                                    " --joints 1,2,3 --timeout-s 30" + extra);
    std::printf("%s", st.out.c_str());
    EXPECT_EQ(st.status, 0) << st.err;
    arm.stop();
    // The controllers' EMCY and heartbeats went out on the system bus too, in their own slots:
    // the boot-up and one heartbeat every 100 ms of the run, none dropped.
    for (int j = 1; j <= 3; ++j) {
      const nlohmann::json fw =
          nlohmann::json::parse(slurp(dir + "/fw" + std::to_string(j) + tag + ".json"), nullptr, false);
      ASSERT_TRUE(fw.contains("command")) << "joint " << j;
      EXPECT_GT(fw["command"]["events"]["sent"].get<long>(), 10) << "joint " << j;
      EXPECT_EQ(fw["command"]["events"]["dropped"].get<long>(), 0) << "joint " << j;
    }
    // Taking the stream, a joint's reference goes from where it held (its measured position when
    // enabled: joints 2 and 3 sag under gravity) to knot 0 within a few cycles; the move begins
    // 0.2 s (200 cycles) later. Its start is looked for from 100 cycles after the first change.
    long opening = -1;
    for (int j = 1; j <= 3; ++j) {
      const long f = moving_cycles(dir + "/fw" + std::to_string(j) + tag + ".csv").first;
      if (f >= 0 && (opening < 0 || f < opening)) opening = f;
    }
    ASSERT_GT(opening, 0);
    // The move is 1.2 s of the 2 s stream: the reference moves for its 1200 cycles.
    std::printf("stream opening from cycle %ld\n", opening);
    std::vector<std::pair<long, long>> moving;
    ASSERT_NO_FATAL_FAILURE(expect_moving_together(dir, tag, opening + 100, "move", moving));
    for (int j = 1; j <= 3; ++j) {
      worst[with_model][j - 1] = max_error(dir + "/fw" + std::to_string(j) + tag + ".csv", moving[0].first,
                                           moving[0].second + 200);
    }
    const std::vector<double> q_end = plant_end(dir + "/plant" + tag + ".csv");
    EXPECT_NEAR(q_end[0], 1.2, 2e-3);
    EXPECT_NEAR(q_end[1], 1.5853981633974483, 2e-3);
    EXPECT_NEAR(q_end[2], -0.57079632679489656, 2e-3);
  }
  for (int j = 0; j < 3; ++j) {
    std::printf("joint %d: max |e| streamed without torque offset %.6f rad, with the online feedforward %.6f rad (ratio %.2f)\n",
                j + 1, worst[0][j], worst[1][j], worst[0][j] / worst[1][j]);
  }
}

}  // namespace
