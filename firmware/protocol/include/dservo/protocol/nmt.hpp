// CiA 301 network management: NMT module control, the NMT slave state machine, boot-up,
// heartbeat producer and consumer (NMT error control), and SYNC with its counter byte.
#pragma once

#include <cstdint>

#include "dservo/protocol/frame.hpp"

namespace dservo::protocol::nmt {

// --- NMT module control: COB-ID 0x000, DLC 2: byte 0 command specifier, byte 1 node id
// (0 = all nodes). ------------------------------------------------------------------------------
enum class Command : uint8_t {
  kStart = 0x01u,
  kStop = 0x02u,
  kEnterPreOperational = 0x80u,
  kResetNode = 0x81u,
  kResetCommunication = 0x82u,
};
inline constexpr uint8_t kAllNodes = 0u;

struct NmtRequest {
  Command command = Command::kStart;
  uint8_t node_id = kAllNodes;  // 0 or 1..127
};

// False (frame untouched) if node_id > 127.
bool encode_nmt(const NmtRequest& req, Frame& out);
// False if id != 0x000, len != 2, unknown command specifier or node id > 127.
bool decode_nmt(const Frame& f, NmtRequest& out);
// True if a command with this node id field is for node `self`.
inline constexpr bool nmt_addresses(uint8_t node_field, uint8_t self) {
  return node_field == kAllNodes || node_field == self;
}

// --- NMT slave state machine ------------------------------------------------------------------
// The values are those of the heartbeat state byte (CiA 301); kInitialising is reported as the
// boot-up message (0x00) and left automatically for Pre-operational.
enum class NodeState : uint8_t {
  kInitialising = 0x00u,
  kStopped = 0x04u,
  kOperational = 0x05u,
  kPreOperational = 0x7Fu,
};

// What the node must do after an input.
struct NodeEvent {
  NodeState state;
  bool send_boot_up;         // the boot-up message is due (left Initialising)
  bool reset_application;    // Reset node: application objects back to defaults
  bool reset_communication;  // Reset communication (also implied by Reset node)
};

struct NodeMachine {
  NodeState state = NodeState::kInitialising;
};

// Power-on or the end of a reset: Initialising -> Pre-operational, boot-up sent. Call once at
// start; a reset command passes through Initialising by itself.
NodeEvent node_boot(NodeMachine& m);
// An NMT command addressed to this node (check nmt_addresses first). Start: -> Operational;
// Stop: -> Stopped; Enter pre-operational: -> Pre-operational; Reset node / Reset
// communication: -> Initialising -> Pre-operational with boot-up (both steps in one call).
NodeEvent node_apply(NodeMachine& m, Command c);

// Which services a node may use in a state (CiA 301 table of NMT states and communication
// objects): PDO only in Operational; SDO, SYNC and EMCY in Pre-operational and Operational;
// NMT and heartbeat in every state.
inline constexpr bool pdo_allowed(NodeState s) {
  return s == NodeState::kOperational;
}
inline constexpr bool sdo_allowed(NodeState s) {
  return s == NodeState::kOperational || s == NodeState::kPreOperational;
}
inline constexpr bool emcy_allowed(NodeState s) {
  return sdo_allowed(s);
}
inline constexpr bool sync_allowed(NodeState s) {
  return sdo_allowed(s);
}

// --- Heartbeat and boot-up: COB-ID 0x700 + node, DLC 1, byte 0 = NodeState value -------------
bool encode_heartbeat(uint8_t node_id, NodeState s, Frame& out);  // false for invalid node id
inline bool encode_boot_up(uint8_t node_id, Frame& out) {
  return encode_heartbeat(node_id, NodeState::kInitialising, out);
}
struct Heartbeat {
  uint8_t node_id = 0;
  NodeState state = NodeState::kInitialising;
};
// False unless id is 0x701..0x77F, len == 1 and byte 0 is a known state. Bit 7 is the node
// guarding toggle bit, which a heartbeat keeps 0 (CiA 301); a frame with it set is a
// node-guarding reply, which this profile does not use, and is refused. Every accepted frame
// round-trips through encode_heartbeat.
bool decode_heartbeat(const Frame& f, Heartbeat& out);

// Producer: object 0x1017 producer heartbeat time in ms (0 = disabled). Time is injected as a
// free-running microsecond counter; wrap-safe (unsigned difference).
struct HeartbeatProducerConfig {
  uint16_t period_ms = 100;  // 0x1017
};
struct HeartbeatProducerState {
  bool started = false;
  uint32_t last_sent_us = 0;
};
// True if a heartbeat is due at now_us; records it as sent. The first call after start sends.
bool heartbeat_producer_due(const HeartbeatProducerConfig& cfg, HeartbeatProducerState& st,
                            uint32_t now_us);

// Consumer: object 0x1016 sub n: bits 16..23 node id, bits 0..15 consumer heartbeat time in ms.
// Here the timeout is in microseconds; in lockstep the caller passes now_us = cycle * 1000, so
// the timeout also counts cycles (timeout_us / 1000). Monitoring starts with the first
// heartbeat received (CiA 301: the consumer is armed by the first heartbeat).
struct HeartbeatConsumerConfig {
  uint8_t node_id = 0;      // producer to watch
  uint32_t timeout_us = 0;  // 0 = not monitored
};
enum class ConsumerStatus : uint8_t {
  kNotArmed,  // no heartbeat seen yet (or monitoring disabled)
  kAlive,     // last heartbeat within the timeout
  kTimedOut,  // timeout elapsed: raise EMCY 0x8130 once, on the transition
};
struct HeartbeatConsumerState {
  bool armed = false;
  bool timed_out = false;
  uint32_t last_rx_us = 0;
  NodeState last_state = NodeState::kInitialising;
  uint32_t timeouts = 0;  // number of alive -> timed out transitions (saturating)
};
struct ConsumerEvent {
  ConsumerStatus status;
  bool timeout_edge;   // became timed out in this call
  bool state_changed;  // the producer reported a different NMT state than before
};
// Feed a received heartbeat (only those from cfg.node_id are taken; others return kNotArmed /
// the current status unchanged with no edges).
ConsumerEvent heartbeat_consumer_receive(const HeartbeatConsumerConfig& cfg,
                                         HeartbeatConsumerState& st, const Heartbeat& hb,
                                         uint32_t now_us);
// Evaluate the timeout at now_us (call once per cycle).
ConsumerEvent heartbeat_consumer_poll(const HeartbeatConsumerConfig& cfg,
                                      HeartbeatConsumerState& st, uint32_t now_us);
// Object 0x1016 sub-entry value <-> config.
inline constexpr uint32_t consumer_entry(uint8_t node_id, uint16_t time_ms) {
  return (static_cast<uint32_t>(node_id) << 16) | time_ms;
}
inline constexpr HeartbeatConsumerConfig consumer_config_from_entry(uint32_t entry) {
  return HeartbeatConsumerConfig{static_cast<uint8_t>((entry >> 16) & 0xFFu),
                                 (entry & 0xFFFFu) * 1000u};
}

}  // namespace dservo::protocol::nmt

