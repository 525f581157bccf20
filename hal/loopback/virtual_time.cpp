// The loopback bus on the lockstep's virtual clock: waves of arbitration once every node has
// settled (see VirtualTimeBus in loopback.h). Pure: no I/O, no clock of its own, no allocation
// after construction.
#include <limits>

#include "dservo/hal/loopback.h"

namespace dservo::hal {

namespace {
constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

// Which of two frames waiting at once the bus carries first: the arbitration key; for two
// frames with the same identifier (which the wire does not resolve: two nodes must not send
// one id at the same time, but NMT commands of several masters do) the length and then the
// payload, compared as the wire would continue bit by bit, so that even then the order does
// not depend on which node the broker read first. -1, 0 (identical) or 1.
int bus_order(const CanFrame& a, const CanFrame& b) noexcept {
  const std::uint64_t ka = arbitration_key(a), kb = arbitration_key(b);
  if (ka != kb) return ka < kb ? -1 : 1;
  if (a.len != b.len) return a.len < b.len ? -1 : 1;
  for (std::size_t i = 0; i < a.len; ++i) {
    if (a.data[i] != b.data[i]) return a.data[i] < b.data[i] ? -1 : 1;
  }
  return 0;
}
}  // namespace

VirtualTimeBus::VirtualTimeBus(const BusModelConfig& model, const VirtualTimeConfig& config)
    : config_(config), model_(model) {
  held_.reserve(model.queue_frames == 0 ? 1 : model.queue_frames);
  heads_.reserve(kMaxNodes);
  if (config_.sync_period_ns < 0) config_.sync_period_ns = 0;
}

VirtualTimeBus::Node* VirtualTimeBus::find(int tag) noexcept {
  for (Node& n : nodes_) {
    if (n.tag == tag) return &n;
  }
  return nullptr;
}

const VirtualTimeBus::Node* VirtualTimeBus::find(int tag) const noexcept {
  for (const Node& n : nodes_) {
    if (n.tag == tag) return &n;
  }
  return nullptr;
}

void VirtualTimeBus::node_joined(int tag) noexcept {
  if (tag < 0 || find(tag) != nullptr) return;
  for (Node& n : nodes_) {
    if (n.tag < 0) {
      n = Node{};
      n.tag = tag;
      return;
    }
  }
  // More nodes than slots: the broker refuses connections beyond kMaxNodes, so not reached.
}

void VirtualTimeBus::node_left(int tag) noexcept {
  Node* n = find(tag);
  if (n != nullptr) *n = Node{};  // its frames already collected still go out
}

bool VirtualTimeBus::frame_from(int tag, const CanFrame& frame) noexcept {
  Node* n = find(tag);
  if (n != nullptr) n->busy = true;
  if (held_.size() == held_.capacity()) {
    ++collect_overflow_;
    return false;
  }
  held_.push_back(Held{frame, tag, kNone});
  return true;
}

void VirtualTimeBus::node_waiting(int tag, std::uint64_t consumed) noexcept {
  Node* n = find(tag);
  if (n == nullptr) return;
  n->consumed = consumed;
  n->busy = false;
  n->stalled = false;  // it reports again: wait for it from now on
}

void VirtualTimeBus::delivered(int tag, std::uint64_t frames) noexcept {
  Node* n = find(tag);
  if (n != nullptr) n->delivered += frames;
}

bool VirtualTimeBus::settled(int tag) const noexcept {
  const Node* n = find(tag);
  return n == nullptr || (!n->busy && n->consumed == n->delivered);
}

bool VirtualTimeBus::everyone_settled() const noexcept {
  for (const Node& n : nodes_) {
    if (n.tag < 0 || n.stalled) continue;
    if (n.busy || n.consumed != n.delivered) return false;
  }
  return true;
}

bool VirtualTimeBus::wave_due(TimeNs wall_now) noexcept {
  if (wave_open_) return true;
  if (!carrying()) return false;
  return all_settled(wall_now);
}

bool VirtualTimeBus::all_settled(TimeNs wall_now) noexcept {
  if (everyone_settled()) {
    waiting_ = false;
    return true;
  }
  if (!waiting_) {
    waiting_ = true;
    waiting_since_ = wall_now;
    return false;
  }
  if (elapsed_ns(wall_now, waiting_since_) < config_.settle_timeout_ns) return false;
  // Dead or hung: go on without the nodes that did not settle, until they report again.
  for (Node& n : nodes_) {
    if (n.tag >= 0 && !n.stalled && (n.busy || n.consumed != n.delivered)) n.stalled = true;
  }
  ++settle_timeouts_;
  waiting_ = false;
  return true;
}

bool VirtualTimeBus::settle_deadline(TimeNs& wall_at) const noexcept {
  if (!waiting_) return false;
  wall_at = add_ns(waiting_since_, config_.settle_timeout_ns);
  return true;
}

bool VirtualTimeBus::is_sync(const CanFrame& f) const noexcept {
  return f.id == config_.sync_id &&
         (f.flags & (kCanFlagIde | kCanFlagRtr | kCanFlagFdf | kCanFlagErr)) == 0;
}

void VirtualTimeBus::close_cycle(TimeNs start, TimeNs nominal) noexcept {
  const BusStats& s = model_.stats();
  if (cycles_ > 0) {
    const std::uint64_t bits = s.bits_on_bus - cycle_bits_start_;
    const std::uint64_t busy = s.busy_ns - cycle_busy_start_;
    if (bits > max_cycle_bits_) max_cycle_bits_ = bits;
    if (busy > max_cycle_busy_ns_) max_cycle_busy_ns_ = busy;
    // The previous cycle's traffic (or a jump to a held-back frame) ran past this SYNC's time.
    if (elapsed_ns(start, nominal) > 0) ++overruns_;
  }
  cycle_bits_start_ = s.bits_on_bus;
  cycle_busy_start_ = s.busy_ns;
  ++cycles_;
}

TimeNs VirtualTimeBus::begin_wave() noexcept {
  TimeNs start = now_ns_;
  if (model_.stats().frames_on_bus > 0 && elapsed_ns(model_.bus_free_ns(), start) > 0) {
    start = model_.bus_free_ns();
  }
  if (held_.empty()) {
    // Only frames held back by a delay are left: time jumps to the first of them.
    TimeNs at = start;
    if (model_.next_event(at) && elapsed_ns(at, start) > 0) start = at;
    return start;
  }
  // The SYNC producer holds time: the wave with its n-th SYNC starts at origin + n * period
  // (or later, if the bus is still busy: an overrun of the cycle before).
  for (const Held& h : held_) {
    if (!is_sync(h.frame)) continue;
    if (syncs_ == 0) origin_ns_ = start;
    const TimeNs nominal =
        add_ns(origin_ns_, static_cast<std::int64_t>(syncs_) * config_.sync_period_ns);
    if (elapsed_ns(nominal, start) > 0) start = nominal;
    close_cycle(start, nominal);
    break;
  }
  for (const Held& h : held_) syncs_ += is_sync(h.frame) ? 1u : 0u;
  submit_in_bus_order(start);
  return start;
}

void VirtualTimeBus::submit_in_bus_order(TimeNs start) noexcept {
  // Link each node's frames (arrival order within a node is its send order) and merge the
  // nodes by arbitration key of their oldest frame: the order the bus would carry them if all
  // were ready at once. Submitting in that order makes the fault draws independent of the
  // order in which the broker happened to read the nodes.
  heads_.clear();
  std::array<std::size_t, kMaxNodes> tail_of{};
  std::array<int, kMaxNodes> tag_of{};
  std::size_t node_count = 0;
  for (std::size_t i = 0; i < held_.size(); ++i) {
    std::size_t k = 0;
    while (k < node_count && tag_of[k] != held_[i].tag) ++k;
    if (k == node_count && node_count < kMaxNodes) {
      tag_of[node_count] = held_[i].tag;
      heads_.push_back(i);
      ++node_count;
    } else {
      // More senders in one wave than slots (nodes that left with frames still collected,
      // and new ones): the extra ones queue behind the last slot's frames, none is lost.
      if (k == node_count) k = kMaxNodes - 1;
      held_[tail_of[k]].next_same_node = i;
    }
    tail_of[k] = i;
  }
  for (;;) {
    std::size_t best = kNone, best_node = 0;
    for (std::size_t k = 0; k < heads_.size(); ++k) {
      if (heads_[k] == kNone) continue;
      const int c = best == kNone ? -1 : bus_order(held_[heads_[k]].frame, held_[best].frame);
      if (c < 0 || (c == 0 && heads_[k] < best)) {  // identical frames: either order is the same
        best = heads_[k];
        best_node = k;
      }
    }
    if (best == kNone) break;
    model_.submit(held_[best].frame, held_[best].tag, start);
    heads_[best_node] = held_[best].next_same_node;
  }
  held_.clear();
}

std::size_t VirtualTimeBus::run_wave(BusDelivery* out, std::size_t max) noexcept {
  if (!wave_open_) {
    wave_start_ = begin_wave();
    wave_open_ = true;
    ++waves_;
  }
  const std::size_t n = model_.drain(wave_start_, out, max);
  if (n < max) {
    wave_open_ = false;
    now_ns_ = wave_start_;
    if (model_.stats().frames_on_bus > 0 && elapsed_ns(model_.bus_free_ns(), now_ns_) > 0) {
      now_ns_ = model_.bus_free_ns();
    }
  }
  return n;
}

BusStats VirtualTimeBus::stats() const noexcept {
  BusStats s = model_.stats();
  s.queue_overflow += collect_overflow_;
  s.elapsed_ns = now_ns_;
  s.cycles = cycles_;
  s.cycle_overruns = overruns_;
  s.max_cycle_bits = max_cycle_bits_;
  s.max_cycle_busy_ns = max_cycle_busy_ns_;
  s.waves = waves_;
  s.settle_timeouts = settle_timeouts_;
  return s;
}

}  // namespace dservo::hal
