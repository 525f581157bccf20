// The loopback broker's state and its steps (private to hal/loopback). One thread runs them in
// this order, once per pass of the poll loop (broker.cpp):
//   accept_nodes()            new connections                        broker_nodes.cpp
//   read_nodes()              records from the nodes, batched        broker_read.cpp
//   wall_clock_pass() or      frames in kernel order, the model on   broker_wall_clock.cpp
//   virtual_time_pass()       CLOCK_MONOTONIC / waves on virtual time broker_virtual_time.cpp
//   route() + flush()         filters, one sendmmsg per receiver     broker_deliver.cpp
// Fault injection happens inside the model (fault_injection.cpp).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <vector>

#include "dservo/hal/loopback.h"
#include "wire.h"

namespace dservo::hal {

struct LoopbackBroker::Impl {
  static constexpr std::size_t kMaxClients = VirtualTimeBus::kMaxNodes;
  static constexpr std::size_t kDeliveryBatch = 256;
  static constexpr std::size_t kReadBatch = 1024;
  static constexpr std::size_t kReadBurst = 64;  // per node and pass: no node starves the rest
  static constexpr std::size_t kOutbox = 64;     // records per receiver before a flush

  // Frames routed to one receiver and not yet written: sent with one sendmmsg.
  struct Outbox {
    std::array<std::array<std::uint8_t, wire::kMaxFrameRecord>, kOutbox> records{};
    std::array<std::uint16_t, kOutbox> sizes{};
    std::size_t count = 0;
    bool others = false;  // holds a frame of another node, not only the receiver's own
  };
  struct Client {
    int fd = -1;
    int tag = 0;
    bool hello = false;
    bool own = false;
    bool fd_frames = false;
    bool monitor = false;
    // The node's acceptance filters, applied here so that a node is not woken for frames it
    // would throw away (the node applies them again: same semantics either way).
    CanFilterTable filters;
  };
  struct Record {
    std::int64_t kernel_ns = 0;  // when the kernel queued it (CLOCK_REALTIME), wall clock only
    std::uint64_t arrival = 0;
    std::size_t slot = 0;
    int tag = 0;
    std::size_t size = 0;
    std::uint8_t buf[wire::kMaxRecord + 16];
  };

  explicit Impl(const BrokerConfig& c);
  ~Impl();

  bool virtual_time() const noexcept { return config.virtual_time.enabled; }
  BusStats merged() const;

  // broker_nodes.cpp
  void accept_nodes();
  void drop_client(Client& c);
  // Hello, filters, statistics requests; false if the record is none of these.
  bool handle_control(Client& c, const std::uint8_t* buf, std::size_t n);

  // broker_read.cpp: reads what the nodes have queued into records[carry..batch_count);
  // `readable` (per client slot) limits the reads to nodes poll flagged, or null for all.
  void read_nodes(const bool* readable);
  // One record from node c: a frame (decoded and checked against the node's options), a
  // wait report (virtual time), a control record (handled here) or rejected (counted).
  enum class Taken { frame, wait, control, rejected };
  Taken take_record(Client& c, const Record& rec, CanFrame& frame, std::uint64_t& consumed);
  // Wall clock only: sorts the batch by kernel time; records queued after the cutoff wait for
  // the next pass (carry). Returns how many of order[] to handle now.
  std::size_t order_by_kernel_time();

  // broker_wall_clock.cpp
  void wall_clock_pass(TimeNs now);
  std::int64_t wall_clock_wait_ns(TimeNs now) const;  // -1: no timer needed
  // broker_virtual_time.cpp
  void virtual_time_pass(TimeNs wall_now);
  bool held_for_sender() const;  // an outbox holds only its receiver's own frames
  std::int64_t virtual_time_wait_ns(TimeNs wall_now) const;

  // broker_deliver.cpp
  void route(const BusDelivery& d);
  // Writes the outboxes; in virtual time it tells the bus how many each node got, and an
  // outbox with nothing but the receiver's own frames waits (see broker_deliver.cpp) unless
  // `all`.
  void flush(bool all);
  void flush_box(std::size_t slot);

  BrokerConfig config;
  BusModel model;       // wall clock
  VirtualTimeBus vbus;  // virtual time
  int listen_fd = -1;
  int wake[2] = {-1, -1};
  int epoll_fd = -1;  // the listening socket, the wake-up pipe and every node
  static constexpr std::uint64_t kListenEvent = ~std::uint64_t{0};
  static constexpr std::uint64_t kWakeEvent = ~std::uint64_t{0} - 1;
  std::atomic<bool> stopping{false};
  std::vector<Client> clients = std::vector<Client>(kMaxClients);
  std::vector<Outbox> outboxes = std::vector<Outbox>(kMaxClients);
  std::vector<BusDelivery> batch = std::vector<BusDelivery>(kDeliveryBatch);
  std::vector<Record> records = std::vector<Record>(kReadBatch);
  std::vector<Record> spare = std::vector<Record>(kReadBatch);
  std::vector<std::size_t> order = std::vector<std::size_t>(kReadBatch);
  std::size_t carry = 0;  // records read but kept for the next pass
  std::size_t batch_count = 0;
  std::int64_t cutoff_realtime_ns = 0;  // wall clock: records up to here are handled this pass
  std::uint64_t arrivals = 0;
  int next_tag = 1;
  std::uint32_t nodes = 0;
  bool had_node = false;
  TimeNs last_left_ns = 0;
  TimeNs start_ns = 0;
  std::uint64_t rejected = 0, deliveries = 0, receiver_overflow = 0;
  mutable std::mutex snapshot_mutex;
  BusStats snapshot;
};

}  // namespace dservo::hal
