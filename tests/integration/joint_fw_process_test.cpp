// dservo-fw against the stand-in drive, each its own process on the loopback bus (broker
// dservo-canbus). Counts frames and compares files; no wall-clock timing assertions.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/protocol/protocol.hpp"

#include "process.hpp"
#include "run_command.hpp"

namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

// The numeric fields of the summary JSON, nested keys as "outer.inner".
// Every number of an object, nested objects' keys joined with '.'.
void collect_numbers(const nlohmann::json& o, const std::string& prefix, std::map<std::string, double>& out) {
  for (const auto& [k, v] : o.items()) {
    if (v.is_number()) out[prefix + k] = v.get<double>();
    if (v.is_object()) collect_numbers(v, prefix + k + ".", out);
  }
}

std::map<std::string, double> json_numbers(const std::string& text) {
  std::map<std::string, double> out;
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_object()) collect_numbers(j, "", out);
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
  // The commanded joint 1 on this bus reports (dservo status --json) a position within 1 mrad
  // of `q_rad`, read up to 20 times 50 ms apart: on a loaded machine a joint holding there can
  // be pushed out of that window for a few cycles by missed deadlines (its drive keeps the last
  // voltage), and the loop brings it back. Every read that is not is printed. `last`, when
  // given, gets the last status read.
  void expect_joint_reports(double q_rad, nlohmann::json* last = nullptr) {
    double q = 1e9;
    for (int read = 0; read < 20; ++read) {
      const auto js = dservo::test::run_command_split(std::string(DSERVO_EXE) + " status --bus " + bus() +
                                                      " --joints 1 --timeout-s 20 --json");
      ASSERT_EQ(js.status, 0) << js.err;
      const nlohmann::json j = nlohmann::json::parse(js.out, nullptr, false);
      ASSERT_TRUE(j.is_array()) << js.out;
      if (last != nullptr) *last = j;
      q = j[0]["q_rad"].get<double>();
      if (std::fabs(q - q_rad) <= 1e-3) return;
      std::printf("status read %d: q = %.6f rad, not yet within 1 mrad of %.6f\n", read + 1, q, q_rad);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    EXPECT_NEAR(q, q_rad, 1e-3);
  }
  // Stops a running commanded firmware (SIGTERM: exit 0) once it reports `q_rad`, then its
  // stand-in drive (logs `tag`-fw.log, `tag`-drive.log); the drive's motor, the independent
  // truth, ends within 1 mrad of `q_rad`.
  void stop_and_expect_drive_at(Child& fw, Child& drive, const std::string& tag, double q_rad) {
    ASSERT_NO_FATAL_FAILURE(expect_joint_reports(q_rad));
    kill(fw.pid, SIGTERM);
    EXPECT_EQ(wait_exit(fw), 0) << slurp(dir_ + "/" + tag + "-fw.log");
    kill(drive.pid, SIGTERM);
    wait_exit(drive);
    const auto d = result_line(slurp(dir_ + "/" + tag + "-drive.log"));
    ASSERT_TRUE(d.count("q_final_rad"));
    EXPECT_NEAR(d.at("q_final_rad"), q_rad, 1e-3);
  }
  // A commanded dservo-fw (joint1-realtime.yaml with a `command` section, its summary in
  // dir/TAG-fw.json) and the stand-in drive in real time on a new broker's bus, for the terminal
  // commands to act on.
  struct Commanded {
    Child drive, fw;
  };
  Commanded start_commanded(const std::string& tag) {
    start_broker();
    const std::string cfg = config_with("joint1-realtime.yaml", "command:\n");
    Commanded c;
    c.drive = spawn({STANDIN_DRIVE_EXE, "--bus", bus(), "--mode", "realtime", "--cycles", "600000", "--wait-ms", "50",
                     "--rpdo-timeout-cycles", "100000"},
                    dir_ + "/" + tag + "-drive.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    c.fw = spawn({DSERVO_FW_EXE, "--config", cfg, "--bus", bus(), "--mode", "realtime", "--summary",
                  dir_ + "/" + tag + "-fw.json"},
                 dir_ + "/" + tag + "-fw.log");
    return c;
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
  // (sync_runner.hpp). The frames the firmware never read are those still on their way when the
  // SIGTERM came: the feedback of the last SYNC it took, and of each SYNC after it (a firmware
  // not scheduled in the drive's last milliseconds on the loaded machine; the ASan stage of the
  // CI run read 2 missing). Nothing is corrupted or out of sequence. A firmware that was not
  // scheduled for more than a period takes two SYNCs at once and finds the older cycle's TPDO1
  // late: counted.
  const double sync_cycles = r.fw.at("sync_cycles");
  EXPECT_LE(sync_cycles, r.drive.at("cycles"));
  EXPECT_GE(sync_cycles, r.fw.at("cycles"));
  std::printf("realtime: drive SYNCs=%g firmware took %g; feedback sent=%g read=%g\n",
              r.drive.at("cycles"), sync_cycles, r.drive.at("tpdo1_sent"), received);
  EXPECT_LE(r.drive.at("tpdo1_sent") - received, 1 + (r.drive.at("cycles") - sync_cycles));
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

namespace {

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;

// A commanded dservo-fw (the example with a `command` section) on the loopback bus in real
// time with the stand-in drive, and this test as its supervisor: a bus node that speaks only the
// protocol (firmware/protocol README, "The commandable joint"). It enables the controller, gives
// it a PP move to 0.3 rad in 0.8 s starting at a SYNC counter 30 cycles ahead, and reads the
// joint's TPDO1 status and TPDO2 position; the drive's final position is the plant's truth.
TEST_F(JointFwProcesses, RealtimeCommandedJointTakesAMoveFromItsSupervisor) {
  start_broker();
  const std::string cfg = config_with("joint1-realtime.yaml", "command: {slot_period: 1}\n");
  const std::string tag = "cmd";
  Child drive = spawn({STANDIN_DRIVE_EXE, "--bus", bus(), "--mode", "realtime", "--cycles", "4000",
                       "--wait-ms", "50", "--rpdo-timeout-cycles", "100000"},
                      dir_ + "/" + tag + "-drive.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  Child fw = spawn({DSERVO_FW_EXE, "--config", cfg, "--bus", bus(), "--mode", "realtime", "--summary",
                    dir_ + "/" + tag + ".json"},
                   dir_ + "/" + tag + "-fw.log");
  dservo::hal::OpenResult sup = dservo::hal::open_bus(bus());
  ASSERT_TRUE(sup) << sup.error;
  const uint8_t node = 0x41;
  dp::E2ESender cmd_tx{}, sp_tx{};
  dp::E2ECheckerState status_rx{}, position_rx{};
  sys::e2e_expect_counter_zero(status_rx);
  sys::e2e_expect_counter_zero(position_rx);
  auto send = [&](const dp::Frame& f) {
    dservo::hal::CanFrame h;
    ASSERT_TRUE(dservo::buslink::to_hal(f, h));
    ASSERT_EQ(sup.bus->send(h, dservo::hal::Timeout::from_ms(10)), dservo::hal::Status::ok);
  };
  auto command = [&](uint16_t cw, uint8_t start, uint8_t id) {
    dp::Frame f;
    ASSERT_EQ(sys::encode_command(node, {cw, 1, start, id}, cmd_tx, f), dp::CodecStatus::kOk);
    send(f);
  };
  uint8_t sync = 0;
  long syncs = 0, statuses = 0;
  sys::Status status{};
  double position_rad = 0;
  uint8_t start = 0;
  long move_sent_at = -1, reached_at = -1;
  // Target reached means within the position window (0x6067, 1 mrad): the joint is then read
  // on for 300 SYNCs more, holding, before its position is judged.
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::seconds(6);
  while (std::chrono::steady_clock::now() < t_end && (reached_at < 0 || syncs < reached_at + 300)) {
    dservo::hal::CanFrame h;
    if (sup.bus->receive(h, dservo::hal::Timeout::from_ms(20)) != dservo::hal::Status::ok) continue;
    dp::Frame f;
    if (!dservo::buslink::to_protocol(h, f)) continue;
    dp::sync::Sync m;
    if (f.id == dp::kSyncCobId && dp::sync::decode_sync(f, m) && m.has_counter) {
      sync = m.counter;
      ++syncs;
      if (syncs % 100 == 1) {
        dp::Frame hb;
        dp::nmt::encode_heartbeat(sys::kSupervisorNodeId, dp::nmt::NodeState::kOperational, hb);
        send(hb);
      }
      // Shutdown, Switch on, Enable operation, 20 SYNCs apart, once the joint reports.
      if (statuses > 0 && syncs == 200) command(dp::cia402::cw::kCmdShutdown, 0, 0);
      if (syncs == 220) command(dp::cia402::cw::kCmdSwitchOn, 0, 0);
      if (syncs == 240) command(dp::cia402::cw::kCmdEnableOperation, 0, 0);
      if (syncs == 400) {
        dp::Frame p;
        ASSERT_EQ(sys::encode_setpoint(node, {3, sys::position_to_raw(0.3).raw, 800}, sp_tx, p), dp::CodecStatus::kOk);
        send(p);
      }
      if (syncs == 402) {
        start = sys::sync_add(sync, 30, 240);
        command(dp::cia402::cw::kCmdEnableOperation | dp::cia402::cw::kNewSetpoint, start, 3);
        move_sent_at = syncs;
      }
      continue;
    }
    if (sys::receive_status(node, sys::status_checker_config(node), status_rx, f, status).status ==
        dp::CodecStatus::kOk) {
      ++statuses;
      if (reached_at < 0 && move_sent_at > 0 && syncs > move_sent_at + 100 &&
          (status.statusword & dp::cia402::sw::kTargetReached)) {
        reached_at = syncs;
      }
      continue;
    }
    sys::PositionReport pr;
    if (sys::receive_position(node, sys::position_checker_config(node), position_rx, f, pr).status ==
        dp::CodecStatus::kOk) {
      position_rad = sys::position_from_raw(pr.position_actual);
    }
  }
  kill(fw.pid, SIGTERM);
  const int fw_rc = wait_exit(fw);
  kill(drive.pid, SIGTERM);
  wait_exit(drive);
  const auto d = result_line(slurp(dir_ + "/" + tag + "-drive.log"));
  std::printf("commanded: %ld SYNCs, %ld status frames, target reached %ld SYNCs after the command, joint at %.6f rad (drive %.6f)\n",
              syncs, statuses, reached_at - move_sent_at, position_rad, d.count("q_final_rad") ? d.at("q_final_rad") : -1.0);
  EXPECT_EQ(fw_rc, 0) << slurp(dir_ + "/" + tag + "-fw.log");
  ASSERT_GT(statuses, 100);
  ASSERT_GT(reached_at, 0) << "statusword 0x" << std::hex << status.statusword;
  EXPECT_GE(reached_at - move_sent_at, 30 + 800 - 50);  // it started at the named SYNC and took its 0.8 s
  EXPECT_NEAR(position_rad, 0.3, 1e-3);
  ASSERT_TRUE(d.count("q_final_rad"));
  EXPECT_NEAR(d.at("q_final_rad"), 0.3, 1e-3);
}

}  // namespace

