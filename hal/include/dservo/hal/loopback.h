// The loopback bus: a CAN bus between processes for kernels without CAN (containers, WSL,
// CI runners). A broker process (`dservo-canbus NAME`) listens on the abstract Unix socket
// "@dservo-canbus.NAME"; nodes connect with open_loopback(). Each message on the SOCK_SEQPACKET
// connection is one length-prefixed record (see hal/loopback/wire.h). Nothing but Unix sockets.
//
// The broker owns the bus: it gives every frame its place in one global order, applies the
// timing model and the fault injection (BusModel below) and forwards each frame to every other
// node (and to the sender when it asked for its own frames); filters apply at the receivers.
// It runs the model on the wall clock, or in lockstep on virtual time (VirtualTimeBus below).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dservo/hal/can.h"

namespace dservo::hal {

// ---- timing model ----------------------------------------------------------------------------

// Worst-case length of a frame on the wire in bit times, with bit stuffing at its worst and the
// 3-bit intermission: a classic 8-byte frame with an 11-bit id is 135, with a 29-bit id 160;
// an empty one 55 / 80. For FD frames arbitration_bits is at the nominal bitrate and data_bits
// (ESI through CRC) at the data bitrate when BRS is set (at the nominal one otherwise).
struct FrameBits {
  std::uint32_t arbitration_bits = 0;
  std::uint32_t data_bits = 0;
};
FrameBits worst_case_frame_bits(const CanFrame& frame) noexcept;

struct TimingConfig {
  bool enabled = false;                     // off: frames are forwarded as they come
  std::uint32_t nominal_bitrate = 1000000;  // bit/s, arbitration phase (and classic CAN)
  std::uint32_t data_bitrate = 2000000;     // bit/s, FD data phase with BRS
};
// Duration of the frame on a bus with this timing (ns, rounded up).
std::int64_t frame_duration_ns(const CanFrame& frame, const TimingConfig& timing) noexcept;

// Arbitration priority: lower wins. Orders as the wire does: by the 11-bit base id, then a
// standard data frame before a standard remote frame before any extended frame with that base,
// then by the 18 id extension bits, then data before remote.
std::uint64_t arbitration_key(const CanFrame& frame) noexcept;

// ---- fault injection -------------------------------------------------------------------------

enum class FaultKind : std::uint8_t { drop, corrupt, duplicate, delay };
inline constexpr std::size_t kFaultKinds = 4;
const char* to_string(FaultKind kind) noexcept;

// A rule applies to frames with (id & mask) == (match_id & mask); it fires with probability
// `rate` per matching frame (a seeded RNG: the same seed and traffic give the same faults).
// corrupt flips one random bit of the payload (frames without payload are left alone and not
// counted); delay holds the frame back delay_ns before it enters arbitration (on the bus's
// clock: wall-clock ns, or virtual ns in virtual time); duplicate sends it twice in a row.
struct FaultRule {
  FaultKind kind = FaultKind::drop;
  std::uint32_t match_id = 0;
  std::uint32_t mask = 0;  // 0: every frame
  double rate = 0.0;       // 0..1
  std::int64_t delay_ns = 0;
};
// "drop:rate=0.01,id=0x100,mask=0x7ff" / "delay:rate=0.02,us=3000"; false + message on error.
bool parse_fault_rule(const std::string& text, FaultRule& out, std::string& error);

inline constexpr std::size_t kMaxFaultRules = 8;

// What the rules decided for one frame (a corruption is applied to the frame in place).
struct FaultDecision {
  bool drop = false;
  bool duplicate = false;
  std::int64_t delay_ns = 0;
};

// The rules and their RNG (splitmix64, identical on every platform). One draw per matching
// rule and frame whether or not an earlier rule fired, so the fault pattern depends only on
// the seed and the sequence of frames decided.
class FaultInjector {
 public:
  FaultInjector(const std::array<FaultRule, kMaxFaultRules>& rules, std::size_t count,
                std::uint64_t seed) noexcept;
  FaultDecision decide(CanFrame& frame) noexcept;
  const std::array<std::uint64_t, kFaultKinds>& injected() const noexcept { return injected_; }

