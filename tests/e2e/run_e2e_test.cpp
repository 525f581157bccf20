// integration tier: `dservo run` as a user runs it, every process over the loopback bus in
// lockstep: the simulator as the drives, one dservo-fw per joint.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "csv.hpp"
#include "process.hpp"
#include "run_command.hpp"

namespace {

namespace fs = std::filesystem;

const std::string kScenarios = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/";

using Result = dservo::test::CommandResult;

Result run(const std::string& args) {
  return dservo::test::run_command(std::string(DSERVO_TOOL) + " " + args);
}

std::string slurp(const fs::path& p) {
  return dservo::test::slurp(p.string());
}

fs::path out_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dservo-e2e-" + std::to_string(getpid())) / name;
  fs::remove_all(d);
  return d;
}

nlohmann::json run_json(const std::string& scenario, const fs::path& out) {
  const Result r =
      run("run " + kScenarios + scenario + " --json --no-plot --quiet --out " + out.string());
  EXPECT_EQ(r.status, 0) << r.out;
  const auto brace = r.out.find('{');
  if (r.status != 0 || brace == std::string::npos) return nlohmann::json::object();
  return nlohmann::json::parse(r.out.substr(brace));
}

// Processes of ours still alive whose command line mentions `needle`.
int processes_mentioning(const std::string& needle) {
  return static_cast<int>(dservo::test::pids_mentioning(needle).size());
}

// The default scenario (PUMA 560, scheme 3, feedforward): tracking within its bounds, no
// rejected frame, no missed cycle, and two runs give the same telemetry bit for bit.
TEST(EndToEnd, DefaultScenarioTracksAndRepeatsBitForBit) {
  const fs::path a = out_dir("default-a"), b = out_dir("default-b");
  const nlohmann::json ja = run_json("puma560-scheme3-ff.yaml", a);
  const nlohmann::json jb = run_json("puma560-scheme3-ff.yaml", b);
  ASSERT_TRUE(ja.contains("joints")) << ja.dump();
  ASSERT_EQ(ja["joints"].size(), 3u);
  EXPECT_EQ(ja["mode"], "lockstep");
  for (const auto& j : ja["joints"]) {
    // 2 mrad at the joint on moves of 0.8-1.2 rad at up to 1.9 rad/s (measured 0.5-0.94 mrad).
    EXPECT_LT(j["max_abs_error_rad"].get<double>(), 2e-3) << j.dump();
    EXPECT_LT(std::fabs(j["final_error_rad"].get<double>()), 5e-4) << j.dump();
    EXPECT_EQ(j["frames_rejected"], 0);
    EXPECT_EQ(j["deadline_misses"], 0);
    EXPECT_GT(j["peak_voltage_V"].get<double>(), 1.0);
  }
  EXPECT_GT(ja["bus_load_percent"].get<double>(), 50.0);  // 3 joints on 1 Mbit/s classic CAN
  for (const char* f : {"telemetry.csv", "plant.csv"}) {
    const std::string ta = slurp(a / f), tb = slurp(b / f);
    EXPECT_GT(ta.size(), 100000u) << f;
    std::size_t i = 0;
    while (i < ta.size() && i < tb.size() && ta[i] == tb[i]) ++i;
    EXPECT_TRUE(ta == tb) << f << " differs between two lockstep runs from byte " << i << ": "
                          << ta.substr(ta.rfind('\n', i) + 1, 120) << " vs "
                          << tb.substr(tb.rfind('\n', i) + 1, 120);
  }
  EXPECT_EQ(ja["joints"], jb["joints"]);
  // The candump log replays: one line per frame, `(time) iface id#data`.
  std::ifstream log(a / "candump.log");
  std::string line;
  ASSERT_TRUE(std::getline(log, line));
  EXPECT_EQ(line[0], '(');
  EXPECT_NE(line.find('#'), std::string::npos);
}