namespace {

// The terminal commands against a running commanded joint (dservo-fw with the stand-in drive in
// real time on the loopback bus): `dservo status` reads it, `dservo move` moves it (the drive's
// motor is the truth of where it went), a second `dservo move` (a new session) moves it back,
// `dservo stop` brings it to Quick stop active, and `dservo status --json` says so.
TEST_F(JointFwProcesses, TerminalCommandsMoveAndStopARunningJoint) {
  Commanded c = start_commanded("term");
  const std::string dservo = std::string(DSERVO_EXE) + " ";
  const std::string on = " --bus " + bus() + " --joints 1 --timeout-s 20";
  const auto st = dservo::test::run_command_split(dservo + "status" + on);
  EXPECT_EQ(st.status, 0) << st.err;
  EXPECT_NE(st.out.find("joint 1: Switch on disabled"), std::string::npos) << st.out;
  const auto mv = dservo::test::run_command_split(dservo + "move" + on + " --to 0.25 --duration-s 0.6");
  EXPECT_EQ(mv.status, 0) << mv.out << mv.err;
  // "joint 1: Operation enabled, PP, target reached, q = 0.249855 rad, ...": within the
  // position window (0x6067, 1 mrad) of the target, plus the 1e-7 rad LSB of TPDO2.
  const auto q_of = [](const std::string& out) {
    std::smatch m;
    return std::regex_search(out, m, std::regex("target reached, q = (-?[0-9.]+) rad")) ? std::stod(m[1]) : 1e9;
  };
  EXPECT_NE(mv.out.find("joint 1: Operation enabled, PP, target reached"), std::string::npos) << mv.out;
  EXPECT_NEAR(q_of(mv.out), 0.25, 1e-3 + 1e-7) << mv.out;
  const auto back = dservo::test::run_command_split(dservo + "move" + on + " --to -0.1 --duration-s 0.4");
  EXPECT_EQ(back.status, 0) << back.out << back.err;
  EXPECT_NEAR(q_of(back.out), -0.1, 1e-3 + 1e-7) << back.out;
  const auto stop = dservo::test::run_command_split(dservo + "stop" + on);
  EXPECT_EQ(stop.status, 0) << stop.out << stop.err;
  const auto js = dservo::test::run_command_split(dservo + "status" + on + " --json");
  EXPECT_EQ(js.status, 0) << js.err;
  const nlohmann::json j = nlohmann::json::parse(js.out, nullptr, false);
  ASSERT_TRUE(j.is_array()) << js.out;
  EXPECT_EQ(j[0]["state"], "Quick stop active");
  ASSERT_NO_FATAL_FAILURE(expect_joint_reports(-0.1));
  const auto bad = dservo::test::run_command_split(dservo + "move" + on + " --to 0.1,0.2");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("--to has 2 targets for 1 joints"), std::string::npos) << bad.err;
  ASSERT_NO_FATAL_FAILURE(stop_and_expect_drive_at(c.fw, c.drive, "term", -0.1));
  // Nobody on the bus: a clear error and exit 1.
  const auto none = dservo::test::run_command_split(dservo + "status --bus loopback:nobody-" + name_ + " --joints 1 --timeout-s 0.5");
  EXPECT_EQ(none.status, 1);
  EXPECT_FALSE(none.err.empty());
}