 private:
  std::uint64_t next_random() noexcept;
  std::array<FaultRule, kMaxFaultRules> rules_;
  std::size_t count_;
  std::uint64_t rng_;
  std::array<std::uint64_t, kFaultKinds> injected_{};
};

// ---- the bus model (pure; the broker runs it on CLOCK_MONOTONIC or on virtual time) ---------

struct BusModelConfig {
  TimingConfig timing;
  std::array<FaultRule, kMaxFaultRules> rules{};
  std::size_t rule_count = 0;
  std::uint64_t seed = 1;
  std::size_t queue_frames = 4096;  // frames waiting for the bus; beyond that they are dropped
};

struct BusStats {
  std::uint64_t frames_in = 0;          // frames submitted by nodes
  std::uint64_t frames_on_bus = 0;      // frames that completed transmission (incl. duplicates)
  std::uint64_t bits_on_bus = 0;        // worst-case bit times of those (both phases)
  std::uint64_t busy_ns = 0;            // time the bus was occupied (timing model on)
  std::uint64_t queue_overflow = 0;     // frames dropped because the model's queue was full
  std::uint64_t rejected = 0;           // malformed messages from nodes (broker)
  std::uint64_t deliveries = 0;         // copies handed to receivers (broker)
  std::uint64_t receiver_overflow = 0;  // copies lost because a receiver did not keep up
  std::array<std::uint64_t, kFaultKinds> injected{};  // by FaultKind
  std::uint64_t elapsed_ns = 0;  // on the bus's clock since the broker started (virtual in
                                 // virtual time: the load below is then per simulated second)
  std::uint32_t nodes = 0;       // connected nodes now (broker)
  // Virtual time only (VirtualTimeBus): the SYNC cycles and how the bus fared in them.
  std::uint64_t cycles = 0;             // SYNC cycles begun
  std::uint64_t cycle_overruns = 0;     // SYNCs that found the bus still busy (late cycles)
  std::uint64_t max_cycle_bits = 0;     // most bit times in one closed cycle
  std::uint64_t max_cycle_busy_ns = 0;  // longest bus occupation in one closed cycle
  std::uint64_t waves = 0;              // rounds of arbitration (see VirtualTimeBus)
  std::uint64_t settle_timeouts = 0;    // rounds begun without a node that did not settle
  std::uint64_t wall_ns = 0;            // wall-clock time since the broker started (broker)
};

struct BusDelivery {
  CanFrame frame;
  int source = -1;       // the submitting node's tag
  TimeNs on_bus_ns = 0;  // end of transmission
};

class BusModel {
 public:
  explicit BusModel(const BusModelConfig& config);
  // A node's frame arrives at `now`. Faults are decided here.
  void submit(const CanFrame& frame, int source, TimeNs now) noexcept;
  // Moves the model to `now`, writing completed frames in bus order; returns how many (at most
  // max; call again if it returned max).
  std::size_t advance(TimeNs now, BusDelivery* out, std::size_t max) noexcept;
  // One busy period from `start` (at or after bus_free_ns()): carries the frames ready at
  // `start` and then, back to back, every frame that is ready when the bus becomes free; stops
  // when the bus would fall idle (frames held back to a later instant stay). Same output rules
  // as advance(); call again with the same start while it returns max.
  std::size_t drain(TimeNs start, BusDelivery* out, std::size_t max) noexcept;
  // Earliest instant at which advance() would produce or start something; false if idle.
  bool next_event(TimeNs& at) const noexcept;
  // When the bus is free of the frame on it (or was last freed); 0 before any transmission.
  TimeNs bus_free_ns() const noexcept { return in_flight_ ? flight_end_ns_ : bus_free_ns_; }
  // Frames waiting or on the bus.
  bool busy() const noexcept { return in_flight_ || !pending_.empty(); }
  const BusStats& stats() const noexcept { return stats_; }
  const BusModelConfig& config() const noexcept { return config_; }

 private:
  struct Entry {
    CanFrame frame;
    int source;
    TimeNs ready_ns;
    std::uint64_t order;
    std::uint64_t key;
  };
  bool pick(TimeNs at, std::size_t& index) const noexcept;
  void remove(std::size_t index) noexcept;
  void enqueue(const CanFrame& frame, int source, TimeNs ready) noexcept;
  void count_on_bus(const CanFrame& frame) noexcept;

