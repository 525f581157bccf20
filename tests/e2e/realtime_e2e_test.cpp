// integration tier, real time: `dservo run --mode realtime` on the one SYNC time base, and
// `dservo run --rt-priority N`. Their own binary, run serially (SERIAL in CMakeLists.txt): five
// processes at 1 kHz in real time miss their deadlines when another test runs beside them on a
// 2-core machine, and five lockstep processes at SCHED_FIFO take both CPUs from any test beside
// them (a fresh-clone CI run had RealtimeFirmwareCyclesAreTheSimulatorsSyncs fail when the two
// ran together).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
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

namespace fs = std::filesystem;
using dservo::test::slurp;

const std::string kScenarios = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/";

fs::path out_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dservo-rt-e2e-" + std::to_string(getpid())) / name;
  fs::remove_all(d);
  return d;
}

// --rt-priority: dservo run takes SCHED_FIFO and every process it starts (the bus broker, the
// simulator, each dservo-fw) inherits it, read from the kernel's own account of each process
// (/proc/PID/stat: rt_priority and policy, fields 40 and 41; policy 1 is SCHED_FIFO). A machine
// that refuses SCHED_FIFO (not root, no CAP_SYS_NICE) gets exit 2 and the reason.
TEST(EndToEnd, RtPriorityRunsEveryProcessAtSchedFifo) {
  const fs::path d = fs::temp_directory_path() / ("dservo-rt-priority-" + std::to_string(getpid()));
  fs::remove_all(d);
  const std::string bus = "loopback:e2e-rt-" + std::to_string(getpid());
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    dup2(fds[1], 2);
    close(fds[0]);
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, 1);
    const std::string scen = kScenarios + "puma560-scheme3-ff.yaml", out = d.string();
    execl(DSERVO_TOOL, DSERVO_TOOL, "run", scen.c_str(), "--bus", bus.c_str(), "--rt-priority", "10", "--no-plot",
          "--quiet", "--json", "--out", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(fds[1]);
  const std::string name = bus.substr(9);
  std::vector<std::string> pids;
  for (int i = 0; i < 300 && pids.size() < 5; ++i) {  // dservo run, the broker, the simulator, 3 dservo-fw
    pids = dservo::test::pids_mentioning(name);
    if (pids.size() < 5) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::map<std::string, std::pair<int, int>> sched;  // pid: rt_priority, policy
  for (const std::string& p : pids) {
    const std::string stat = slurp("/proc/" + p + "/stat");
    const std::size_t paren = stat.rfind(')');
    if (paren == std::string::npos) continue;  // gone meanwhile
    std::istringstream rest(stat.substr(paren + 2));
    std::vector<std::string> f((std::istream_iterator<std::string>(rest)), std::istream_iterator<std::string>());
    if (f.size() > 38) sched[p] = {std::stoi(f[37]), std::stoi(f[38])};  // fields 40, 41 (from 3)
  }
  std::string err;
  char buf[4096];
  for (ssize_t n; (n = read(fds[0], buf, sizeof buf)) > 0;) err.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st));
  if (WEXITSTATUS(st) == 2 && err.find("--rt-priority: SCHED_FIFO priority 10 refused") != std::string::npos) {
    GTEST_SKIP() << "this machine refuses SCHED_FIFO: " << err;
  }
  EXPECT_EQ(WEXITSTATUS(st), 0) << err;
  EXPECT_GE(sched.size(), 5u) << "processes seen: " << pids.size();
  for (const auto& [p, s] : sched) {
    EXPECT_EQ(s.second, 1) << "pid " << p << " " << slurp("/proc/" + p + "/cmdline") << ": policy";
    EXPECT_EQ(s.first, 10) << "pid " << p << ": rt_priority";
  }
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
TEST(EndToEnd, RealtimeFirmwareCyclesAreTheSimulatorsSyncs) {
  if (dservo::test::kAddressSanitizer) {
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
  // The JSON on stdout, what the run says on stderr apart.
  const dservo::test::SplitCommandResult r = dservo::test::run_command_split(
      std::string(DSERVO_TOOL) + " run " + (dir / "rt.yaml").string() + " --json --no-plot --quiet --out " + (dir / "out").string());
  ASSERT_TRUE(r.status == 0 || r.status == 3) << r.err;
  const nlohmann::json js = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_TRUE(js.is_object()) << r.out;
  EXPECT_EQ(js["mode"], "realtime");
  const dservo::test::CsvTable plant = dservo::test::read_csv(dir / "out" / "plant.csv");
  const std::size_t p_cycle = plant.column("cycle"), p_joint = plant.column("joint"), p_q = plant.column("q_rad");
  for (int j = 1; j <= 3; ++j) {
    std::map<long, double> truth;
    for (const auto& row : plant.rows) {
      if (std::stoi(row[p_joint]) == j) truth[std::stol(row[p_cycle])] = std::stod(row[p_q]);
    }
    const dservo::test::CsvTable fw = dservo::test::read_csv(dir / "out" / ("fw" + std::to_string(j) + ".csv"));
    const std::size_t f_cycle = fw.column("cycle"), f_q = fw.column("q_rad"), f_fresh = fw.column("fresh");
    // The worst |q_fw(k) - q_plant(k - 1 + d)| over the move (cycles 300..1100), for d = -1, 0, 1.
    double worst[3] = {0, 0, 0};
    long compared = 0;
    for (const auto& row : fw.rows) {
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

}  // namespace
