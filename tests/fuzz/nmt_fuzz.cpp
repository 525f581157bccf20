// NMT module control, SYNC and heartbeat frames, and the NMT slave state machine and
// heartbeat consumer they drive. Every accepted frame is in range and re-encodes to the same
// bytes; the state machine only takes its four states; the consumer's timeout count only grows;
// the heartbeat producer (period 0, 50, 100 or 150 ms) sends on its first call, never with a
// period of 0, and after every call its last send lies less than one period back.
#include "dservo/protocol/nmt.hpp"
#include "fuzz_support.hpp"

namespace dp = dservo::protocol;
namespace nmt = dp::nmt;
using dservo::fuzz::Bytes;

namespace {
bool known(nmt::NodeState s) {
  return s == nmt::NodeState::kInitialising || s == nmt::NodeState::kStopped ||
         s == nmt::NodeState::kOperational || s == nmt::NodeState::kPreOperational;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  nmt::NodeMachine node;
  nmt::node_boot(node);
  const uint8_t node_byte = in.u8();
  const uint8_t time_byte = in.u8();  // bits 0..2 the consumer's timeout, 3..4 the producer's period
  const nmt::HeartbeatConsumerConfig consumer{static_cast<uint8_t>(1 + node_byte % 127), 1000u * (time_byte % 8u)};
  nmt::HeartbeatConsumerState cst;
  const nmt::HeartbeatProducerConfig producer{static_cast<uint16_t>(50u * ((time_byte >> 3) % 4u))};
  nmt::HeartbeatProducerState pst;
  uint32_t now_us = in.u32();
  uint32_t timeouts = 0;
  while (!in.empty()) {
    const uint8_t how = in.u8();
    dp::Frame f = in.frame();
    if (how & 1) f.id = (how & 2) ? dp::kNmtCobId : ((how & 4) ? dp::kSyncCobId : 0x700u + (f.id & 0x7Fu));
    now_us += in.u8() * 97u;
    const bool first = !pst.started;
    const bool due = nmt::heartbeat_producer_due(producer, pst, now_us);
    if (producer.period_ms == 0u) {
      FUZZ_CHECK(!due, "a heartbeat with period 0");
    } else {
      FUZZ_CHECK(!first || due, "no heartbeat on the first call");
      FUZZ_CHECK(now_us - pst.last_sent_us < 1000u * producer.period_ms, "last heartbeat %u us back, period %u ms",
                 now_us - pst.last_sent_us, producer.period_ms);
    }

    nmt::NmtRequest r;
    if (nmt::decode_nmt(f, r)) {
      FUZZ_CHECK(f.id == 0 && f.len == 2 && r.node_id <= 127, "nmt id %x len %d", f.id, f.len);
      dp::Frame g;
      FUZZ_CHECK(nmt::encode_nmt(r, g) && g == f, "nmt round trip");
      const nmt::NodeEvent e = nmt::node_apply(node, r.command);
      FUZZ_CHECK(known(e.state) && e.state != nmt::NodeState::kInitialising, "state %d", int(e.state));
      const bool reset = r.command == nmt::Command::kResetNode || r.command == nmt::Command::kResetCommunication;
      FUZZ_CHECK(e.send_boot_up == reset && e.reset_communication == reset, "reset events");
    }
    dp::sync::Sync s;
    if (dp::sync::decode_sync(f, s)) {
      FUZZ_CHECK(f.id == 0x080 && (f.len == 0 || (f.len == 1 && s.counter >= 1 && s.counter <= 240)), "sync");
      FUZZ_CHECK(s.has_counter == (f.len == 1), "sync counter flag");
      dp::Frame g;
      FUZZ_CHECK(dp::sync::encode_sync(s, g) && g == f, "sync round trip");
    }
    const uint8_t next = dp::sync::next_counter(f.data[0], f.data[1]);
    const uint8_t ov = f.data[1] < 2 ? 2 : (f.data[1] > 240 ? 240 : f.data[1]);
    FUZZ_CHECK(next >= 1 && next <= ov, "next_counter %d of %d over %d", next, f.data[0], f.data[1]);
    nmt::Heartbeat hb;
    if (nmt::decode_heartbeat(f, hb)) {
      FUZZ_CHECK(f.id >= 0x701 && f.id <= 0x77F && f.len == 1 && known(hb.state), "heartbeat");
      dp::Frame g;
      FUZZ_CHECK(nmt::encode_heartbeat(hb.node_id, hb.state, g) && g == f, "heartbeat round trip");
      nmt::heartbeat_consumer_receive(consumer, cst, hb, now_us);
    }
    const nmt::ConsumerEvent ev = nmt::heartbeat_consumer_poll(consumer, cst, now_us);
    FUZZ_CHECK(cst.timeouts >= timeouts, "timeouts went down");
    FUZZ_CHECK(!ev.timeout_edge || cst.timeouts == timeouts + 1 || cst.timeouts == UINT32_MAX, "edge counts once");
    timeouts = cst.timeouts;
  }
  return 0;
}