  BusModelConfig config_;
  FaultInjector faults_;
  std::vector<Entry> pending_;  // capacity reserved at construction; never grows past it
  bool in_flight_ = false;
  Entry flight_{};
  TimeNs flight_end_ns_ = 0;
  TimeNs bus_free_ns_ = 0;
  bool bus_used_ = false;
  std::uint64_t order_ = 0;
  BusStats stats_;
};

// ---- virtual time (lockstep) -----------------------------------------------------------------

// In lockstep the SYNC producer holds time, so the bus need not wait for the wall clock: it
// runs the same BusModel on a virtual clock and hands frames over as soon as their order is
// known. That order is only known once every node has reacted to what it was given, so each
// node reports when it has read everything and blocks (a "wait" record, sent by the loopback
// node client before it blocks in receive()). The bus then runs in waves:
//
//  1. Collect: frames from the nodes are kept, each node's in the order it sent them, until
//     every node has settled (it has read every frame handed to it, has blocked in receive()
//     since, and sent nothing after that), or until a node has taken settle_timeout_ns of wall
//     time: that node is then treated as stalled and not waited for again until it reports.
//  2. Arbitrate: the wave starts at the virtual instant the bus is free (never earlier than the
//     previous wave's). A wave holding the n-th SYNC (standard data frame, id sync_id) starts
//     no earlier than origin + n * sync_period_ns, origin being the first SYNC's start: cycles
//     are the lockstep's own. Its frames enter the model at that instant in the order the bus
//     would carry them (faults are drawn in that order, so they depend only on the traffic),
//     and the model carries them with the usual rules: each node's oldest frame competes, the
//     lowest arbitration key wins, worst-case bit times, no preemption.
//  3. Deliver: every frame the busy period carried is handed over at once, stamped with its
//     virtual end of transmission. A frame an injected delay holds back to a later virtual
//     instant waits for a later wave; when every node has settled and only such frames are
//     left, virtual time jumps to the first of them.
//
// Nothing here waits on a clock: the wall-clock time passed in serves only the settle deadline.
// A node's reactions never join the busy period that provoked them: they come in the next
// wave, from where the bus fell idle. Given the same frames from each node, the order, the
// timestamps and the faults are the same however the processes were scheduled.
struct VirtualTimeConfig {
  bool enabled = false;
  std::int64_t sync_period_ns = 1'000'000;
  std::uint32_t sync_id = 0x080;  // CANopen SYNC
  std::int64_t settle_timeout_ns = 1'000'000'000;
};

class VirtualTimeBus {
 public:
  static constexpr std::size_t kMaxNodes = 64;
  VirtualTimeBus(const BusModelConfig& model, const VirtualTimeConfig& config);

  // Nodes by the broker's tag. A node that joins has nothing to react to: settled.
  void node_joined(int tag) noexcept;
  void node_left(int tag) noexcept;
  // A frame from a node (kept for the next wave); the node is busy until it reports waiting.
  // False if the collection is full (the frame is counted in queue_overflow and dropped).
  bool frame_from(int tag, const CanFrame& frame) noexcept;
  // The node has read `consumed` frames in all and is about to block for more.
  void node_waiting(int tag, std::uint64_t consumed) noexcept;
  // The broker handed `frames` more frames to the node's socket.
  void delivered(int tag, std::uint64_t frames) noexcept;

  // True if a wave should run now: there is something to carry and all_settled().
  bool wave_due(TimeNs wall_now) noexcept;
  // The wall-clock instant at which wave_due() would give up waiting; false if not waiting.
  bool settle_deadline(TimeNs& wall_at) const noexcept;
  // Runs the due wave, writing what it carried in bus order (at most max; call again while it
  // returns max: the wave is still open).
  std::size_t run_wave(BusDelivery* out, std::size_t max) noexcept;

