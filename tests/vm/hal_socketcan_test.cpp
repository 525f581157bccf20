// The socketcan backend on a real kernel CAN stack (run inside the vcan guest, see
// vcan-vm.sh: vcan0 has the CAN FD MTU 72, vcan1 the classic MTU 16). Cross-checked against
// can-utils: candump must see what the backend sends, the backend must receive cansend's.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "dservo/hal/bus_factory.h"
#include "dservo/hal/socketcan.h"

namespace dservo::hal {
namespace {

constexpr Timeout kWait = Timeout::from_ms(2000);  // bounds a failure only

std::unique_ptr<CanBus> open(const std::string& spec) {
  OpenResult r = open_bus(spec);
  EXPECT_TRUE(r) << r.error;
  return std::move(r.bus);
}

CanFrame frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes,
               std::uint8_t flags = 0) {
  CanFrame f;
  f.id = id;
  f.flags = flags;
  for (std::uint8_t b : bytes) f.data[f.len++] = b;
  return f;
}

TEST(SocketCanProbe, KernelHasCanAndVcan0Exists) {
  EXPECT_TRUE(kernel_has_can());
  EXPECT_TRUE(interface_exists("vcan0"));
  EXPECT_FALSE(interface_exists("vcan9"));
}

TEST(SocketCanBus, TwoSocketsExchangeFramesBothWaysInOrder) {
  auto a = open("socketcan:vcan0");
  auto b = open("socketcan:vcan0");
  for (std::uint8_t i = 0; i < 20; ++i)
    ASSERT_EQ(a->send(frame(0x123, {i, 0xbe}), kWait), Status::ok);
  ASSERT_EQ(b->send(frame(0x1abcdef0, {0x42}, kCanFlagIde), kWait), Status::ok);
  ASSERT_EQ(b->send(frame(0x321, {}, kCanFlagRtr), kWait), Status::ok);
  CanFrame f;
  for (std::uint8_t i = 0; i < 20; ++i) {
    ASSERT_EQ(b->receive(f, kWait), Status::ok);
    EXPECT_EQ(f.id, 0x123u);
    EXPECT_EQ(f.len, 2);
    EXPECT_EQ(f.data[0], i);
    EXPECT_NE(f.timestamp_ns, 0u);
  }
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x1abcdef0u);
  EXPECT_EQ(f.flags, kCanFlagIde);
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x321u);
  EXPECT_EQ(f.flags, kCanFlagRtr);
  EXPECT_EQ(a->receive(f, Timeout::no_wait()), Status::timeout) << "no own frames by default";
}

TEST(SocketCanBus, ReceiveOwnDeliversTheSendersFrames) {
  auto a = open("socketcan:vcan0?own=1");
  ASSERT_EQ(a->send(frame(0x55, {1}), kWait), Status::ok);
  CanFrame f;
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x55u);
}

TEST(SocketCanBus, ReceiveTimesOutWhenTheBusIsQuiet) {
  auto a = open("socketcan:vcan0");
  CanFrame f;
  EXPECT_EQ(a->receive(f, Timeout::no_wait()), Status::timeout);
  EXPECT_EQ(a->receive(f, Timeout::from_ms(20)), Status::timeout);
}

TEST(SocketCanBus, KernelFiltersPassOnlyMatchingIds) {
  auto tx = open("socketcan:vcan0");
  auto rx = open("socketcan:vcan0");
  CanFilterTable t;
  ASSERT_EQ(t.add(CanFilter{0x100, 0x7f0, 0}), Status::ok);
  ASSERT_EQ(t.add(CanFilter{0x18ff0000, 0x1fff0000, kCanFilterIde}), Status::ok);
  ASSERT_EQ(rx->set_filters(t), Status::ok);
  tx->send(frame(0x0ff, {1}), kWait);
  tx->send(frame(0x10a, {2}), kWait);
  tx->send(frame(0x10a, {3}, kCanFlagIde), kWait);  // extended id 0x10a: format differs
  tx->send(frame(0x18ff1234, {4}, kCanFlagIde), kWait);
  tx->send(frame(0x200, {5}), kWait);
  CanFrame f;
  ASSERT_EQ(rx->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.data[0], 2);
  ASSERT_EQ(rx->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.data[0], 4);
  EXPECT_EQ(rx->receive(f, Timeout::from_ms(50)), Status::timeout);
  t.clear();
  ASSERT_EQ(rx->set_filters(t), Status::ok);  // empty table: everything again
  tx->send(frame(0x200, {6}), kWait);
  ASSERT_EQ(rx->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.data[0], 6);
}