// The textbook arm, case B: the linear feedforward (28) cuts the error more than tenfold
// end to end (and in the sim tier, arm_loop_tests, the same case in one process).
TEST(EndToEnd, TextbookCaseBFeedforwardCutsTheErrorTenfold) {
  const nlohmann::json ff = run_json("textbook-tra4-b-ff.yaml", out_dir("tb-ff"));
  const nlohmann::json noff = run_json("textbook-tra4-b-noff.yaml", out_dir("tb-noff"));
  ASSERT_TRUE(ff.contains("joints") && noff.contains("joints"));
  for (std::size_t i = 0; i < 2; ++i) {
    const double e_ff = ff["joints"][i]["max_abs_error_rad"],
                 e_no = noff["joints"][i]["max_abs_error_rad"];
    EXPECT_GT(e_no / e_ff, 10.0) << "joint " << i + 1 << ": " << e_no << " -> " << e_ff;
  }
}

// Mean |motor current| of `joint` over t > t0_s, from a run's telemetry.csv (the plant's).
double mean_abs_current_after(const fs::path& csv, int joint, double t0_s) {
  const dservo::test::CsvTable t = dservo::test::read_csv(csv);
  const std::size_t c_t = t.column("t_s"), c_joint = t.column("joint"), c_current = t.column("current_A");
  double sum = 0;
  long n = 0;
  for (const auto& f : t.rows) {
    if (std::stoi(f[c_joint]) != joint || std::stod(f[c_t]) <= t0_s) continue;
    sum += std::fabs(std::stod(f[c_current]));
    ++n;
  }
  return n > 0 ? sum / static_cast<double>(n) : 0.0;
}

// A 5 kg payload gripped in mid-move (t = 1 s): the loops keep the error within the same
// bound, and the payload is real: after 1 s the plant's shoulder and elbow motors carry far
// more current than in the same run without it (measured 2026-12-15, 2-core x86-64 host:
// 1.80x and 2.56x), so the bound is met with the load, not without it.
TEST(EndToEnd, PayloadChangeInMidMoveStaysWithinTheBound) {
  const fs::path d = out_dir("payload"), clean = out_dir("payload-clean");
  const nlohmann::json j = run_json("puma560-scheme3-payload.yaml", d);
  const nlohmann::json c = run_json("puma560-scheme3-ff.yaml", clean);
  ASSERT_TRUE(j.contains("joints") && c.contains("joints"));
  for (const auto& x : j["joints"]) EXPECT_LT(x["max_abs_error_rad"].get<double>(), 2e-3) << x.dump();
  for (int joint : {2, 3}) {
    const double loaded = mean_abs_current_after(d / "telemetry.csv", joint, 1.0);
    const double unloaded = mean_abs_current_after(clean / "telemetry.csv", joint, 1.0);
    EXPECT_GT(loaded, 1.5 * unloaded) << "joint " << joint << ": " << loaded << " A with the payload, " << unloaded << " A without";
  }
}

// As the README's main command runs it: from some folder, with the default output folder
// runs/NAME relative to it, and the planned feedforward tables found by every firmware.
TEST(EndToEnd, DefaultOutputFolderIsRelativeToWhereItRuns) {
  const fs::path cwd = out_dir("cwd");
  fs::create_directories(cwd);
  const auto r =
      dservo::test::run_command("cd " + cwd.string() + " && " + DSERVO_TOOL + " run " + kScenarios +
                                "puma560-scheme3-ff.yaml --no-plot --quiet");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(fs::exists(cwd / "runs" / "puma560-scheme3-ff" / "telemetry.csv"));
  EXPECT_TRUE(fs::exists(cwd / "runs" / "puma560-scheme3-ff" / "plan" /
                         "puma560-scheme3-ff-joint1-coupling.csv"));
}

TEST(EndToEnd, BadScenarioNamesTheFileLineAndField) {
  const fs::path dir = out_dir("bad");
  fs::create_directories(dir);
  const fs::path f = dir / "bad.yaml";
  std::ofstream(f) << "name: bad\nmodel: " << DSERVO_SOURCE_DIR << "/host_sim/models/puma560.yaml\n"
                   << "duration_s: 1.0\ncontroller: {scheme: 4}\njoints:\n  - joint: 1\n"
                   << "    trajectory: {q0_rad: 0, q1_rad: 1, duration_s: 1}\n";
  const Result r = run("run " + f.string() + " --no-plot");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("bad.yaml:4"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("controller.scheme"), std::string::npos) << r.out;
}

