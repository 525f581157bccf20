// No command lag in lockstep, whatever the bus duplicates or delays: the broker (virtual time,
// as `dservo run` uses it), dservo-sim run and dservo-fw (firmware/app/examples/joint1.yaml: the
// textbook arm's joint 1, scheme 2, a quintic move) as processes, once on a clean bus and then
// with the broker's fault injection on the cyclic frames. The plant's applied commands per
// cycle (v_c of plant.csv) must be the clean run's, cycle for cycle: a duplicated or delayed
// RPDO1 is never lost, and with the cycle binding (firmware/buslink rule 3) it can neither end a
// cycle early (a duplicate, a late frame) nor be applied in another cycle. The firmware's
// tracking error must then equal the clean run's (within 1 %, measured: identical).
//
// Without the binding, the first duplicate ends the next cycle at the simulator and the real
// commands stay one cycle late for the rest of the run, and every further duplicate adds a cycle.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <regex>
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

struct LagRun {
  std::vector<std::string> v_c;  // plant.csv v_c_V per cycle, as written (exact)
  std::vector<std::string> q;    // plant.csv q_rad per cycle
  nlohmann::json sim, fw;
  long injected = 0;  // faults the broker injected
};

class CommandLag : public ::testing::Test {
 protected:
  void SetUp() override {
    static int serial = 0;
    base_ = "lag" + std::to_string(getpid()) + "-";
    dir_ = ::testing::TempDir() + base_ + std::to_string(serial++) + "/";
    mkdir(dir_.c_str(), 0755);
  }

  // One lockstep run of `duration_s` with the broker rule `fault` ("" = clean).
  LagRun run(const std::string& tag, const std::string& fault, const char* kind) {
    static int serial = 0;
    const std::string name = base_ + std::to_string(serial++);
    std::vector<std::string> bargs = {
        DSERVO_CANBUS_EXE, name, "--die-with-parent", "--virtual-time", "--sync-period-us", "1000",
        "--seed",          "7"};
    if (!fault.empty()) {
      bargs.push_back("--fault");
      bargs.push_back(fault);
    }
    Child broker = spawn(bargs, dir_ + tag + ".broker.log");
    bool up = false;
    for (int i = 0; i < 500 && !up; ++i) {
      dservo::hal::BusStats s;
      up = dservo::hal::query_loopback_stats(name, s, dservo::hal::Timeout::from_ms(200)) ==
           dservo::hal::Status::ok;
      if (!up) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_TRUE(up) << "broker";
    const std::string bus = "loopback:" + name + "?wait_ms=5000";
    const std::string plant = dir_ + tag + ".plant.csv";
    Child sim = spawn({DSERVO_SIM_EXE, "run", "--model",
                       std::string(DSERVO_SIM_MODELS_DIR) + "/textbook-2link.yaml", "--bus", bus,
                       "--joints", "1", "--mode", "lockstep", "--duration-s", "1.5", "--telemetry",
                       plant, "--summary", dir_ + tag + ".sim.json"},
                      dir_ + tag + ".sim.log");
    Child fw = spawn({DSERVO_FW_EXE, "--config", std::string(DSERVO_FW_EXAMPLES) + "/joint1.yaml",
                      "--bus", bus, "--mode", "lockstep", "--summary", dir_ + tag + ".fw.json"},
                     dir_ + tag + ".fw.log");
    EXPECT_EQ(wait_exit(sim), 0) << slurp(dir_ + tag + ".sim.log");
    kill(fw.pid, SIGTERM);
    EXPECT_EQ(wait_exit(fw), 0) << slurp(dir_ + tag + ".fw.log");
    kill(broker.pid, SIGTERM);
    wait_exit(broker);

    LagRun r;
    std::istringstream in(slurp(plant));
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      std::string x;
      while (std::getline(ss, x, ',')) f.push_back(x);
      if (f.size() < 7) continue;
      r.q.push_back(f[3]);
      r.v_c.push_back(f[6]);
    }
    r.sim = nlohmann::json::parse(slurp(dir_ + tag + ".sim.json"), nullptr, false);
    r.fw = nlohmann::json::parse(slurp(dir_ + tag + ".fw.json"), nullptr, false);
    if (kind != nullptr) {
      std::smatch m;
      const std::string log = slurp(dir_ + tag + ".broker.log");
      if (std::regex_search(log, m, std::regex(std::string(kind) + "=([0-9]+)"))) {
        r.injected = std::stol(m[1]);
      }
    }
    return r;
  }

