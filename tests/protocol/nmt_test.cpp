// NMT module control, the NMT slave state machine, boot-up, heartbeat producer and consumer,
// SYNC with counter (CiA 301).
#include <gtest/gtest.h>

#include "dservo/protocol/nmt.hpp"

namespace dp = dservo::protocol;
namespace nmt = dservo::protocol::nmt;
namespace csync = dservo::protocol::sync;  // "sync" alone is the POSIX function

TEST(Nmt, CommandsEncodeToCiA301BytesAndDecodeBack) {
  struct V {
    nmt::Command c;
    uint8_t cs;
  };
  const V vs[] = {{nmt::Command::kStart, 0x01},
                  {nmt::Command::kStop, 0x02},
                  {nmt::Command::kEnterPreOperational, 0x80},
                  {nmt::Command::kResetNode, 0x81},
                  {nmt::Command::kResetCommunication, 0x82}};
  for (const V& v : vs) {
    for (uint8_t node : {uint8_t{0}, uint8_t{1}, uint8_t{127}}) {
      dp::Frame f;
      ASSERT_TRUE(nmt::encode_nmt({v.c, node}, f));
      EXPECT_EQ(f.id, 0x000u);
      EXPECT_EQ(f.len, 2);
      EXPECT_EQ(f.data[0], v.cs);
      EXPECT_EQ(f.data[1], node);
      nmt::NmtRequest r;
      ASSERT_TRUE(nmt::decode_nmt(f, r));
      EXPECT_EQ(r.command, v.c);
      EXPECT_EQ(r.node_id, node);
    }
  }
}

TEST(Nmt, DecodeRejectsUnknownCommandsBadNodeIdsAndLengths) {
  dp::Frame f;
  f.id = 0;
  f.len = 2;
  f.data[0] = 0x03;
  nmt::NmtRequest r;
  EXPECT_FALSE(nmt::decode_nmt(f, r));
  f.data[0] = 0x01;
  f.data[1] = 128;
  EXPECT_FALSE(nmt::decode_nmt(f, r));
  f.data[1] = 1;
  f.len = 1;
  EXPECT_FALSE(nmt::decode_nmt(f, r));
  f.len = 2;
  f.id = 0x001;
  EXPECT_FALSE(nmt::decode_nmt(f, r));
  EXPECT_FALSE(nmt::encode_nmt({nmt::Command::kStart, 200}, f));
  EXPECT_TRUE(nmt::nmt_addresses(0, 5));
  EXPECT_TRUE(nmt::nmt_addresses(5, 5));
  EXPECT_FALSE(nmt::nmt_addresses(4, 5));
}

TEST(NmtStateMachine, BootsToPreOperationalWithBootUp) {
  nmt::NodeMachine m;
  EXPECT_EQ(m.state, nmt::NodeState::kInitialising);
  const auto e = nmt::node_boot(m);
  EXPECT_EQ(e.state, nmt::NodeState::kPreOperational);
  EXPECT_TRUE(e.send_boot_up);
}

TEST(NmtStateMachine, TransitionsFollowCiA301) {
  using C = nmt::Command;
  using S = nmt::NodeState;
  const S states[] = {S::kPreOperational, S::kOperational, S::kStopped};
  // From each state, each command: expected state, boot-up, application reset.
  struct Expect {
    C c;
    S to;
    bool boot_up;
    bool reset_app;
    bool reset_comm;
  };
  const Expect ex[] = {{C::kStart, S::kOperational, false, false, false},
                       {C::kStop, S::kStopped, false, false, false},
                       {C::kEnterPreOperational, S::kPreOperational, false, false, false},
                       {C::kResetNode, S::kPreOperational, true, true, true},
                       {C::kResetCommunication, S::kPreOperational, true, false, true}};
  for (S from : states) {
    for (const Expect& x : ex) {
      nmt::NodeMachine m;
      m.state = from;
      const auto e = nmt::node_apply(m, x.c);
      EXPECT_EQ(e.state, x.to);
      EXPECT_EQ(m.state, x.to);
      EXPECT_EQ(e.send_boot_up, x.boot_up);
      EXPECT_EQ(e.reset_application, x.reset_app);
      EXPECT_EQ(e.reset_communication, x.reset_comm);
    }
  }
}

TEST(NmtStateMachine, ServicesAllowedPerState) {
  using S = nmt::NodeState;
  EXPECT_TRUE(nmt::pdo_allowed(S::kOperational));
  EXPECT_FALSE(nmt::pdo_allowed(S::kPreOperational));
  EXPECT_FALSE(nmt::pdo_allowed(S::kStopped));
  EXPECT_TRUE(nmt::sdo_allowed(S::kPreOperational));
  EXPECT_FALSE(nmt::sdo_allowed(S::kStopped));
  EXPECT_FALSE(nmt::emcy_allowed(S::kStopped));
  EXPECT_TRUE(nmt::sync_allowed(S::kOperational));
}

TEST(Heartbeat, EncodesStateByteAndBootUp) {
  dp::Frame f;
  ASSERT_TRUE(nmt::encode_boot_up(3, f));
  EXPECT_EQ(f.id, 0x703u);
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(f.data[0], 0x00);
  const std::pair<nmt::NodeState, uint8_t> vs[] = {{nmt::NodeState::kStopped, 0x04},
                                                   {nmt::NodeState::kOperational, 0x05},
                                                   {nmt::NodeState::kPreOperational, 0x7F}};
  for (auto [s, b] : vs) {
    ASSERT_TRUE(nmt::encode_heartbeat(0x45, s, f));
    EXPECT_EQ(f.id, 0x745u);
    EXPECT_EQ(f.data[0], b);
    nmt::Heartbeat hb;
    ASSERT_TRUE(nmt::decode_heartbeat(f, hb));
    EXPECT_EQ(hb.node_id, 0x45);
    EXPECT_EQ(hb.state, s);
  }
  EXPECT_FALSE(nmt::encode_heartbeat(0, nmt::NodeState::kOperational, f));
  f.data[0] = 0x06;
  nmt::Heartbeat hb;
  EXPECT_FALSE(nmt::decode_heartbeat(f, hb));
  f.data[0] = 0x05;
  f.id = 0x185;
  EXPECT_FALSE(nmt::decode_heartbeat(f, hb));
}

