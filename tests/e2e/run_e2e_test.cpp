// integration tier: `dservo run` as a user runs it, every process over the loopback bus in
// lockstep: the simulator as the drives, one dservo-fw per joint.
#include <gtest/gtest.h>

#include <dirent.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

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
  int n = 0;
  DIR* d = opendir("/proc");
  if (!d) return -1;
  while (dirent* e = readdir(d)) {
    const std::string pid = e->d_name;
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmd = slurp(fs::path("/proc") / pid / "cmdline");
    for (char& c : cmd)
      if (c == '\0') c = ' ';
    if (cmd.find(needle) != std::string::npos && cmd.find("dservo") != std::string::npos) ++n;
  }
  closedir(d);
  return n;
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
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // cycle,t_s,joint,q_d_rad,q_rad,e_rad,v_c_V,v_a_V,current_A,d_Nm
  double sum = 0;
  long n = 0;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    if (f.size() < 9 || std::stoi(f[2]) != joint || std::stod(f[1]) <= t0_s) continue;
    sum += std::fabs(std::stod(f[8]));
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

// The columns of a CSV file by name, per row.
std::vector<std::vector<std::string>> csv_rows(const fs::path& p, std::vector<std::string>& header) {
  std::ifstream in(p);
  std::string line;
  std::vector<std::vector<std::string>> rows;
  auto split = [](const std::string& l) {
    std::vector<std::string> v;
    std::stringstream ss(l);
    std::string c;
    while (std::getline(ss, c, ',')) v.push_back(c);
    return v;
  };
  if (std::getline(in, line)) header = split(line);
  while (std::getline(in, line)) rows.push_back(split(line));
  return rows;
}

std::size_t column(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return i;
  }
  ADD_FAILURE() << "no column " << name;
  return 0;
}

// Real time runs on the one SYNC time base: every firmware's cycle k is the simulator's SYNC k,
// so the angle a joint measured in its cycle k is the plant's true angle sampled at that SYNC
// (plant.csv row k - 1: the state at the end of the period before), as in lockstep; a clock of
// the firmware's own (one cycle off, or a hundred, as a free-running timer was) would read the
// plant's angle of another cycle, more than 1 mrad away on these moves. The summary gives each
// joint's SYNC-to-command latency. The bus runs at 5 Mbit/s here (the data phase of the drive
// bus's CAN FD; the loopback bus models only the bit rate): at 1 Mbit/s classic the default
// scenario's three joints load the bus to 81.5 %, which leaves no time in real time for a
// shared machine's scheduling. Late commands are possible on a loaded machine and counted by
// the run (its exit status then says so): not this test's subject.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif
#else
constexpr bool kAddressSanitizer = false;
#endif

TEST(EndToEnd, RealtimeFirmwareCyclesAreTheSimulatorsSyncs) {
  if (kAddressSanitizer) {
    // Measured 2026-12-15 in the asan preset's build (-O1, ASan + UBSan): SYNC to command p99
    // about 1 ms, the drives' commands too late for the move to run at all.
    GTEST_SKIP() << "five processes at 1 kHz in real time need an optimized build; this test runs in the release build";
  }
  const fs::path dir = out_dir("realtime");
  fs::create_directories(dir);
  std::string text = slurp(kScenarios + "puma560-scheme3-ff.yaml");
  text.replace(text.find("../models/"), 10, kScenarios + "../models/");
  text.replace(text.find("mode: lockstep"), 14, "mode: realtime\nbus_bitrate: 5000000");
  text.replace(text.find("duration_s: 2.0"), 15, "duration_s: 1.2");
  std::ofstream(dir / "rt.yaml") << text;
  // The JSON on stdout into a file, what the run says on stderr apart.
  const Result r = dservo::test::run_command("{ " + std::string(DSERVO_TOOL) + " run " + (dir / "rt.yaml").string() +
                                             " --json --no-plot --quiet --out " + (dir / "out").string() + " > " +
                                             (dir / "run.json").string() + "; }");
  ASSERT_TRUE(r.status == 0 || r.status == 3) << r.out;
  const nlohmann::json js = nlohmann::json::parse(slurp(dir / "run.json"), nullptr, false);
  ASSERT_TRUE(js.is_object()) << slurp(dir / "run.json");
  EXPECT_EQ(js["mode"], "realtime");
  std::vector<std::string> ph;
  const auto plant = csv_rows(dir / "out" / "plant.csv", ph);
  const std::size_t p_cycle = column(ph, "cycle"), p_joint = column(ph, "joint"), p_q = column(ph, "q_rad");
  for (int j = 1; j <= 3; ++j) {
    std::map<long, double> truth;
    for (const auto& row : plant) {
      if (std::stoi(row[p_joint]) == j) truth[std::stol(row[p_cycle])] = std::stod(row[p_q]);
    }
    std::vector<std::string> fh;
    const auto fw = csv_rows(dir / "out" / ("fw" + std::to_string(j) + ".csv"), fh);
    const std::size_t f_cycle = column(fh, "cycle"), f_q = column(fh, "q_rad"), f_fresh = column(fh, "fresh");
    // The worst |q_fw(k) - q_plant(k - 1 + d)| over the move (cycles 300..1100), for d = -1, 0, 1.
    double worst[3] = {0, 0, 0};
    long compared = 0;
    for (const auto& row : fw) {
      const long k = std::stol(row[f_cycle]);
      if (row[f_fresh] != "1" || k < 300 || k > 1100) continue;
      for (int d = -1; d <= 1; ++d) {
        const auto t = truth.find(k - 1 + d);
        if (t != truth.end()) worst[d + 1] = std::max(worst[d + 1], std::fabs(std::stod(row[f_q]) - t->second));
      }
      ++compared;
    }
    EXPECT_GT(compared, 700) << "joint " << j;
    // Encoder quantization and the sampling instant: 0.06-0.12 mrad measured, in both modes.
    EXPECT_LT(worst[1], 3e-4) << "joint " << j << ": its cycles are not the plant's";
    EXPECT_GT(worst[0], 1e-3) << "joint " << j;
    EXPECT_GT(worst[2], 1e-3) << "joint " << j;
    const nlohmann::json& jj = js["joints"][static_cast<std::size_t>(j - 1)];
    ASSERT_TRUE(jj.contains("sync_to_command_us")) << jj.dump();
    const nlohmann::json& l = jj["sync_to_command_us"];
    EXPECT_GT(l["samples"].get<long>(), 1000) << jj.dump();
    EXPECT_LE(l["p50_upper"].get<double>(), l["p99_upper"].get<double>());
    std::printf("joint %d: fw cycle k vs plant: %.3g mrad (one off: %.3g, %.3g); SYNC to command p50 <= %g us, p99 <= %g us, max %g us\n",
                j, worst[1] * 1e3, worst[0] * 1e3, worst[2] * 1e3, l["p50_upper"].get<double>(),
                l["p99_upper"].get<double>(), l["max"].get<double>());
  }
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
  // Wait until the firmware processes are up, then interrupt.
  const std::string name = bus.substr(9);
  for (int i = 0; i < 200 && processes_mentioning(name) < 4; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_GE(processes_mentioning(name), 4);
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
