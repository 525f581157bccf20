// The loopback broker and its nodes in one process (the broker on a thread): real sockets,
// semantics checked by content and order, never by elapsed time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <thread>
#include <vector>

#include "dservo/hal/bus_factory.h"
#include "dservo/hal/loopback.h"

namespace dservo::hal {
namespace {

std::string unique_name(const char* what) {
  return std::string("t") + std::to_string(getpid()) + "-" + what;
}

class Broker {
 public:
  explicit Broker(BrokerConfig config) {
    std::string error;
    broker_ = LoopbackBroker::create(config, error);
    EXPECT_TRUE(broker_) << error;
    if (broker_) thread_ = std::thread([this] { broker_->run(); });
  }
  ~Broker() {
    if (broker_) {
      broker_->stop();
      thread_.join();
    }
  }
  LoopbackBroker& operator*() { return *broker_; }

 private:
  std::unique_ptr<LoopbackBroker> broker_;
  std::thread thread_;
};

BrokerConfig config_for(const std::string& name) {
  BrokerConfig c;
  c.name = name;
  return c;
}

std::unique_ptr<CanBus> node(const std::string& spec) {
  OpenResult r = open_bus(spec);
  EXPECT_TRUE(r) << r.error;
  return std::move(r.bus);
}

CanFrame frame(std::uint32_t id, std::uint8_t seq) {
  CanFrame f;
  f.id = id;
  f.len = 2;
  f.data[0] = seq;
  f.data[1] = 0x5a;
  return f;
}

constexpr Timeout kGenerous = Timeout::from_ms(5000);  // only bounds a failure, never asserted

TEST(LoopbackBus, EveryNodeSeesTheSameGlobalOrderAndSendersDoNotHearThemselves) {
  const std::string name = unique_name("order");
  Broker broker(config_for(name));
  auto a = node("loopback:" + name);
  auto b = node("loopback:" + name);
  auto c = node("loopback:" + name);
  for (std::uint8_t i = 0; i < 50; ++i) {
    ASSERT_EQ((i % 2 ? a : b)->send(frame(i % 2 ? 0x10 : 0x20, i), kGenerous), Status::ok);
  }
  CanFrame f;
  for (std::uint8_t i = 0; i < 50; ++i) {
    ASSERT_EQ(c->receive(f, kGenerous), Status::ok);
    EXPECT_EQ(f.data[0], i);
    EXPECT_NE(f.timestamp_ns, 0u);
  }
  int a_got = 0;
  while (a->receive(f, Timeout::from_ms(50)) == Status::ok) {
    EXPECT_EQ(f.id, 0x20u) << "a hears only b";
    ++a_got;
  }
  EXPECT_EQ(a_got, 25);
}

TEST(LoopbackBus, OwnFramesComeBackOnlyWhenAskedFor) {
  const std::string name = unique_name("own");
  Broker broker(config_for(name));
  auto a = node("loopback:" + name + "?own=1");
  auto b = node("loopback:" + name);
  ASSERT_EQ(a->send(frame(1, 1), kGenerous), Status::ok);
  ASSERT_EQ(b->send(frame(2, 2), kGenerous), Status::ok);
  CanFrame f;
  ASSERT_EQ(a->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.data[0], 1);
  ASSERT_EQ(a->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.data[0], 2);
  ASSERT_EQ(b->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.data[0], 1);
  EXPECT_EQ(b->receive(f, Timeout::from_ms(50)), Status::timeout);
}

TEST(LoopbackBus, FiltersApplyAtTheReceiver) {
  const std::string name = unique_name("filt");
  Broker broker(config_for(name));
  auto a = node("loopback:" + name);
  auto b = node("loopback:" + name);
  CanFilterTable t;
  ASSERT_EQ(t.add(CanFilter{0x80, 0x7ff, 0}), Status::ok);
  ASSERT_EQ(b->set_filters(t), Status::ok);
  for (std::uint32_t id : {0x81u, 0x80u, 0x7ffu, 0x80u}) a->send(frame(id, 0), kGenerous);
  CanFrame f;
  ASSERT_EQ(b->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 0x80u);
  ASSERT_EQ(b->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 0x80u);
  EXPECT_EQ(b->receive(f, Timeout::from_ms(50)), Status::timeout);
}

TEST(LoopbackBus, FdFramesTravelBetweenFdNodesOnly) {
  const std::string name = unique_name("fd");
  Broker broker(config_for(name));
  auto a = node("loopback:" + name + "?fd=1");
  auto b = node("loopback:" + name + "?fd=1");
  auto classic = node("loopback:" + name);
  CanFrame f;
  f.id = 0x123;
  f.flags = kCanFlagFdf | kCanFlagBrs;
  f.len = 48;
  f.data[47] = 0xee;
  ASSERT_EQ(a->send(f, kGenerous), Status::ok);
  ASSERT_EQ(a->send(frame(0x124, 3), kGenerous), Status::ok);
  CanFrame g;
  ASSERT_EQ(b->receive(g, kGenerous), Status::ok);
  EXPECT_EQ(g.len, 48);
  EXPECT_EQ(g.data[47], 0xee);
  ASSERT_EQ(classic->receive(g, kGenerous), Status::ok);
  EXPECT_EQ(g.id, 0x124u) << "the FD frame was not delivered to the classic node";
  EXPECT_EQ(classic->send(f, kGenerous), Status::not_supported);
}

TEST(LoopbackBus, TimingModelSerialisesWaitingFramesByPriority) {
  const std::string name = unique_name("arb");
  BrokerConfig c = config_for(name);
  c.model.timing.enabled = true;
  c.model.timing.nominal_bitrate = 1000;  // 135 ms per frame: the later sends surely wait
  Broker broker(c);
  // Four senders (one node's own frames keep their order: BusModelTiming tests).
  std::unique_ptr<CanBus> tx[4] = {node("loopback:" + name), node("loopback:" + name),
                                   node("loopback:" + name), node("loopback:" + name)};
  auto b = node("loopback:" + name);
  int i = 0;
  for (std::uint32_t id : {0x700u, 0x300u, 0x100u, 0x200u})
    ASSERT_EQ(tx[i++]->send(frame(id, 0), kGenerous), Status::ok);
  std::vector<std::uint32_t> got;
  CanFrame f;
  while (got.size() < 4 && b->receive(f, kGenerous) == Status::ok) got.push_back(f.id);
  // 0x700 either took the idle bus before the others reached the broker, or all four waited
  // together; either way the waiting ones leave lowest id first (strict order on virtual time:
  // BusModelTiming tests).
  const std::vector<std::uint32_t> alone{0x700, 0x100, 0x200, 0x300};
  const std::vector<std::uint32_t> together{0x100, 0x200, 0x300, 0x700};
  EXPECT_TRUE(got == alone || got == together)
      << got.size() << " frames, first " << (got.empty() ? 0 : got[0]);
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name, s, kGenerous), Status::ok);
  EXPECT_EQ(s.bits_on_bus, 4u * worst_case_frame_bits(frame(0x100, 0)).arbitration_bits);
}