  // True once every node has settled, or (on the wall clock `wall_now`) the settle deadline
  // has passed since this was first asked in vain: the nodes that did not settle are then
  // stalled. wave_due() asks it when there is something to carry; the broker also asks it
  // before it hands back frames it held for their own sender.
  bool all_settled(TimeNs wall_now) noexcept;
  // Nothing waits for the nodes any more: the settle deadline is disarmed.
  void stop_waiting() noexcept { waiting_ = false; }
  // Frames collected, waiting for the bus, or a wave not finished.
  bool carrying() const noexcept { return wave_open_ || !held_.empty() || model_.busy(); }
  bool settled(int tag) const noexcept;
  TimeNs now_ns() const noexcept { return now_ns_; }
  // The model's statistics with the cycle figures; elapsed_ns is the virtual time.
  BusStats stats() const noexcept;
  const BusModel& model() const noexcept { return model_; }

 private:
  struct Node {
    int tag = -1;  // -1: slot free
    std::uint64_t delivered = 0;
    std::uint64_t consumed = 0;  // last reported
    bool busy = false;           // sent frames since it last reported waiting
    bool stalled = false;
  };
  struct Held {
    CanFrame frame;
    int tag;
    std::size_t next_same_node;  // index of the node's next frame in held_, or npos
  };
  Node* find(int tag) noexcept;
  const Node* find(int tag) const noexcept;
  bool everyone_settled() const noexcept;
  bool is_sync(const CanFrame& frame) const noexcept;
  TimeNs begin_wave() noexcept;
  void submit_in_bus_order(TimeNs start) noexcept;
  void close_cycle(TimeNs start, TimeNs nominal) noexcept;

  VirtualTimeConfig config_;
  BusModel model_;
  std::array<Node, kMaxNodes> nodes_{};
  std::vector<Held> held_;  // capacity reserved at construction
  std::vector<std::size_t> heads_;
  bool wave_open_ = false;
  TimeNs wave_start_ = 0;
  TimeNs now_ns_ = 0;
  bool waiting_ = false;
  TimeNs waiting_since_ = 0;
  // SYNC cycles
  std::uint64_t syncs_ = 0;
  TimeNs origin_ns_ = 0;
  std::uint64_t cycle_bits_start_ = 0;
  std::uint64_t cycle_busy_start_ = 0;
  std::uint64_t cycles_ = 0, overruns_ = 0, max_cycle_bits_ = 0, max_cycle_busy_ns_ = 0;
  std::uint64_t waves_ = 0, settle_timeouts_ = 0, collect_overflow_ = 0;
};

// ---- broker ----------------------------------------------------------------------------------

struct BrokerConfig {
  std::string name;
  BusModelConfig model;
  VirtualTimeConfig virtual_time;  // enabled: the bus runs on the lockstep's clock
  int idle_exit_ms = -1;           // >= 0: exit this long after the last node left (once one came)
  bool verbose = false;
};

// The broker: one thread, one poll loop, non-blocking sockets; it never blocks on a slow node
// (frames it cannot hand over are counted in receiver_overflow, like a full socket queue).
class LoopbackBroker {
 public:
  // Binds the socket; null and a message if the name is taken or invalid.
  static std::unique_ptr<LoopbackBroker> create(const BrokerConfig& config, std::string& error);
  ~LoopbackBroker();
  LoopbackBroker(const LoopbackBroker&) = delete;
  LoopbackBroker& operator=(const LoopbackBroker&) = delete;
  // Serves until stop() (from any thread or a signal handler) or the idle exit; returns 0.
  int run();
  void stop() noexcept;
  // A copy of the statistics (thread-safe snapshot, updated by run()).
  BusStats stats() const;
  // "frames=... bits=... load=...bit/s (...% of 1000000) injected drop=... ..."
  std::string stats_line() const;

  struct Impl;  // hal/loopback/broker_impl.h

 private:
  explicit LoopbackBroker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

std::string format_stats(const BusStats& stats, const TimingConfig& timing);

// ---- nodes -----------------------------------------------------------------------------------

// Connects to broker `name`, waiting up to wait_ms for it to appear. The error names the fix
// ("start it: dservo-canbus NAME").
OpenResult open_loopback(const std::string& name, const CanBusOptions& options, int wait_ms = 0);

// Asks a running broker for its statistics over a separate monitor connection.
Status query_loopback_stats(const std::string& name, BusStats& out, Timeout timeout) noexcept;

// True for names the loopback bus accepts: 1..64 of [A-Za-z0-9._-].
bool loopback_name_valid(const std::string& name) noexcept;

}  // namespace dservo::hal
