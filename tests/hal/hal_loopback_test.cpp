// The loopback broker and its nodes in one process (the broker on a thread): real sockets,
// semantics checked by content and order, never by elapsed time.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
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
  // The first frame is whichever the broker had when the bus was idle: 0x700 alone, or the
  // lowest of the ones that had reached it together (0x100 when all four had, 0x300 when only
  // 0x700 and 0x300 had: seen on a loaded machine). The other three surely wait out its 135 ms
  // on the bus, and they leave lowest id first (strict order on virtual time: BusModelTiming
  // tests).
  ASSERT_EQ(got.size(), 4u);
  std::vector<std::uint32_t> rest(got.begin() + 1, got.end());
  std::vector<std::uint32_t> sorted = rest;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(rest, sorted) << "first " << got[0] << ": the waiting frames did not leave lowest id first";
  EXPECT_TRUE(got[0] == 0x700 || got[0] == 0x300 || got[0] == 0x100) << got[0];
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

BrokerConfig virtual_config(const std::string& name, std::uint32_t bitrate) {
  BrokerConfig c = config_for(name);
  c.model.timing.enabled = true;
  c.model.timing.nominal_bitrate = bitrate;
  c.virtual_time.enabled = true;
  c.virtual_time.sync_period_ns = 1'000'000;
  return c;
}

// At 10 bit/s a 2-byte frame takes 7.5 s on the wall-clock model: four of them, 30 s. On
// virtual time they arrive at once (well inside the failure bound), in arbitration order,
// stamped with their virtual ends of transmission.
TEST(LoopbackBus, VirtualTimeHandsFramesOverWithoutWaitingForTheirBitTimes) {
  const std::string name = unique_name("vslow");
  Broker broker(virtual_config(name, 10));
  auto go = node("loopback:" + name);
  std::unique_ptr<CanBus> tx[4] = {node("loopback:" + name), node("loopback:" + name),
                                   node("loopback:" + name), node("loopback:" + name)};
  auto b = node("loopback:" + name);
  CanFrame f;
  // Lockstep style: everyone reacts to a frame, so the bus knows when all reactions are in.
  ASSERT_EQ(go->send(frame(0x050, 0), kGenerous), Status::ok);
  EXPECT_EQ(go->receive(f, Timeout::from_ms(1)), Status::timeout);  // reports: nothing more
  int i = 0;
  for (std::uint32_t id : {0x700u, 0x300u, 0x100u, 0x200u}) {
    ASSERT_EQ(tx[i]->receive(f, kGenerous), Status::ok);
    EXPECT_EQ(f.id, 0x050u);
    ASSERT_EQ(tx[i]->send(frame(id, 0), kGenerous), Status::ok);
    (void)tx[i]->receive(f, Timeout::from_ms(1));  // blocks: the frame goes, with the report
    ++i;
  }
  ASSERT_EQ(b->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 0x050u);
  EXPECT_EQ(f.timestamp_ns, 7'500'000'000u);
  std::vector<std::uint32_t> got;
  std::vector<TimeNs> stamps;
  while (got.size() < 4 && b->receive(f, kGenerous) == Status::ok) {
    got.push_back(f.id);
    stamps.push_back(f.timestamp_ns);
  }
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0x100, 0x200, 0x300, 0x700}));
  for (std::size_t k = 0; k < stamps.size(); ++k) {
    EXPECT_EQ(stamps[k], (k + 2) * 7'500'000'000u) << k;
  }
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name, s, kGenerous), Status::ok);
  EXPECT_EQ(s.settle_timeouts, 0u);
  EXPECT_EQ(s.bits_on_bus, 5u * 75u);
  EXPECT_GE(s.elapsed_ns, 37'500'000'000u) << "virtual";
}