TEST(SocketCanFd, SixtyFourByteFramesWithBitRateSwitchOnVcan0) {
  auto a = open("socketcan:vcan0?fd=1");
  auto b = open("socketcan:vcan0?fd=1");
  auto classic = open("socketcan:vcan0");
  CanFrame f;
  f.id = 0x1f0;
  f.flags = kCanFlagFdf | kCanFlagBrs;
  f.len = 64;
  for (std::uint8_t i = 0; i < 64; ++i) f.data[i] = i;
  ASSERT_EQ(a->send(f, kWait), Status::ok);
  CanFrame g;
  ASSERT_EQ(b->receive(g, kWait), Status::ok);
  EXPECT_EQ(g.flags, kCanFlagFdf | kCanFlagBrs);
  EXPECT_EQ(g.len, 64);
  EXPECT_EQ(g.data[63], 63);
  EXPECT_EQ(classic->receive(g, Timeout::from_ms(50)), Status::timeout)
      << "a socket without CAN_RAW_FD_FRAMES does not get FD frames";
  EXPECT_EQ(classic->send(f, kWait), Status::not_supported);
}

TEST(SocketCanErrors, FdOnAClassicInterfaceIsRefusedWithTheFix) {
  OpenResult r = open_bus("socketcan:vcan1?fd=1");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.status, Status::not_supported);
  EXPECT_NE(r.error.find("has no CAN FD (MTU 16)"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("mtu 72"), std::string::npos) << r.error;
}

TEST(SocketCanErrors, MissingInterfaceSaysHowToCreateIt) {
  OpenResult r = open_bus("socketcan:vcan9");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.status, Status::no_device);
  EXPECT_NE(r.error.find("sudo ip link add dev vcan9 type vcan && sudo ip link set up vcan9"),
            std::string::npos)
      << r.error;
}

TEST(SocketCanErrors, NonCanInterfaceAndInvalidFramesAreRefused) {
  OpenResult r = open_bus("socketcan:lo");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error.find("not a CAN interface"), std::string::npos) << r.error;
  auto a = open("socketcan:vcan0");
  EXPECT_EQ(a->send(frame(0x800, {1}), kWait), Status::invalid_frame);
  EXPECT_EQ(a->counters().tx_rejected, 1u);
  EXPECT_EQ(a->state(), CanBusState::error_active);
}

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[256];
  while (std::fgets(buf, sizeof(buf), p) != nullptr) out += buf;
  pclose(p);
  return out;
}

TEST(SocketCanCanUtils, CandumpSeesWhatTheBackendSent) {
  // candump runs in the background and exits after 3 frames; frames keep coming until it has
  // them, so its start-up time does not matter. (FD flags nibble 5 = CANFD_FDF | CANFD_BRS.)
  std::FILE* dump = popen("timeout 10 candump -n 3 -L vcan0", "r");
  ASSERT_NE(dump, nullptr);
  auto a = open("socketcan:vcan0?fd=1");
  std::string out;
  std::atomic<bool> done{false};
  std::thread reader([&] {
    char buf[256];
    while (std::fgets(buf, sizeof(buf), dump) != nullptr) out += buf;
    done = true;
  });
  CanFrame fd;
  fd.id = 0x2aa;
  fd.flags = kCanFlagFdf | kCanFlagBrs;
  fd.len = 12;
  for (std::uint8_t i = 0; i < 12; ++i) fd.data[i] = static_cast<std::uint8_t>(0xa0 + i);
  for (int i = 0; i < 200 && !done; ++i) {
    a->send(frame(0x123, {0xde, 0xad, 0xbe, 0xef}), kWait);
    a->send(frame(0x1bcdef01, {0x01}, kCanFlagIde), kWait);
    a->send(fd, kWait);
    usleep(20000);
  }
  reader.join();
  pclose(dump);
  EXPECT_NE(out.find("vcan0 123#DEADBEEF"), std::string::npos) << out;
  EXPECT_NE(out.find("vcan0 1BCDEF01#01"), std::string::npos) << out;
  EXPECT_NE(out.find("vcan0 2AA##5A0A1A2A3A4A5A6A7A8A9AAAB"), std::string::npos) << out;
}

TEST(SocketCanCanUtils, BackendReceivesWhatCansendSent) {
  auto a = open("socketcan:vcan0?fd=1");
  ASSERT_EQ(std::system("cansend vcan0 1AB#C0FFEE && cansend vcan0 12345678#01 && "
                        "cansend vcan0 7FF#R && cansend vcan0 321##1112233445566778899"),
            0);
  CanFrame f;
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x1abu);
  EXPECT_EQ(f.len, 3);
  EXPECT_EQ(f.data[2], 0xee);
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x12345678u);
  EXPECT_EQ(f.flags, kCanFlagIde);
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x7ffu);
  EXPECT_EQ(f.flags, kCanFlagRtr);
  ASSERT_EQ(a->receive(f, kWait), Status::ok);
  EXPECT_EQ(f.id, 0x321u);
  EXPECT_EQ(f.flags, kCanFlagFdf | kCanFlagBrs);
  EXPECT_EQ(f.len, 12) << "9 data bytes travel in the 12-byte FD length";
  EXPECT_EQ(f.data[8], 0x99);
  (void)run;
}

}  // namespace
}  // namespace dservo::hal