namespace dservo::protocol::sync {

// SYNC: COB-ID 0x080. With the counter (CiA 301, 0x1019 synchronous counter overflow value
// 2..240) the frame has DLC 1 and byte 0 counts 1..overflow, then restarts at 1. Lockstep uses
// the counter as the cycle number modulo the overflow value. DLC 0 is a SYNC without counter.
// The cyclic frames of the drive bus (TPDO1, RPDO1) are bound to their cycle by this counter
// (e2e.hpp, "The cycle binding"): that needs the counter (a SYNC without one binds nothing) and
// an overflow that is a multiple of 15 (e2e.hpp sync_overflow_binds; 240 is).
inline constexpr uint8_t kMinOverflow = 2u;
inline constexpr uint8_t kMaxOverflow = 240u;

struct Sync {
  bool has_counter = false;
  uint8_t counter = 0;  // 1..overflow when has_counter
};
// The counter a cycle's frames are bound to: 0 for a SYNC without counter (binds nothing).
inline constexpr uint8_t binding_counter(const Sync& s) {
  return s.has_counter ? s.counter : uint8_t{0};
}
// Encoding a counter of 0 or above 240 fails (returns false, frame untouched).
bool encode_sync(const Sync& s, Frame& out);
// False unless id 0x080 and len 0 (no counter) or len 1 with counter 1..240.
bool decode_sync(const Frame& f, Sync& out);

// The counter after `counter` for an overflow value (2..240; out-of-range overflow is clamped to
// that range). 0 (not started) gives 1.
uint8_t next_counter(uint8_t counter, uint8_t overflow);

}  // namespace dservo::protocol::sync
