#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "dservo/hal/inproc_bus.h"

namespace dservo::hal {
namespace {

std::unique_ptr<CanBus> open(const std::string& name, CanBusOptions o = {}) {
  OpenResult r = open_inproc(name, o);
  EXPECT_TRUE(r) << r.error;
  return std::move(r.bus);
}

CanFrame frame(std::uint32_t id, std::uint8_t b0 = 0) {
  CanFrame f;
  f.id = id;
  f.len = 1;
  f.data[0] = b0;
  return f;
}

TEST(InprocBus, DeliversToEveryOtherNodeInSendOrderButNotToTheSender) {
  auto a = open("order");
  auto b = open("order");
  auto c = open("order");
  ASSERT_EQ(a->send(frame(0x10, 1), Timeout::no_wait()), Status::ok);
  ASSERT_EQ(c->send(frame(0x05, 2), Timeout::no_wait()), Status::ok);
  ASSERT_EQ(a->send(frame(0x20, 3), Timeout::no_wait()), Status::ok);
  CanFrame f;
  for (int expect : {1, 2, 3}) {
    ASSERT_EQ(b->receive(f, Timeout::no_wait()), Status::ok);
    EXPECT_EQ(f.data[0], expect);
    EXPECT_NE(f.timestamp_ns, 0u);
  }
  ASSERT_EQ(a->receive(f, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(f.data[0], 2) << "a sees only c's frame";
  EXPECT_EQ(a->receive(f, Timeout::no_wait()), Status::timeout);
  ASSERT_EQ(c->receive(f, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(f.data[0], 1);
}

TEST(InprocBus, ReceiveOwnDeliversTheSendersFramesBackInOrder) {
  CanBusOptions own;
  own.receive_own = true;
  auto a = open("own", own);
  auto b = open("own");
  a->send(frame(1, 7), Timeout::no_wait());
  b->send(frame(2, 8), Timeout::no_wait());
  CanFrame f;
  ASSERT_EQ(a->receive(f, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(f.data[0], 7);
  ASSERT_EQ(a->receive(f, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(f.data[0], 8);
}

TEST(InprocBus, FiltersApplyAtTheReceiverOnly) {
  auto a = open("filters");
  auto b = open("filters");
  auto c = open("filters");
  CanFilterTable t;
  ASSERT_EQ(t.add(CanFilter{0x100, 0x700, 0}), Status::ok);
  ASSERT_EQ(b->set_filters(t), Status::ok);
  for (std::uint32_t id : {0x0ffu, 0x100u, 0x1ffu, 0x200u}) a->send(frame(id), Timeout::no_wait());
  CanFrame f;
  std::vector<std::uint32_t> got;
  while (b->receive(f, Timeout::no_wait()) == Status::ok) got.push_back(f.id);
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0x100, 0x1ff}));
  int c_count = 0;
  while (c->receive(f, Timeout::no_wait()) == Status::ok) ++c_count;
  EXPECT_EQ(c_count, 4) << "c has no filters";
}

TEST(InprocBus, ReceiveTimesOutWhenNothingArrives) {
  auto a = open("timeouts");
  CanFrame f;
  EXPECT_EQ(a->receive(f, Timeout::no_wait()), Status::timeout);
  EXPECT_EQ(a->receive(f, Timeout::from_ms(5)), Status::timeout);
}

TEST(InprocBus, BlockingReceiveWakesWhenAnotherThreadSends) {
  auto a = open("blocking");
  auto b = open("blocking");
  std::thread sender([&] { a->send(frame(0x42, 9), Timeout::no_wait()); });
  CanFrame f;
  EXPECT_EQ(b->receive(f, Timeout::forever()), Status::ok);
  EXPECT_EQ(f.id, 0x42u);
  sender.join();
}

TEST(InprocBus, FdFramesNeedFdOnBothEnds) {
  CanBusOptions fd;
  fd.fd = true;
  auto a = open("fd", fd);
  auto classic = open("fd");
  auto b = open("fd", fd);
  CanFrame f;
  f.id = 0x7;
  f.flags = kCanFlagFdf | kCanFlagBrs;
  f.len = 64;
  f.data[63] = 0xaa;
  EXPECT_EQ(classic->send(f, Timeout::no_wait()), Status::not_supported);
  EXPECT_EQ(classic->counters().tx_rejected, 1u);
  ASSERT_EQ(a->send(f, Timeout::no_wait()), Status::ok);
  CanFrame g;
  ASSERT_EQ(b->receive(g, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(g.len, 64);
  EXPECT_EQ(g.data[63], 0xaa);
  EXPECT_EQ(g.flags, kCanFlagFdf | kCanFlagBrs);
  EXPECT_EQ(classic->receive(g, Timeout::no_wait()), Status::timeout)
      << "a classic node does not see FD frames";
}

TEST(InprocBus, FullReceiveQueueDropsAndCounts) {
  CanBusOptions small;
  small.rx_queue_frames = 4;
  auto a = open("overflow");
  auto b = open("overflow", small);
  for (std::uint8_t i = 0; i < 10; ++i) a->send(frame(1, i), Timeout::no_wait());
  EXPECT_EQ(b->counters().rx_dropped, 6u);
  CanFrame f;
  ASSERT_EQ(b->receive(f, Timeout::no_wait()), Status::ok);
  EXPECT_EQ(f.data[0], 0) << "the oldest frames are kept, the newest dropped";
}

TEST(InprocBus, InvalidFramesAreRejectedAndCounted) {
  auto a = open("invalid");
  auto b = open("invalid");
  EXPECT_EQ(a->send(frame(0x800), Timeout::no_wait()), Status::invalid_frame);
  EXPECT_EQ(a->counters().tx_rejected, 1u);
  CanFrame f;
  EXPECT_EQ(b->receive(f, Timeout::no_wait()), Status::timeout);
}

TEST(InprocBus, ConcurrentSendersProduceOneOrderSeenIdenticallyByAllReceivers) {
  CanBusOptions deep;
  deep.rx_queue_frames = 4096;
  auto r1 = open("global", deep);
  auto r2 = open("global", deep);
  auto s1 = open("global");
  auto s2 = open("global");
  auto burst = [](CanBus* bus, std::uint32_t id) {
    for (int i = 0; i < 1000; ++i)
      bus->send(frame(id, static_cast<std::uint8_t>(i)), Timeout::no_wait());
  };
  std::thread t1(burst, s1.get(), 1), t2(burst, s2.get(), 2);
  t1.join();
  t2.join();
  CanFrame f, g;
  int n = 0;
  while (r1->receive(f, Timeout::no_wait()) == Status::ok) {
    ASSERT_EQ(r2->receive(g, Timeout::no_wait()), Status::ok);
    ASSERT_EQ(f.id, g.id);
    ASSERT_EQ(f.data[0], g.data[0]);
    ++n;
  }
  EXPECT_EQ(n, 2000);
}

}  // namespace
}  // namespace dservo::hal