  // Cycles whose applied command differs from the clean run's, and the lag: the smallest shift
  // s >= 0 for which v_c[k] == clean[k - s] in every cycle where the command moves (-1: none up
  // to 50 cycles).
  static void compare(const LagRun& clean, const LagRun& r, const std::string& what) {
    ASSERT_EQ(r.v_c.size(), clean.v_c.size()) << what;
    long differing = 0;
    for (std::size_t k = 0; k < clean.v_c.size(); ++k) differing += r.v_c[k] != clean.v_c[k];
    int lag = -1;
    for (int s = 0; s <= 50 && lag < 0; ++s) {
      bool same = true;
      for (std::size_t k = static_cast<std::size_t>(s); k < clean.v_c.size() && same; ++k) {
        same = r.v_c[k] == clean.v_c[k - static_cast<std::size_t>(s)];
      }
      if (same) lag = s;
    }
    const double e_clean = clean.fw.value("max_abs_error_rad", -1.0);
    const double e = r.fw.value("max_abs_error_rad", -1.0);
    const double rms_clean = clean.fw.value("rms_error_rad", -1.0);
    const double rms = r.fw.value("rms_error_rad", -1.0);
    const nlohmann::json& j = r.sim["joints"][0];
    std::printf(
        "%s: injected %ld; drive rejected repeated %d late %d; missed cycles %d; commands "
        "accepted %d (clean %d); cycles with another v_c %ld; lag %d cycles; max|e| %.9g rad "
        "(clean %.9g), rms %.9g (clean %.9g); fw rejected feedback repeated %d late %d\n",
        what.c_str(), r.injected, j["frames_rejected"].value("e2e_repeated", -1),
        j["frames_rejected"].value("e2e_late", -1), j.value("missed_cycles", -1),
        j.value("commands_accepted", -1), clean.sim["joints"][0].value("commands_accepted", -1),
        differing, lag, e, e_clean, rms, rms_clean, r.fw["frames_rejected"].value("repeated", -1),
        r.fw["frames_rejected"].value("late", -1));
    EXPECT_EQ(differing, 0) << what << ": every cycle applies the clean run's command";
    EXPECT_EQ(lag, 0) << what;
    EXPECT_EQ(r.q, clean.q) << what << ": the plant moves exactly as in the clean run";
    EXPECT_EQ(j.value("missed_cycles", -1), 0) << what;
    EXPECT_NEAR(e, e_clean, 0.01 * e_clean) << what;
    EXPECT_NEAR(rms, rms_clean, 0.01 * rms_clean) << what;
    EXPECT_EQ(r.fw.value("faults", -1), 0) << what;
  }

  std::string base_;  // the broker names' prefix
  std::string dir_;   // this test's output folder
};

TEST_F(CommandLag, DuplicatedAndDelayedCyclicFramesCauseNoCommandLag) {
  const LagRun clean = run("clean", "", nullptr);
  ASSERT_EQ(clean.v_c.size(), 1500u);
  ASSERT_GT(clean.fw.value("running_cycles", 0), 1200);
  ASSERT_EQ(clean.sim["joints"][0].value("missed_cycles", -1), 0);

  struct Case {
    const char* tag;
    const char* rule;
    const char* kind;
    const char* counter;  // the drive's (RPDO1) or the firmware's (TPDO1) count of the copies
    double min_injected;
  };
  for (const Case& c :
       {Case{"dup1", "duplicate:rate=0.01,id=0x200,mask=0x7f8", "duplicate", "rpdo1", 5},
        Case{"dup10", "duplicate:rate=0.10,id=0x200,mask=0x7f8", "duplicate", "rpdo1", 100},
        Case{"delay1", "delay:rate=0.01,id=0x200,mask=0x7f8,us=1500", "delay", "", 5},
        Case{"delay10", "delay:rate=0.10,id=0x200,mask=0x7f8,us=1500", "delay", "", 100},
        Case{"dupfb10", "duplicate:rate=0.10,id=0x180,mask=0x7f8", "duplicate", "tpdo1", 100}}) {
    SCOPED_TRACE(c.tag);
    const LagRun r = run(c.tag, c.rule, c.kind);
    EXPECT_GE(r.injected, c.min_injected) << c.tag;
    compare(clean, r, c.tag);
    const nlohmann::json& j = r.sim["joints"][0];
    if (std::string(c.counter) == "rpdo1") {
      // Every copy was seen by the drive and refused: repeated in its cycle, or (held back to
      // the next cycle, rule 4) late there, or ignored before NMT Operational (beyond the clean
      // run's count).
      const long extra_not_operational =
          j["frames_rejected"].value("not_operational", 0L) -
          clean.sim["joints"][0]["frames_rejected"].value("not_operational", 0L);
      // A copy of the last cycle's RPDO1 may come after the simulator stopped reading.
      const long counted = j["frames_rejected"].value("e2e_repeated", 0L) +
                           j["frames_rejected"].value("e2e_late", 0L) + extra_not_operational;
      EXPECT_LE(counted, r.injected) << c.tag;
      EXPECT_GE(counted, r.injected - 1)
          << c.tag << ": not_operational " << j["frames_rejected"].value("not_operational", 0L);
    } else if (std::string(c.counter) == "tpdo1") {
      EXPECT_EQ(
          r.fw["frames_rejected"].value("repeated", 0) + r.fw["frames_rejected"].value("late", 0),
          r.injected)
          << c.tag;
    }
  }
}

}  // namespace