// The scenario's name goes into the generated firmware configurations (the coupling table's
// path): YAML's own characters in it reach the firmware intact, and a control byte is refused
// at the name's line before anything runs.
TEST(EndToEnd, ScenarioNameWithYamlCharactersReachesTheFirmware) {
  const fs::path dir = out_dir("name");
  fs::create_directories(dir);
  std::string text = slurp(kScenarios + "puma560-scheme3-ff.yaml");
  text.replace(text.find("name: puma560-scheme3-ff"), 24, "name: \"a: b #c [d] & *e, 'f'\"");
  text.replace(text.find("../models/"), 10, kScenarios + "../models/");
  text.replace(text.find("duration_s: 2.0"), 15, "duration_s: 0.3");
  std::ofstream(dir / "odd.yaml") << text;
  const Result r = run("run " + (dir / "odd.yaml").string() + " --no-plot --quiet --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir / "out" / "plan" / "a: b #c [d] & *e, 'f'-joint1-coupling.csv"));
  EXPECT_TRUE(fs::exists(dir / "out" / "telemetry.csv"));
  std::string esc = text;
  esc.replace(esc.find("name: \""), 7, "name: \"\\x1B");
  std::ofstream(dir / "esc.yaml") << esc;
  const Result e = run("run " + (dir / "esc.yaml").string() + " --no-plot --quiet --out " + (dir / "out2").string());
  EXPECT_EQ(e.status, 2) << e.out;
  EXPECT_NE(e.out.find("esc.yaml:5: name = '\\x1Ba: b"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("printable ASCII"), std::string::npos) << e.out;
}

// Ctrl-C in mid-run: `dservo run` stops, and none of the processes it started is left.
TEST(EndToEnd, InterruptLeavesNoOrphans) {
  const fs::path d = out_dir("interrupt");
  const std::string bus = "loopback:e2e-int-" + std::to_string(getpid());
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string scen = kScenarios + "puma560-scheme3-ff.yaml", out = d.string();
    execl(DSERVO_TOOL, DSERVO_TOOL, "run", scen.c_str(), "--bus", bus.c_str(), "--no-plot",
          "--quiet", "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Wait until the firmware processes are up, then interrupt. The count asserted is the one the
  // wait ended on: read a second time at once, it was 3 in one run of 8 here (a process just
  // forked or in its exec does not read as the one it becomes).
  const std::string name = bus.substr(9);
  int up = 0;
  for (int i = 0; i < 200 && (up = processes_mentioning(name)) < 4; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_GE(up, 4);
  kill(pid, SIGINT);
  int st = 0;
  waitpid(pid, &st, 0);
  EXPECT_TRUE(WIFEXITED(st));
  EXPECT_NE(WEXITSTATUS(st), 0);
  for (int i = 0; i < 100 && processes_mentioning(name) > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(processes_mentioning(name), 0);
}

// A scenario's expect: turns the fault it names into the run's outcome only in its window: the
// same velocity-limit fault (tests/faults/scenarios, first cycle about 604) is exit 0 when
// expected in [600, 610], exit 3 when expected in [100, 200] or not at all.
TEST(EndToEnd, AnExpectedFaultCountsOnlyInItsWindow) {
  const std::string src = std::string(DSERVO_SOURCE_DIR) + "/tests/faults/scenarios/velocity-limit-expected.yaml";
  std::string text = slurp(src);
  const auto at = text.find("cycle: [600, 610]");
  ASSERT_NE(at, std::string::npos);
  const fs::path dir = out_dir("expect-window");
  fs::create_directories(dir);
  std::string model_line = "model: " + std::string(DSERVO_SOURCE_DIR) + "/host_sim/models/puma560.yaml";
  const auto m = text.find("model: ");
  text.replace(m, text.find('\n', m) - m, model_line);
  const fs::path wrong = dir / "wrong.yaml";
  std::ofstream(wrong) << std::string(text).replace(text.find("cycle: [600, 610]"), 17, "cycle: [100, 200]");
  Result r = run("run " + wrong.string() + " --no-plot --quiet --out " + (dir / "wrong").string());
  EXPECT_EQ(r.status, 3) << r.out;
  EXPECT_NE(r.out.find("joint 2: fault velocity_limit at cycle"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("expected in cycles [100, 200]"), std::string::npos) << r.out;
  r = run("run " + src + " --no-plot --quiet --out " + (dir / "right").string());
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("the outcome the scenario expects: joint 2: velocity_limit at cycle"), std::string::npos) << r.out;
}

}  // namespace