// A joint lost mid-move: its controller is killed while `dservo move` waits for it. The
// supervisor's heartbeat consumer (300 SYNC periods by default; 150 here, the joint's
// heartbeat every 100) names the joint and
// the command exits 3, where it would otherwise wait out its 20 s timeout.
TEST_F(JointFwProcesses, TerminalMoveSaysWhichJointWasLostAndExitsThree) {
  Commanded c = start_commanded("lost");
  const auto st = dservo::test::run_command_split(std::string(DSERVO_EXE) + " status --bus " + bus() + " --joints 1 --timeout-s 20");
  ASSERT_EQ(st.status, 0) << st.out << st.err;
  Child mv = spawn({DSERVO_EXE, "move", "--bus", bus(), "--joints", "1", "--timeout-s", "20", "--joint-heartbeat-timeout",
                    "150", "--to", "0.3", "--duration-s", "3"},
                   dir_ + "/lost-move.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // enabled, and moving
  kill(c.fw.pid, SIGKILL);
  wait_exit(c.fw);
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = wait_exit(mv);
  const double waited_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string out = slurp(dir_ + "/lost-move.log");
  EXPECT_EQ(rc, 3) << out;
  EXPECT_TRUE(std::regex_search(out, std::regex("dservo move: joint 1 lost: no heartbeat from its controller for 15[1-9] SYNC periods")))
      << out;
  EXPECT_NE(out.find(", lost: no heartbeat for"), std::string::npos) << out;  // in the status it prints
  EXPECT_EQ(out.find("within 20 s"), std::string::npos) << out;
  std::printf("dservo move ended %.3f s after the firmware was killed\n", waited_s);
  EXPECT_LT(waited_s, 10.0) << "the loss, not the timeout, ended the command";
  kill(c.drive.pid, SIGTERM);
  wait_exit(c.drive);
}

// dservo sdo against a running commanded joint (its controller's SDO server at run time): the
// identity and a profile limit read back, a write read back, the refusals as CiA 301 aborts
// (exit 3), a malformed object name (exit 2); the fw summary counts what it answered.
TEST_F(JointFwProcesses, TerminalSdoReadsAndWritesTheControllersObjects) {
  Commanded c = start_commanded("sdo");
  const std::string sdo = std::string(DSERVO_EXE) + " sdo --bus " + bus() + " --joints 1 --timeout-s 20 ";
  const auto id = dservo::test::run_command_split(sdo + "0x1018:2");
  EXPECT_EQ(id.status, 0) << id.out << id.err;
  EXPECT_NE(id.out.find("joint 1: 0x1018:2 (Product code) = 1088 (0x00000440)"), std::string::npos) << id.out;
  const auto v0 = dservo::test::run_command_split(sdo + "0x6081");
  EXPECT_NE(v0.out.find("= 1000000 (0x000F4240)"), std::string::npos) << v0.out << v0.err;  // 1 rad/s configured
  const auto w = dservo::test::run_command_split(sdo + "0x6081 --write 250000");
  EXPECT_EQ(w.status, 0) << w.out << w.err;
  EXPECT_NE(w.out.find("written: 250000"), std::string::npos) << w.out;
  const auto v1 = dservo::test::run_command_split(sdo + "0x6081");
  EXPECT_NE(v1.out.find("= 250000 (0x0003D090)"), std::string::npos) << v1.out << v1.err;
  const auto ro = dservo::test::run_command_split(sdo + "0x1000 --write 1");
  EXPECT_EQ(ro.status, 3) << ro.out << ro.err;
  EXPECT_NE(ro.out.find("abort 0x06010002, attempt to write a read-only object"), std::string::npos) << ro.out;
  const auto none = dservo::test::run_command_split(sdo + "0x2000");
  EXPECT_EQ(none.status, 3) << none.out << none.err;
  EXPECT_NE(none.out.find("abort 0x06020000"), std::string::npos) << none.out;
  const auto bad = dservo::test::run_command_split(sdo + "0x6081:x");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("an object is INDEX or INDEX:SUB"), std::string::npos) << bad.err;
  ASSERT_NO_FATAL_FAILURE(stop_and_expect_drive_at(c.fw, c.drive, "sdo", 0.0));
  const auto fwj = json_numbers(slurp(dir_ + "/sdo-fw.json"));
  EXPECT_EQ(fwj.at("command.sdo.requests"), 6);
  EXPECT_EQ(fwj.at("command.sdo.aborts"), 2);
  EXPECT_EQ(fwj.at("command.sdo.writes"), 1);
}