// The lockstep exchange: a SYNC producer and three joints, the first joint slow to answer. On
// the wall clock the answers arrive in the order the joints happen to finish; on virtual time
// the bus waits for all three and arbitrates: always 0x201, 0x202, 0x203, at the same virtual
// instants (SYNC wave at k ms: SYNC 55 us, three 135-us TPDO1s, then the answers).
TEST(LoopbackBus, VirtualTimeOrdersLockstepAnswersByArbitrationWhateverTheSchedule) {
  const std::string name = unique_name("vlock");
  Broker broker(virtual_config(name, 1'000'000));
  auto holder = node("loopback:" + name);
  constexpr int kCycles = 20;
  std::vector<std::thread> joints;
  for (std::uint32_t j = 1; j <= 3; ++j) {
    auto bus = node("loopback:" + name);
    CanFilterTable t;
    ASSERT_EQ(t.add(CanFilter{0x080, 0x7ff, 0}), Status::ok);
    ASSERT_EQ(t.add(CanFilter{0x180 + j, 0x7ff, 0}), Status::ok);
    ASSERT_EQ(bus->set_filters(t), Status::ok);
    joints.emplace_back([j, b = std::shared_ptr<CanBus>(std::move(bus))] {
      for (int k = 0; k < kCycles; ++k) {
        CanFrame f;
        if (b->receive(f, kGenerous) != Status::ok || f.id != 0x080) return;
        if (b->receive(f, kGenerous) != Status::ok || f.id != 0x180 + j) return;
        if (j == 1) std::this_thread::sleep_for(std::chrono::milliseconds(20));
        CanFrame r;
        r.id = 0x200 + j;
        r.len = 8;
        r.data[0] = static_cast<std::uint8_t>(k);
        if (b->send(r, kGenerous) != Status::ok) return;
      }
      CanFrame f;
      (void)b->receive(f, Timeout::from_ms(100));  // reports the last answer
    });
  }
  for (int k = 0; k < kCycles; ++k) {
    CanFrame s;
    s.id = 0x080;
    ASSERT_EQ(holder->send(s, kGenerous), Status::ok);
    for (std::uint32_t j = 1; j <= 3; ++j) {
      CanFrame t;
      t.id = 0x180 + j;
      t.len = 8;
      ASSERT_EQ(holder->send(t, kGenerous), Status::ok);
    }
    for (std::uint32_t j = 1; j <= 3; ++j) {
      CanFrame r;
      ASSERT_EQ(holder->receive(r, kGenerous), Status::ok);
      EXPECT_EQ(r.id, 0x200 + j) << "cycle " << k;
      EXPECT_EQ(r.data[0], k);
      EXPECT_EQ(r.timestamp_ns, static_cast<TimeNs>(k) * 1'000'000u + 460'000u + j * 135'000u)
          << "cycle " << k;
    }
  }
  for (std::thread& t : joints) t.join();
  BusStats st;
  ASSERT_EQ(query_loopback_stats(name, st, kGenerous), Status::ok);
  EXPECT_EQ(st.cycles, static_cast<std::uint64_t>(kCycles));
  EXPECT_EQ(st.max_cycle_bits, 55u + 6u * 135u);
  EXPECT_EQ(st.cycle_overruns, 0u);
  EXPECT_EQ(st.settle_timeouts, 0u);
}

// A node's own frames come back on virtual time too: in bus order, once the other nodes have
// reacted to what they got (so a SYNC producer is not woken for its own frames while the
// joints work).
TEST(LoopbackBus, OwnFramesComeBackOnVirtualTimeOnceTheOthersHaveReacted) {
  const std::string name = unique_name("vown");
  Broker broker(virtual_config(name, 1'000'000));
  auto a = node("loopback:" + name + "?own=1");
  auto b = node("loopback:" + name);
  ASSERT_EQ(a->send(frame(1, 1), kGenerous), Status::ok);
  CanFrame f;
  EXPECT_EQ(a->receive(f, Timeout::from_ms(1)), Status::timeout) << "b has not reacted yet";
  ASSERT_EQ(b->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 1u);
  EXPECT_EQ(b->receive(f, Timeout::from_ms(1)), Status::timeout);  // reports: done
  ASSERT_EQ(a->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 1u);
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name, s, kGenerous), Status::ok);
  EXPECT_EQ(s.settle_timeouts, 0u);
}

// ...and if another node never reacts, they come back after the settle deadline.
TEST(LoopbackBus, OwnFramesComeBackOnVirtualTimeEvenIfAnotherNodeHangs) {
  const std::string name = unique_name("vhang");
  BrokerConfig c = virtual_config(name, 1'000'000);
  c.virtual_time.settle_timeout_ns = 100'000'000;
  Broker broker(c);
  auto a = node("loopback:" + name + "?own=1");
  auto hung = node("loopback:" + name);  // never reads
  ASSERT_EQ(a->send(frame(1, 1), kGenerous), Status::ok);
  CanFrame f;
  ASSERT_EQ(a->receive(f, kGenerous), Status::ok);
  EXPECT_EQ(f.id, 1u);
  BusStats s;
  ASSERT_EQ(query_loopback_stats(name, s, kGenerous), Status::ok);
  EXPECT_EQ(s.settle_timeouts, 1u);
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
