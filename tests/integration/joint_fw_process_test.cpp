// dservo-fw against the stand-in drive, each its own process on the loopback bus (broker
// dservo-canbus). Counts frames and compares files; no wall-clock timing assertions.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "process.hpp"

namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

// The numeric fields of the summary JSON, nested keys as "outer.inner".
std::map<std::string, double> json_numbers(const std::string& text) {
  std::map<std::string, double> out;
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object()) return out;
  for (const auto& [k, v] : j.items()) {
    if (v.is_number()) out[k] = v.get<double>();
    if (!v.is_object()) continue;
    for (const auto& [k2, v2] : v.items()) {
      if (v2.is_number()) out[k + "." + k2] = v2.get<double>();
    }
  }
  return out;
}

std::map<std::string, double> result_line(const std::string& text) {
  std::map<std::string, double> out;
  const auto p = text.find("RESULT ");
  if (p == std::string::npos) return out;
  std::istringstream words(text.substr(p + 7, text.find('\n', p) - p - 7));
  std::string w;
  while (words >> w) {
    const auto eq = w.find('=');
    if (eq != std::string::npos) out[w.substr(0, eq)] = std::stod(w.substr(eq + 1));
  }
  return out;
}

class JointFwProcesses : public ::testing::Test {
 protected:
  void SetUp() override {
    name_ = "jfw" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    if (name_.size() > 60) name_.resize(60);
    dir_ = ::testing::TempDir() + name_;
    mkdir(dir_.c_str(), 0755);
  }
  void TearDown() override {
    if (broker_.pid > 0) {
      kill(broker_.pid, SIGTERM);
      wait_exit(broker_);
    }
  }
  void start_broker(const std::vector<std::string>& faults = {}) {
    std::vector<std::string> args{DSERVO_CANBUS_EXE, name_, "--die-with-parent", "--seed", "7"};
    for (const auto& f : faults) {
      args.push_back("--fault");
      args.push_back(f);
    }
    broker_ = spawn(args, dir_ + "/broker.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  std::string bus() const { return "loopback:" + name_ + "?wait_ms=3000"; }

  struct Run {
    std::map<std::string, double> fw, drive;
    std::string telemetry;
    int fw_rc = -1, drive_rc = -1;
  };
  // The drive waits for the controller, runs `cycles` cycles and exits; then the firmware is
  // stopped with SIGTERM (it disables the drive and writes its summary).
  Run run(const std::string& config, const std::string& mode, long cycles, const std::string& tag) {
    Run r;
    const std::string tel = dir_ + "/" + tag + ".csv", sum = dir_ + "/" + tag + ".json";
    Child drive =
        spawn({STANDIN_DRIVE_EXE, "--bus", bus(), "--mode", mode, "--cycles",
               std::to_string(cycles), "--wait-ms", "50", "--rpdo-timeout-cycles", "100000"},
              dir_ + "/" + tag + "-drive.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    Child fw = spawn({DSERVO_FW_EXE, "--config", config, "--bus", bus(), "--mode", mode,
                      "--telemetry", tel, "--summary", sum},
                     dir_ + "/" + tag + "-fw.log");
    r.drive_rc = wait_exit(drive);
    kill(fw.pid, SIGTERM);
    r.fw_rc = wait_exit(fw);
    r.fw = json_numbers(slurp(sum));
    r.drive = result_line(slurp(dir_ + "/" + tag + "-drive.log"));
    r.telemetry = slurp(tel);
    EXPECT_EQ(r.fw_rc, 0) << slurp(dir_ + "/" + tag + "-fw.log");
    EXPECT_EQ(r.drive_rc, 0) << slurp(dir_ + "/" + tag + "-drive.log");
    return r;
  }
  // A config variant written next to the example (same folder: relative table paths hold).
  std::string config_with(const std::string& from, const std::string& extra) {
    const std::string path = dir_ + "/cfg.yaml";
    std::string text = slurp(std::string(DSERVO_FW_EXAMPLES) + "/" + from);
    std::ofstream(path) << text << extra;
    return path;
  }

  std::string name_, dir_;
  Child broker_;
};

TEST_F(JointFwProcesses, LockstepRunTracksAndIsBitIdenticalTwice) {
  start_broker();
  const std::string cfg = std::string(DSERVO_FW_EXAMPLES) + "/joint1.yaml";
  const Run a = run(cfg, "lockstep", 1800, "a");
  const Run b = run(cfg, "lockstep", 1800, "b");
  ASSERT_FALSE(a.telemetry.empty());
  EXPECT_EQ(a.telemetry, b.telemetry);  // byte for byte
  EXPECT_EQ(a.fw.at("faults"), 0);
  EXPECT_EQ(a.fw.at("allocations_after_start"), 0);
  EXPECT_EQ(b.fw.at("allocations_after_start"), 0);
  EXPECT_GT(a.fw.at("running_cycles"), 1200);
  // Lockstep is deterministic (bit-identical above): 1e-4 against the measured 2.79e-5
  // (2026-12-15), not 5e-3.
  std::printf("lockstep: max_abs_error_rad=%g final_error_rad=%g\n", a.fw.at("max_abs_error_rad"),
              a.fw.at("final_error_rad"));
  EXPECT_LT(a.fw.at("max_abs_error_rad"), 1e-4);
  EXPECT_LT(std::abs(a.fw.at("final_error_rad")), 1e-4);
  EXPECT_NEAR(a.drive.at("q_final_rad"), 0.5, 1e-3);
  EXPECT_EQ(a.fw.at("frames_rejected.total"), 0);
  EXPECT_EQ(a.drive.at("rpdo1_late"), 0);
  EXPECT_EQ(a.drive.at("rpdo1_repeated"), 0);
}

TEST_F(JointFwProcesses, InjectedFaultsOnTheFeedbackAreEachCountedByTheFirmware) {
  // One kind per run, on the drive's TPDO1 (0x181) only (e2e_max_delta is not used by the
  // cycle binding; kept to show it changes nothing).
  const std::string cfg = config_with("joint1.yaml", "e2e_max_delta: 14\n");
  struct Case {
    const char* rule;
    const char* kind;
  };
  for (const Case& c : {Case{"drop:rate=0.02,id=0x181,mask=0x7ff", "drop"},
                        Case{"corrupt:rate=0.02,id=0x181,mask=0x7ff", "corrupt"},
                        Case{"duplicate:rate=0.02,id=0x181,mask=0x7ff", "duplicate"}}) {
    SCOPED_TRACE(c.kind);
    start_broker({c.rule});
    const Run r = run(cfg, "lockstep", 1500, c.kind);
    kill(broker_.pid, SIGTERM);
    wait_exit(broker_);
    broker_.pid = -1;
    const std::string log = slurp(dir_ + "/broker.log");
    std::smatch m;
    ASSERT_TRUE(std::regex_search(log, m, std::regex(std::string(c.kind) + "=([0-9]+)"))) << log;
    const double injected = std::stod(m[1]);
    EXPECT_GT(injected, 5);
    std::printf("%s: injected %g lost %g no_new_data %g wrong_crc %g repeated %g late %g\n", c.kind,
                injected, r.fw.at("feedback.lost_frames"), r.fw.at("feedback.no_new_data"),
                r.fw.at("frames_rejected.wrong_crc"), r.fw.at("frames_rejected.repeated"),
                r.fw.at("frames_rejected.late"));
    if (std::string(c.kind) == "drop") {
      // No TPDO1 in the cycle: the firmware waits past the drive's own wait, the drive's next
      // SYNC comes, and the firmware answers only that newest cycle (the cycle binding): the
      // dropped cycle is one it skipped, and one without a command at the drive.
      // (A firmware starved beyond the drive's 50 ms wait on the loaded machine misses more.)
      EXPECT_GE(r.fw.at("deadline_misses"), injected);
      EXPECT_GE(r.drive.at("missing_commands"), r.fw.at("deadline_misses"));
    } else if (std::string(c.kind) == "corrupt") {
      EXPECT_EQ(r.fw.at("frames_rejected.wrong_crc"), injected);
      EXPECT_GE(r.fw.at("bad_feedback_cycles"), injected);  // the cycle had no usable feedback
    } else {
      // A copy in the same cycle is repeated; one that reaches the firmware after the next
      // SYNC is late (bound to the cycle before).
      EXPECT_EQ(r.fw.at("frames_rejected.repeated") + r.fw.at("frames_rejected.late"), injected);
    }
    EXPECT_EQ(r.fw.at("faults"), 0);  // isolated faults: the watchdog needs 5 in a row
    EXPECT_EQ(r.fw.at("allocations_after_start"), 0);
  }
}

TEST_F(JointFwProcesses, RealtimeOneKilohertzForTenSecondsCountsEveryFrame) {
  start_broker();
  const std::string cfg = std::string(DSERVO_FW_EXAMPLES) + "/joint1-realtime.yaml";
  const Run r = run(cfg, "realtime", 10000, "rt");
  ASSERT_EQ(r.drive.at("cycles"), 10000);
  // Every feedback frame the drive sent reached the firmware's checker, in sequence.
  const double received = r.fw.at("feedback.ok") + r.fw.at("feedback.ok_some_lost") +
                          r.fw.at("feedback.initial") + r.fw.at("frames_rejected.total");
  // The drive runs on its own 1 ms timer and produces the SYNC; the firmware steps on that SYNC
  // (sync_runner.hpp). The drive's last frame may still be on its way when the firmware ends
  // its last cycle. Nothing is corrupted or out of sequence. A firmware that was not scheduled
  // for more than a period takes two SYNCs at once and finds the older cycle's TPDO1 late:
  // counted.
  EXPECT_LE(r.drive.at("tpdo1_sent") - received, 1);
  EXPECT_GE(r.drive.at("tpdo1_sent") - received, 0);
  EXPECT_EQ(r.fw.at("feedback.lost_frames"), 0);
  EXPECT_EQ(r.fw.at("frames_rejected.wrong_crc"), 0);
  EXPECT_EQ(r.fw.at("frames_rejected.wrong_length"), 0);
  // A tick that takes the frames of more than 7 SYNC periods at once (the process starved on
  // the loaded machine) judges them all against the newest SYNC: wrong sequence beyond 7, and
  // beyond 15 the counter of an older TPDO1 aliases (repeated). Counted, not asserted.
  EXPECT_EQ(r.fw.at("frames_rejected.total"), r.fw.at("frames_rejected.late") +
                                                  r.fw.at("frames_rejected.wrong_sequence") +
                                                  r.fw.at("frames_rejected.repeated"));
  std::printf("realtime feedback: late=%g wrong_sequence=%g repeated=%g\n",
              r.fw.at("frames_rejected.late"), r.fw.at("frames_rejected.wrong_sequence"),
              r.fw.at("frames_rejected.repeated"));
  // ... and every command reached the drive and passed the binding or was counted: applied in
  // its cycle, or late (it came after the next SYNC: never applied; the firmware was not
  // scheduled in time), or wrong sequence (it fell more than 7 cycles behind under load).
  // Counted, never applied, not asserted: how many depends on the machine's load (measured
  // 2026-12-15 on the shared 2-core machine with a fuzzer and a build running: 16 of 9986
  // late; with the former loop on its own timer, not locked to the SYNC: 10 % to 84 %).
  // Never repeated: the loop steps once per new SYNC, so no two commands answer one SYNC.
  EXPECT_EQ(r.drive.at("rpdo1_wrong_crc"), 0);
  EXPECT_LE(r.drive.at("rpdo1_ok") + r.drive.at("rpdo1_late") + r.drive.at("rpdo1_repeated") +
                r.drive.at("rpdo1_wrong_sequence"),
            r.drive.at("rpdo1_frames"));
  std::printf("realtime: rpdo1 frames=%g ok=%g late=%g repeated=%g; feedback late=%g\n",
              r.drive.at("rpdo1_frames"), r.drive.at("rpdo1_ok"), r.drive.at("rpdo1_late"),
              r.drive.at("rpdo1_repeated"), r.fw.at("frames_rejected.late"));
  EXPECT_GT(r.drive.at("rpdo1_ok"), 0);
  EXPECT_EQ(r.drive.at("rpdo1_repeated"), 0);
  // The summary gives the SYNC-to-command latency of every stepped cycle.
  EXPECT_GE(r.fw.at("sync_to_command_us.samples"), r.drive.at("rpdo1_frames"));
  EXPECT_LE(r.fw.at("sync_to_command_us.p50_upper"), r.fw.at("sync_to_command_us.p99_upper"));
  std::printf("realtime: SYNC to command p50 <= %g us, p99 <= %g us, max %g us\n",
              r.fw.at("sync_to_command_us.p50_upper"), r.fw.at("sync_to_command_us.p99_upper"),
              r.fw.at("sync_to_command_us.max"));
  EXPECT_EQ(r.fw.at("allocations_after_start"), 0);
  EXPECT_NEAR(r.drive.at("q_final_rad"), 0.5, 5e-3);
  std::printf("realtime: deadline_misses=%g drive_overruns=%g max_abs_error_rad=%g\n",
              r.fw.at("deadline_misses"), r.drive.at("overruns"), r.fw.at("max_abs_error_rad"));
}

TEST_F(JointFwProcesses, BadConfigExitsWithStatusTwoNamingFileLineAndField) {
  const std::string cfg = config_with("joint1.yaml", "bogus_key: 1\n");
  Child fw = spawn({DSERVO_FW_EXE, "--config", cfg, "--bus", "loopback:none"}, dir_ + "/bad.log");
  EXPECT_EQ(wait_exit(fw), 2);
  const std::string log = slurp(dir_ + "/bad.log");
  EXPECT_NE(log.find("cfg.yaml:"), std::string::npos) << log;
  EXPECT_NE(log.find("bogus_key: unknown key"), std::string::npos) << log;
}

}  // namespace