// dservo stream against a running commanded joint: a move to where the stream begins, the
// stream (a quintic in knots every 4 ms, written here), then halt and release, a move in PP
// after the stream, a reset with no fault, and the refusals of bad stream files.
TEST_F(JointFwProcesses, TerminalStreamFollowsAFileAndTheJointMovesInPpAfterIt) {
  Commanded c = start_commanded("stream");
  const std::string dservo = std::string(DSERVO_EXE) + " ";
  const std::string on = " --bus " + bus() + " --joints 1 --timeout-s 20";
  const auto mv = dservo::test::run_command_split(dservo + "move" + on + " --to 0.2 --duration-s 0.4");
  ASSERT_EQ(mv.status, 0) << mv.out << mv.err;
  // The stream: 0.2 -> 0.5 rad in 0.6 s, a quintic sampled every 4 ms, with a torque offset.
  const std::string file = dir_ + "/stream.csv";
  {
    std::ofstream f(file);
    f << "t_s,q1_rad,qd1_rad_s,qdd1_rad_s2,tau1_Nm\n";
    const int n = 151;
    for (int i = 0; i < n; ++i) {
      const double t = i * 0.004, s = t / 0.6;
      const double q = 0.2 + 0.3 * (10 * s * s * s - 15 * s * s * s * s + 6 * s * s * s * s * s);
      const double qd = 0.3 / 0.6 * (30 * s * s - 60 * s * s * s + 30 * s * s * s * s);
      const double qdd = 0.3 / 0.36 * (60 * s - 180 * s * s + 120 * s * s * s);
      const bool end = i == 0 || i == n - 1;
      char row[160];
      std::snprintf(row, sizeof row, "%.3f,%.9f,%.9f,%.9f,%.3f\n", t, end ? (i == 0 ? 0.2 : 0.5) : q, end ? 0.0 : qd,
                    end ? 0.0 : qdd, 0.5 * s);
      f << row;
    }
  }
  const auto st = dservo::test::run_command_split(dservo + "stream " + file + on);
  EXPECT_EQ(st.status, 0) << st.out << st.err;
  EXPECT_NE(st.out.find("stream: 151 knots per joint every 4 ms"), std::string::npos) << st.out;
  // The joint holds the stream's last knot, 0.5 rad: within the 1 mrad position window of it
  // (a single read once found it 1.1 mrad past, in a CI run with 46 missed deadlines).
  nlohmann::json j;
  ASSERT_NO_FATAL_FAILURE(expect_joint_reports(0.5, &j));
  EXPECT_EQ(j[0]["state"], "Operation enabled");
  EXPECT_EQ(j[0]["mode"], 8);  // CSP
  EXPECT_FALSE(j[0]["link_stop"].get<bool>());
  // Halt and release, then a PP move (the mode changes back after the stream).
  const auto h = dservo::test::run_command_split(dservo + "halt" + on);
  EXPECT_EQ(h.status, 0) << h.out << h.err;
  const auto hr = dservo::test::run_command_split(dservo + "halt --release" + on);
  EXPECT_EQ(hr.status, 0) << hr.out << hr.err;
  const auto back = dservo::test::run_command_split(dservo + "move" + on + " --to 0.1 --duration-s 0.4");
  EXPECT_EQ(back.status, 0) << back.out << back.err;
  EXPECT_NE(back.out.find("joint 1: Operation enabled, PP, target reached"), std::string::npos) << back.out;
  const auto rs = dservo::test::run_command_split(dservo + "reset" + on);
  EXPECT_EQ(rs.status, 0) << rs.out << rs.err;
  EXPECT_NE(rs.out.find("reset: no joint in Fault"), std::string::npos) << rs.out;
  // The file begins at 0.2 rad, the joint is at 0.1: refused, nothing sent.
  const auto far = dservo::test::run_command_split(dservo + "stream " + file + on);
  EXPECT_EQ(far.status, 2);
  // (The joint is where its move reported target reached: within the 1 mrad window of 0.1.)
  EXPECT_TRUE(std::regex_search(far.err, std::regex("q1_rad of the first row is 0\\.200000 rad but joint 1 is at "
                                                    "0\\.(09[89]|10[01])[0-9]* rad .*move it there first")))
      << far.err;
  {
    std::ofstream f(dir_ + "/bad.csv");
    f << "t_s,q1_rad,qd1_rad_s,qdd1_rad_s2\n0,0.1,0,0\n0.004,0.1,oops,0\n";
  }
  const auto bad = dservo::test::run_command_split(dservo + "stream " + dir_ + "/bad.csv" + on);
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("bad.csv:3: qd1_rad_s: 'oops' is not a finite number"), std::string::npos) << bad.err;
  ASSERT_NO_FATAL_FAILURE(stop_and_expect_drive_at(c.fw, c.drive, "stream", 0.1));
  const auto fwj = json_numbers(slurp(dir_ + "/stream-fw.json"));
  EXPECT_EQ(fwj.at("command.link_stops"), 0);
  EXPECT_EQ(fwj.at("command.stream_gaps"), 0);
  // Every knot (the opening copy and 151) received, or dropped and counted by reason (a knot
  // the real-time supervisor sent too late on a loaded machine). Each received knot became a
  // segment, unless the firmware skipped the cycles in which it was next (it then takes the
  // knot as the one in force: the ASan stage of a CI run had 152 knots, 151 segments and 86
  // missed deadlines).
  double dropped = 0;
  for (const char* k : {"incomplete", "rejected_frames", "late_or_early", "bad_tag", "duplicate", "overflowed"}) {
    dropped += fwj.at(std::string("command.knots_dropped.") + k);
  }
  const double knots = fwj.at("command.knots"), segments = fwj.at("command.segments");
  std::printf("stream: knots %g, segments %g, knots dropped %g, deadline misses %g\n", knots, segments, dropped,
              fwj.at("deadline_misses"));
  EXPECT_GE(knots + dropped, 152);
  EXPECT_LE(segments, knots);
  EXPECT_GE(segments + fwj.at("deadline_misses"), knots);
}

}  // namespace
