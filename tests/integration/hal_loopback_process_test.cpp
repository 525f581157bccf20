// Processes on the loopback bus: a broker, an echoing receiver and a 1 kHz periodic sender,
// each its own program. Frames are counted by sequence number and CRC; no timing assertions.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "dservo/hal/loopback.h"
#include "process.hpp"

namespace dservo::hal {
namespace {

using dservo::test::Child;
using dservo::test::slurp;
using dservo::test::spawn;
using dservo::test::wait_exit;

// "RESULT stream=0 sent=10 ..." lines → per stream, key → value
std::map<int, std::map<std::string, std::uint64_t>> parse_results(const std::string& text) {
  std::map<int, std::map<std::string, std::uint64_t>> out;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("RESULT ", 0) != 0) continue;
    std::istringstream words(line.substr(7));
    std::string w;
    std::map<std::string, std::uint64_t> kv;
    while (words >> w) {
      const auto eq = w.find('=');
      kv[w.substr(0, eq)] = std::stoull(w.substr(eq + 1));
    }
    out[static_cast<int>(kv["stream"])] = kv;
  }
  return out;
}

class LoopbackProcesses : public ::testing::Test {
 protected:
  void SetUp() override {
    name_ = "it" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = ::testing::TempDir();
  }
  void TearDown() override {
    if (broker_.pid > 0) {
      kill(broker_.pid, SIGTERM);
      wait_exit(broker_);
    }
  }
  void start_broker(std::vector<std::string> extra) {
    std::vector<std::string> args = {DSERVO_CANBUS_EXE, name_, "--die-with-parent"};
    args.insert(args.end(), extra.begin(), extra.end());
    broker_ = spawn(args, dir_ + name_ + ".broker");
  }
  // Waits (bounded) until `n` frame nodes are connected, so nothing is sent before the echo
  // listens.
  bool wait_nodes(std::uint32_t n) {
    for (int i = 0; i < 500; ++i) {
      BusStats s;
      if (query_loopback_stats(name_, s, Timeout::from_ms(500)) == Status::ok && s.nodes >= n) {
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  Child node(const std::string& role, std::vector<std::string> extra) {
    std::vector<std::string> args = {HAL_CYCLIC_NODE_EXE, "--bus",
                                     "loopback:" + name_ + "?wait_ms=5000", "--role", role};
    args.insert(args.end(), extra.begin(), extra.end());
    return spawn(args, dir_ + name_ + "." + role);
  }

  std::string name_, dir_;
  Child broker_;
};

TEST_F(LoopbackProcesses, OneKilohertzForTenSecondsLosesNoFrameInEitherDirection) {
  start_broker({});
  Child echo = node("echo", {});
  ASSERT_TRUE(wait_nodes(1));
  Child sender = node("sender", {"--rate-hz", "1000", "--duration-s", "10"});
  EXPECT_EQ(wait_exit(sender), 0) << slurp(sender.out_path);
  ASSERT_EQ(wait_exit(echo), 0) << slurp(echo.out_path);
  const std::string sender_out = slurp(sender.out_path);
  std::printf("%s", sender_out.c_str());
  EXPECT_NE(sender_out.find("sent=10000 stream0_sent=10000 echoes0=10000 "), std::string::npos)
      << sender_out;
  auto r = parse_results(slurp(echo.out_path));
  ASSERT_EQ(r.count(0), 1u) << slurp(echo.out_path);
  EXPECT_EQ(r[0]["sent"], 10000u);
  EXPECT_EQ(r[0]["valid"], 10000u);
  EXPECT_EQ(r[0]["received"], 10000u);
  EXPECT_EQ(r[0]["lost"], 0u);
  EXPECT_EQ(r[0]["corrupt"], 0u);
  EXPECT_EQ(r[0]["duplicate"], 0u);
  EXPECT_EQ(r[0]["late"], 0u) << "frames arrive in the order they were sent";
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name_, s, Timeout::from_ms(2000)), Status::ok);
  EXPECT_EQ(s.frames_in, 20001u) << "10000 frames, 10000 echoes, one end frame";
  EXPECT_EQ(s.receiver_overflow, 0u);
  EXPECT_EQ(s.rejected, 0u);
}

TEST_F(LoopbackProcesses, EveryInjectedFaultIsDetectedAndMatchesTheBrokersCount) {
  // One stream per fault kind, told apart by id: 0x100 drop, 0x101 corrupt, 0x102 duplicate,
  // 0x103 delay (20 ms: five of that stream's periods, so a delayed frame arrives late).
  start_broker({"--seed", "7", "--fault", "drop:rate=0.03,id=0x100,mask=0x7ff", "--fault",
                "corrupt:rate=0.03,id=0x101,mask=0x7ff", "--fault",
                "duplicate:rate=0.03,id=0x102,mask=0x7ff", "--fault",
                "delay:rate=0.03,ms=20,id=0x103,mask=0x7ff"});
  Child echo = node("echo", {"--streams", "4"});
  ASSERT_TRUE(wait_nodes(1));
  Child sender = node("sender", {"--rate-hz", "1000", "--duration-s", "4", "--streams", "4"});
  EXPECT_EQ(wait_exit(sender), 0) << slurp(sender.out_path);
  ASSERT_EQ(wait_exit(echo), 0) << slurp(echo.out_path);
  auto r = parse_results(slurp(echo.out_path));
  ASSERT_EQ(r.size(), 4u) << slurp(echo.out_path);
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name_, s, Timeout::from_ms(2000)), Status::ok);
  const std::uint64_t drop = s.injected[0], corrupt = s.injected[1], dup = s.injected[2],
                      delay = s.injected[3];
  std::printf("injected drop=%llu corrupt=%llu duplicate=%llu delay=%llu\n",
              static_cast<unsigned long long>(drop), static_cast<unsigned long long>(corrupt),
              static_cast<unsigned long long>(dup), static_cast<unsigned long long>(delay));
  for (int k = 0; k < 4; ++k) EXPECT_EQ(r[k]["sent"], 1000u);
  EXPECT_GT(drop, 0u);
  EXPECT_GT(corrupt, 0u);
  EXPECT_GT(dup, 0u);
  EXPECT_GT(delay, 0u);
  EXPECT_EQ(r[0]["lost"], drop);
  EXPECT_EQ(r[1]["corrupt"], corrupt);
  EXPECT_EQ(r[2]["duplicate"], dup);
  EXPECT_EQ(r[3]["late"], delay);
  // and nothing else went wrong on any stream
  EXPECT_EQ(r[0]["corrupt"] + r[0]["duplicate"] + r[0]["late"], 0u);
  EXPECT_EQ(r[1]["lost"] + r[1]["duplicate"] + r[1]["late"], 0u);
  EXPECT_EQ(r[2]["lost"] + r[2]["corrupt"] + r[2]["late"], 0u);
  EXPECT_EQ(r[3]["lost"] + r[3]["corrupt"] + r[3]["duplicate"], 0u);
  EXPECT_EQ(s.receiver_overflow, 0u);
}

TEST_F(LoopbackProcesses, BrokerReportsItsStatisticsOnExit) {
  start_broker({"--bitrate", "1000000"});
  ASSERT_TRUE(wait_nodes(0));
  kill(broker_.pid, SIGTERM);
  EXPECT_EQ(wait_exit(broker_), 0);
  const std::string out = slurp(broker_.out_path);
  broker_.pid = -1;
  EXPECT_NE(out.find("frames_in=0"), std::string::npos) << out;
  EXPECT_NE(out.find("of 1000000 bit/s"), std::string::npos) << out;
}

}  // namespace
}  // namespace dservo::hal
