#include "dservo/protocol/nmt.hpp"

namespace dservo::protocol::nmt {
namespace {
bool known_command(uint8_t cs) {
  switch (cs) {
    case static_cast<uint8_t>(Command::kStart):
    case static_cast<uint8_t>(Command::kStop):
    case static_cast<uint8_t>(Command::kEnterPreOperational):
    case static_cast<uint8_t>(Command::kResetNode):
    case static_cast<uint8_t>(Command::kResetCommunication):
      return true;
    default:
      return false;
  }
}
bool known_state(uint8_t s) {
  return s == static_cast<uint8_t>(NodeState::kInitialising) ||
         s == static_cast<uint8_t>(NodeState::kStopped) ||
         s == static_cast<uint8_t>(NodeState::kOperational) ||
         s == static_cast<uint8_t>(NodeState::kPreOperational);
}
void saturating_increment(uint32_t& c) {
  if (c != UINT32_MAX) ++c;
}
}  // namespace

bool encode_nmt(const NmtRequest& req, Frame& out) {
  if (req.node_id > kMaxNodeId || !known_command(static_cast<uint8_t>(req.command))) return false;
  Frame f;
  f.id = kNmtCobId;
  f.len = 2;
  f.data[0] = static_cast<uint8_t>(req.command);
  f.data[1] = req.node_id;
  out = f;
  return true;
}

bool decode_nmt(const Frame& f, NmtRequest& out) {
  if (f.id != kNmtCobId || f.len != 2) return false;
  if (!known_command(f.data[0]) || f.data[1] > kMaxNodeId) return false;
  out = NmtRequest{static_cast<Command>(f.data[0]), f.data[1]};
  return true;
}

NodeEvent node_boot(NodeMachine& m) {
  // Initialising ends by itself in Pre-operational; the boot-up message announces it.
  m.state = NodeState::kPreOperational;
  return NodeEvent{m.state, true, false, false};
}

NodeEvent node_apply(NodeMachine& m, Command c) {
  switch (c) {
    case Command::kStart:
      m.state = NodeState::kOperational;
      return NodeEvent{m.state, false, false, false};
    case Command::kStop:
      m.state = NodeState::kStopped;
      return NodeEvent{m.state, false, false, false};
    case Command::kEnterPreOperational:
      m.state = NodeState::kPreOperational;
      return NodeEvent{m.state, false, false, false};
    case Command::kResetNode: {
      m.state = NodeState::kInitialising;
      NodeEvent e = node_boot(m);
      e.reset_application = true;
      e.reset_communication = true;
      return e;
    }
    case Command::kResetCommunication: {
      m.state = NodeState::kInitialising;
      NodeEvent e = node_boot(m);
      e.reset_communication = true;
      return e;
    }
  }
  return NodeEvent{m.state, false, false, false};
}

bool encode_heartbeat(uint8_t node_id, NodeState s, Frame& out) {
  if (!is_valid_node_id(node_id) || !known_state(static_cast<uint8_t>(s))) return false;
  Frame f;
  f.id = cob_id(FunctionCode::kHeartbeat, node_id);
  f.len = 1;
  f.data[0] = static_cast<uint8_t>(s);
  out = f;
  return true;
}

bool decode_heartbeat(const Frame& f, Heartbeat& out) {
  CobIdParts p;
  if (!split_cob_id(f.id, p) || p.function != FunctionCode::kHeartbeat || f.len != 1) return false;
  const uint8_t s = f.data[0];
  if (!known_state(s)) return false;  // bit 7 set: a node-guarding reply, not a heartbeat
  out = Heartbeat{p.node_id, static_cast<NodeState>(s)};
  return true;
}

bool heartbeat_producer_due(const HeartbeatProducerConfig& cfg, HeartbeatProducerState& st,
                            uint32_t now_us) {
  if (cfg.period_ms == 0u) return false;
  const uint32_t period_us = static_cast<uint32_t>(cfg.period_ms) * 1000u;
  if (!st.started || static_cast<uint32_t>(now_us - st.last_sent_us) >= period_us) {
    // Keep the phase: advance by whole periods unless we fell more than a period behind.
    if (st.started && static_cast<uint32_t>(now_us - st.last_sent_us) < 2u * period_us) {
      st.last_sent_us += period_us;
    } else {
      st.last_sent_us = now_us;
    }
    st.started = true;
    return true;
  }
  return false;
}

ConsumerEvent heartbeat_consumer_poll(const HeartbeatConsumerConfig& cfg,
                                      HeartbeatConsumerState& st, uint32_t now_us) {
  if (cfg.timeout_us == 0u || !st.armed) return {ConsumerStatus::kNotArmed, false, false};
  if (st.timed_out) return {ConsumerStatus::kTimedOut, false, false};
  // Wrap-safe: unsigned difference of a free-running counter.
  if (static_cast<uint32_t>(now_us - st.last_rx_us) > cfg.timeout_us) {
    st.timed_out = true;
    saturating_increment(st.timeouts);
    return {ConsumerStatus::kTimedOut, true, false};
  }
  return {ConsumerStatus::kAlive, false, false};
}

ConsumerEvent heartbeat_consumer_receive(const HeartbeatConsumerConfig& cfg,
                                         HeartbeatConsumerState& st, const Heartbeat& hb,
                                         uint32_t now_us) {
  if (hb.node_id != cfg.node_id || cfg.timeout_us == 0u) {
    ConsumerEvent e = heartbeat_consumer_poll(cfg, st, now_us);
    e.timeout_edge = false;  // a foreign frame reports, it does not evaluate
    return e;
  }
  const bool changed = st.armed && hb.state != st.last_state;
  st.armed = true;
  st.timed_out = false;
  st.last_rx_us = now_us;
  st.last_state = hb.state;
  return {ConsumerStatus::kAlive, false, changed};
}

}  // namespace dservo::protocol::nmt

namespace dservo::protocol::sync {

bool encode_sync(const Sync& s, Frame& out) {
  if (s.has_counter && (s.counter < 1u || s.counter > kMaxOverflow)) return false;
  Frame f;
  f.id = kSyncCobId;
  f.len = s.has_counter ? 1 : 0;
  if (s.has_counter) f.data[0] = s.counter;
  out = f;
  return true;
}

bool decode_sync(const Frame& f, Sync& out) {
  if (f.id != kSyncCobId) return false;
  if (f.len == 0) {
    out = Sync{false, 0};
    return true;
  }
  if (f.len != 1 || f.data[0] < 1u || f.data[0] > kMaxOverflow) return false;
  out = Sync{true, f.data[0]};
  return true;
}

uint8_t next_counter(uint8_t counter, uint8_t overflow) {
  if (overflow < kMinOverflow) overflow = kMinOverflow;
  if (overflow > kMaxOverflow) overflow = kMaxOverflow;
  if (counter == 0u || counter >= overflow) return 1u;
  return static_cast<uint8_t>(counter + 1u);
}

}  // namespace dservo::protocol::sync
