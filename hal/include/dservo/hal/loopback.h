// The loopback bus: a CAN bus between processes for kernels without CAN (containers, WSL,
// CI runners). A broker process (`dservo-canbus NAME`) listens on the abstract Unix socket
// "@dservo-canbus.NAME"; nodes connect with open_loopback(). Each message on the SOCK_SEQPACKET
// connection is one length-prefixed record (see hal/loopback/wire.h). Nothing but Unix sockets.
//
// The broker owns the bus: it gives every frame its place in one global order, applies the
// timing model and the fault injection (BusModel below) and forwards each frame to every other
// node (and to the sender when it asked for its own frames); filters apply at the receivers.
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
// counted); delay holds the frame back delay_ns before it enters arbitration; duplicate
// sends it twice in a row.
struct FaultRule {
  FaultKind kind = FaultKind::drop;
  std::uint32_t match_id = 0;
  std::uint32_t mask = 0;  // 0: every frame
  double rate = 0.0;       // 0..1
  std::int64_t delay_ns = 0;
};
// "drop:rate=0.01,id=0x100,mask=0x7ff" / "delay:rate=0.02,us=3000"; false + message on error.
bool parse_fault_rule(const std::string& text, FaultRule& out, std::string& error);

// ---- the bus model (pure; the broker runs it on CLOCK_MONOTONIC, tests on virtual time) ----

inline constexpr std::size_t kMaxFaultRules = 8;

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
  std::uint64_t elapsed_ns = 0;                       // since the broker started (broker)
  std::uint32_t nodes = 0;                            // connected nodes now (broker)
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
  // Earliest instant at which advance() would produce or start something; false if idle.
  bool next_event(TimeNs& at) const noexcept;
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
  std::uint64_t next_random() noexcept;

  BusModelConfig config_;
  std::vector<Entry> pending_;  // capacity reserved at construction; never grows past it
  bool in_flight_ = false;
  Entry flight_{};
  TimeNs flight_end_ns_ = 0;
  TimeNs bus_free_ns_ = 0;
  bool bus_used_ = false;
  std::uint64_t order_ = 0;
  std::uint64_t rng_;
  BusStats stats_;
};

// ---- broker ----------------------------------------------------------------------------------

struct BrokerConfig {
  std::string name;
  BusModelConfig model;
  int idle_exit_ms = -1;  // >= 0: exit this long after the last node left (once one came)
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

 private:
  struct Impl;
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