TEST(LoopbackBus, InjectedFaultsAreCountedByTheBroker) {
  const std::string name = unique_name("faults");
  BrokerConfig c = config_for(name);
  c.model.seed = 3;
  c.model.rules[0] = FaultRule{FaultKind::drop, 0x100, 0x7ff, 0.2, 0};
  c.model.rules[1] = FaultRule{FaultKind::duplicate, 0x101, 0x7ff, 0.2, 0};
  c.model.rules[2] = FaultRule{FaultKind::corrupt, 0x102, 0x7ff, 0.2, 0};
  c.model.rules[3] = FaultRule{FaultKind::delay, 0x103, 0x7ff, 0.2, 1000};
  c.model.rule_count = 4;
  Broker broker(c);
  auto a = node("loopback:" + name);
  auto b = node("loopback:" + name + "?rxq=4096");
  const int per_id = 200;
  for (int i = 0; i < per_id; ++i) {
    for (std::uint32_t id = 0x100; id < 0x104; ++id) {
      ASSERT_EQ(a->send(frame(id, static_cast<std::uint8_t>(i)), kGenerous), Status::ok);
    }
  }
  // Count what arrives until the broker has handed over everything it put on the bus.
  int counts[4] = {0, 0, 0, 0};
  BusStats s;
  CanFrame f;
  for (;;) {
    ASSERT_EQ(query_loopback_stats(name, s, kGenerous), Status::ok);
    if (s.frames_in == 4u * per_id && s.deliveries == s.frames_on_bus &&
        counts[0] + counts[1] + counts[2] + counts[3] == static_cast<int>(s.deliveries)) {
      break;
    }
    if (b->receive(f, Timeout::from_ms(100)) != Status::ok) continue;
    ++counts[f.id - 0x100];
  }
  EXPECT_EQ(s.injected[0] + static_cast<std::uint64_t>(counts[0]),
            static_cast<std::uint64_t>(per_id));
  EXPECT_EQ(static_cast<std::uint64_t>(counts[1]), per_id + s.injected[2]);
  EXPECT_EQ(counts[2], per_id);
  EXPECT_EQ(counts[3], per_id);
  EXPECT_GT(s.injected[0], 0u);
  EXPECT_GT(s.injected[1], 0u);
  EXPECT_GT(s.injected[2], 0u);
  EXPECT_GT(s.injected[3], 0u);
  EXPECT_EQ(s.receiver_overflow, 0u);
}

TEST(LoopbackBus, MissingBrokerGivesAnErrorThatSaysHowToStartIt) {
  OpenResult r = open_bus("loopback:" + unique_name("nobody"));
  EXPECT_FALSE(r);
  EXPECT_EQ(r.status, Status::no_device);
  EXPECT_NE(r.error.find("dservo-canbus"), std::string::npos) << r.error;
}

TEST(LoopbackBus, ASecondBrokerForTheSameNameIsRefused) {
  const std::string name = unique_name("dup");
  Broker broker(config_for(name));
  std::string error;
  EXPECT_FALSE(LoopbackBroker::create(config_for(name), error));
  EXPECT_NE(error.find("already served"), std::string::npos) << error;
}

TEST(LoopbackBus, NodesSeeDisconnectedWhenTheBrokerStops) {
  const std::string name = unique_name("gone");
  auto broker = std::make_unique<Broker>(config_for(name));
  auto a = node("loopback:" + name);
  broker.reset();
  CanFrame f;
  EXPECT_EQ(a->receive(f, kGenerous), Status::disconnected);
  EXPECT_EQ(a->state(), CanBusState::stopped);
}

}  // namespace
}  // namespace dservo::hal
