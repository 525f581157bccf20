#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "dservo/hal/bus_factory.h"
#include "dservo/hal/realtime.h"

namespace dservo::hal {
namespace {

TEST(BusSpec, ParsesBackendNameAndOptions) {
  BusSpec s;
  std::string e;
  ASSERT_TRUE(parse_bus_spec("loopback:arm?own=1&fd=1&wait_ms=250", s, e)) << e;
  EXPECT_EQ(s.backend, "loopback");
  EXPECT_EQ(s.name, "arm");
  EXPECT_TRUE(s.options.receive_own);
  EXPECT_TRUE(s.options.fd);
  EXPECT_EQ(s.wait_ms, 250);
  ASSERT_TRUE(parse_bus_spec("socketcan:can0", s, e)) << e;
  EXPECT_FALSE(s.options.receive_own);
}

TEST(BusSpec, MistakesAreRefusedWithAHint) {
  BusSpec s;
  std::string e;
  EXPECT_FALSE(parse_bus_spec("vcan0", s, e));
  EXPECT_NE(e.find("socketcan:IFNAME"), std::string::npos) << e;
  EXPECT_FALSE(parse_bus_spec("serial:tty0", s, e));
  EXPECT_NE(e.find("unknown backend"), std::string::npos) << e;
  EXPECT_FALSE(parse_bus_spec("inproc:", s, e));
  EXPECT_FALSE(parse_bus_spec("inproc:x?owm=1", s, e));
  EXPECT_NE(e.find("unknown option 'owm'"), std::string::npos) << e;
  EXPECT_FALSE(parse_bus_spec("inproc:x?rxq=0", s, e));
  EXPECT_FALSE(parse_bus_spec("socketcan:vcan0?wait_ms=5", s, e)) << "wait_ms is loopback only";
}

TEST(BusFactory, OpensInprocBusesBySpec) {
  OpenResult a = open_bus("inproc:factory");
  OpenResult b = open_bus("inproc:factory?own=1");
  ASSERT_TRUE(a) << a.error;
  ASSERT_TRUE(b) << b.error;
  EXPECT_STREQ(a.bus->name(), "inproc:factory");
  CanFrame f;
  f.id = 0x11;
  ASSERT_EQ(b.bus->send(f, Timeout::no_wait()), Status::ok);
  CanFrame g;
  EXPECT_EQ(a.bus->receive(g, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(b.bus->receive(g, Timeout::no_wait()), Status::ok);
}

TEST(BusFactory, SocketCanOnAKernelWithoutCanOrWithoutTheInterfaceSaysWhatToDo) {
  OpenResult r = open_bus("socketcan:vcan0");
  if (!kernel_has_can()) {
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status, Status::not_supported);
    EXPECT_NE(r.error.find("this kernel has no CAN"), std::string::npos) << r.error;
    EXPECT_NE(r.error.find("loopback:NAME"), std::string::npos) << r.error;
  } else if (!interface_exists("vcan0")) {
    ASSERT_FALSE(r);
    EXPECT_EQ(r.status, Status::no_device);
    EXPECT_NE(r.error.find("ip link add dev vcan0 type vcan"), std::string::npos) << r.error;
  } else {
    EXPECT_TRUE(r) << r.error;
  }
  // A name that exists nowhere gets the "no interface" message wherever the kernel has CAN.
  OpenResult missing = open_bus("socketcan:vcan97");
  ASSERT_FALSE(missing);
  if (kernel_has_can()) {
    EXPECT_NE(missing.error.find("no interface vcan97"), std::string::npos) << missing.error;
  }
}

TEST(BusFactory, ProbesAnswerWithoutSideEffects) {
  EXPECT_TRUE(interface_exists("lo"));
  EXPECT_FALSE(interface_exists("no-such-if0"));
  EXPECT_FALSE(interface_exists(""));
}

// Open file descriptors of this process.
std::size_t open_fds() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

// kernel_has_can() against the kernel's own word: once a CAN socket was asked for, the CAN_RAW
// protocol is listed in /proc/net/protocols exactly when the kernel has CAN (socket() loads
// the module where it can); the answer is the same every time and leaves no descriptor open.
TEST(BusFactory, KernelHasCanAgreesWithTheKernelsProtocolList) {
  const std::size_t fds = open_fds();
  const bool has = kernel_has_can();
  EXPECT_EQ(kernel_has_can(), has);
  EXPECT_EQ(open_fds(), fds);
  std::ifstream in("/proc/net/protocols");
  ASSERT_TRUE(in) << "no /proc/net/protocols";
  bool listed = false;
  for (std::string line; std::getline(in, line);) listed |= line.rfind("CAN_RAW ", 0) == 0;
  EXPECT_EQ(has, listed) << "kernel_has_can() = " << has << ", /proc/net/protocols lists CAN_RAW: " << listed;
}

TEST(Realtime, NothingRequestedIsOkAndOutOfRangePriorityIsExplained) {
  EXPECT_TRUE(setup_realtime(RtConfig{}).all_ok());
  RtConfig c;
  c.fifo_priority = 500;
  const RtReport r = setup_realtime(c);
  EXPECT_FALSE(r.fifo.ok);
  EXPECT_NE(r.fifo.message.find("out of range"), std::string::npos) << r.fifo.message;
  EXPECT_NE(r.summary().find("SCHED_FIFO"), std::string::npos);
}

TEST(Realtime, CpuListsParseRangesAndRejectNonsense) {
  RtConfig c;
  std::string e;
  ASSERT_TRUE(parse_cpu_list("0,2-3", c, e)) << e;
  EXPECT_EQ(c.cpu_count, 3u);
  EXPECT_EQ(c.cpus[2], 3);
  EXPECT_FALSE(parse_cpu_list("3-1", c, e));
  EXPECT_FALSE(parse_cpu_list("x", c, e));
  EXPECT_FALSE(parse_cpu_list("", c, e));
}

}  // namespace
}  // namespace dservo::hal