TEST(Heartbeat, ProducerSendsEveryPeriodKeepingPhaseAcrossTimerWrap) {
  nmt::HeartbeatProducerConfig cfg{10};  // 10 ms
  nmt::HeartbeatProducerState st;
  uint32_t t = 0xFFFFFFFFu - 25'000u;  // wraps during the test
  int sent = 0;
  for (int ms = 0; ms < 100; ++ms, t += 1000u) {
    if (nmt::heartbeat_producer_due(cfg, st, t)) ++sent;
  }
  EXPECT_EQ(sent, 10);
  nmt::HeartbeatProducerState off;
  EXPECT_FALSE(nmt::heartbeat_producer_due({0}, off, 0));
}

TEST(Heartbeat, ConsumerArmsOnFirstHeartbeatAndTimesOutOnce) {
  const nmt::HeartbeatConsumerConfig cfg{0x41, 3000};  // 3 ms = 3 lockstep cycles
  nmt::HeartbeatConsumerState st;
  EXPECT_EQ(nmt::heartbeat_consumer_poll(cfg, st, 0).status, nmt::ConsumerStatus::kNotArmed);
  const nmt::Heartbeat hb{0x41, nmt::NodeState::kOperational};
  EXPECT_EQ(nmt::heartbeat_consumer_receive(cfg, st, hb, 1000).status, nmt::ConsumerStatus::kAlive);
  EXPECT_EQ(nmt::heartbeat_consumer_poll(cfg, st, 4000).status, nmt::ConsumerStatus::kAlive);
  const auto e = nmt::heartbeat_consumer_poll(cfg, st, 4001);
  EXPECT_EQ(e.status, nmt::ConsumerStatus::kTimedOut);
  EXPECT_TRUE(e.timeout_edge);
  const auto e2 = nmt::heartbeat_consumer_poll(cfg, st, 9000);
  EXPECT_EQ(e2.status, nmt::ConsumerStatus::kTimedOut);
  EXPECT_FALSE(e2.timeout_edge);
  EXPECT_EQ(st.timeouts, 1u);
  // A heartbeat of another node does not revive it.
  nmt::heartbeat_consumer_receive(cfg, st, {0x42, nmt::NodeState::kOperational}, 9500);
  EXPECT_EQ(nmt::heartbeat_consumer_poll(cfg, st, 9600).status, nmt::ConsumerStatus::kTimedOut);
  // Its own does, and a state change is reported.
  const auto e3 =
      nmt::heartbeat_consumer_receive(cfg, st, {0x41, nmt::NodeState::kPreOperational}, 10000);
  EXPECT_EQ(e3.status, nmt::ConsumerStatus::kAlive);
  EXPECT_TRUE(e3.state_changed);
}

TEST(Heartbeat, ConsumerTimeoutIsWrapSafe) {
  const nmt::HeartbeatConsumerConfig cfg{1, 2000};
  nmt::HeartbeatConsumerState st;
  nmt::heartbeat_consumer_receive(cfg, st, {1, nmt::NodeState::kOperational}, 0xFFFFFF00u);
  EXPECT_EQ(nmt::heartbeat_consumer_poll(cfg, st, 0x00000100u).status,
            nmt::ConsumerStatus::kAlive);  // 512 us later, across the wrap
  EXPECT_EQ(nmt::heartbeat_consumer_poll(cfg, st, 0x00000800u).status,
            nmt::ConsumerStatus::kTimedOut);
}

TEST(Heartbeat, ConsumerEntryOf0x1016PacksNodeAndMilliseconds) {
  EXPECT_EQ(nmt::consumer_entry(0x41, 50), 0x00410032u);
  const auto cfg = nmt::consumer_config_from_entry(0x00410032u);
  EXPECT_EQ(cfg.node_id, 0x41);
  EXPECT_EQ(cfg.timeout_us, 50'000u);
}

TEST(Sync, CounterFrameRoundTripsAndWrapsAtTheOverflowValue) {
  dp::Frame f;
  ASSERT_TRUE(csync::encode_sync({true, 17}, f));
  EXPECT_EQ(f.id, 0x080u);
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(f.data[0], 17);
  csync::Sync s;
  ASSERT_TRUE(csync::decode_sync(f, s));
  EXPECT_TRUE(s.has_counter);
  EXPECT_EQ(s.counter, 17);
  ASSERT_TRUE(csync::encode_sync({false, 0}, f));
  EXPECT_EQ(f.len, 0);
  ASSERT_TRUE(csync::decode_sync(f, s));
  EXPECT_FALSE(s.has_counter);
  EXPECT_FALSE(csync::encode_sync({true, 0}, f));
  EXPECT_FALSE(csync::encode_sync({true, 241}, f));
  f.len = 2;
  EXPECT_FALSE(csync::decode_sync(f, s));

  uint8_t c = 0;
  for (int i = 0; i < 240; ++i) c = csync::next_counter(c, 240);
  EXPECT_EQ(c, 240);
  EXPECT_EQ(csync::next_counter(c, 240), 1);
  EXPECT_EQ(csync::next_counter(2, 2), 1);
  EXPECT_EQ(csync::next_counter(1, 0), 2);  // overflow clamped to 2
}
