// dservo-fw when the other side of the bus dies, each its own process on the loopback bus
// (broker dservo-canbus): the stand-in drive (the SYNC producer) killed mid-run is a fault
// (sync_lost) after supervision.sync_lost_periods periods of the wall clock in lockstep too,
// not a hang; the broker killed is bus_lost. Either way dservo-fw latches the fault, writes its
// summary and exits with status 5 on its own. A firmware that waited forever is killed after
// 20 s, which fails the test.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "process.hpp"

namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

// The exit status within `limit_s`, or the status after SIGKILL (128 + 9) past it.
int wait_within(const Child& c, double limit_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
  while (std::chrono::steady_clock::now() < until) {
    int status = 0;
    if (waitpid(c.pid, &status, WNOHANG) == c.pid) {
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  kill(c.pid, SIGKILL);
  return wait_exit(c);
}

class JointFwLoss : public ::testing::Test {
 protected:
  void SetUp() override {
    name_ = "jfl" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    if (name_.size() > 60) name_.resize(60);
    dir_ = ::testing::TempDir() + name_;
    mkdir(dir_.c_str(), 0755);
    broker_ = spawn({DSERVO_CANBUS_EXE, name_, "--die-with-parent"}, dir_ + "/broker.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const std::string cfg = dir_ + "/cfg.yaml";
    std::ofstream(cfg) << slurp(std::string(DSERVO_FW_EXAMPLES) + "/joint1.yaml")
                       << "supervision: {sync_lost_periods: 200}\n";
    drive_ = spawn({STANDIN_DRIVE_EXE, "--bus", bus(), "--mode", "lockstep", "--cycles",
                    "1000000", "--wait-ms", "50", "--rpdo-timeout-cycles", "100000"},
                   dir_ + "/drive.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    fw_ = spawn({DSERVO_FW_EXE, "--config", cfg, "--bus", bus(), "--mode", "lockstep",
                 "--summary", dir_ + "/fw.json"},
                dir_ + "/fw.log");
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // running by then
  }
  void TearDown() override {
    for (Child* c : {&drive_, &broker_}) {
      if (c->pid > 0 && kill(c->pid, SIGKILL) == 0) wait_exit(*c);
    }
  }
  std::string bus() const { return "loopback:" + name_ + "?wait_ms=3000"; }
  void kill_now(Child& c) {
    kill(c.pid, SIGKILL);
    wait_exit(c);
    c.pid = -1;
  }
  void expect_fault(const char* kind) {
    const std::string log = slurp(dir_ + "/fw.log");
    const nlohmann::json j = nlohmann::json::parse(slurp(dir_ + "/fw.json"), nullptr, false);
    ASSERT_TRUE(j.is_object()) << log;
    EXPECT_EQ(j["run_end"], kind);
    EXPECT_EQ(j["final_fault"], kind);
    EXPECT_EQ(j["faults_by_kind"][kind], 1);
    EXPECT_GT(j["faults_first_cycle"][kind].get<long>(), 500);  // it had been running
    EXPECT_EQ(j["final_reaction"], "sto");
    EXPECT_EQ(j["allocations_after_start"], 0);
    EXPECT_NE(log.find(std::string("fault ") + kind), std::string::npos) << log;
  }

  std::string name_, dir_;
  Child broker_, drive_, fw_;
};

TEST_F(JointFwLoss, DeadSyncProducerIsSyncLostAndExitFive) {
  kill_now(drive_);
  EXPECT_EQ(wait_within(fw_, 20), 5) << slurp(dir_ + "/fw.log");
  expect_fault("sync_lost");
}

TEST_F(JointFwLoss, DeadBrokerIsBusLostAndExitFive) {
  kill_now(broker_);
  EXPECT_EQ(wait_within(fw_, 20), 5) << slurp(dir_ + "/fw.log");
  expect_fault("bus_lost");
}

}  // namespace
