// The loopback bus model: frames wait, win arbitration and occupy the bus for their worst-case
// bit time, on whatever clock the caller passes in. Pure: no I/O, no allocation after
// construction. Bit times and arbitration keys: frame_timing.cpp; faults: fault_injection.cpp.
#include "dservo/hal/loopback.h"

namespace dservo::hal {

BusModel::BusModel(const BusModelConfig& config)
    : config_(config), faults_(config.rules, config.rule_count, config.seed) {
  if (config_.queue_frames == 0) config_.queue_frames = 1;
  if (config_.rule_count > kMaxFaultRules) config_.rule_count = kMaxFaultRules;
  pending_.reserve(config_.queue_frames);
}

void BusModel::enqueue(const CanFrame& frame, int source, TimeNs ready) noexcept {
  if (pending_.size() >= config_.queue_frames) {
    ++stats_.queue_overflow;
    return;
  }
  pending_.push_back(Entry{frame, source, ready, order_++, arbitration_key(frame)});
}

void BusModel::submit(const CanFrame& frame_in, int source, TimeNs now) noexcept {
  ++stats_.frames_in;
  CanFrame frame = frame_in;
  const FaultDecision d = faults_.decide(frame);
  stats_.injected = faults_.injected();
  if (d.drop) return;
  const TimeNs ready = add_ns(now, d.delay_ns);
  enqueue(frame, source, ready);
  if (d.duplicate) enqueue(frame, source, ready);
}

bool BusModel::pick(TimeNs at, std::size_t& index) const noexcept {
  bool found = false;
  for (std::size_t i = 0; i < pending_.size(); ++i) {
    const Entry& e = pending_[i];
    if (!time_reached(at, e.ready_ns)) continue;
    // Each node transmits its own frames in the order it queued them (a SocketCAN socket's
    // queue is FIFO): only the oldest waiting frame of a node takes part in arbitration. A
    // frame held back by an injected delay is not waiting yet and blocks nothing.
    bool head = true;
    for (std::size_t j = 0; j < pending_.size() && head; ++j) {
      const Entry& o = pending_[j];
      head = !(o.source == e.source && o.order < e.order && time_reached(at, o.ready_ns));
    }
    if (!head) continue;
    if (!found) {
      index = i;
      found = true;
      continue;
    }
    const Entry& b = pending_[index];
    const bool better = config_.timing.enabled
                            ? (e.key < b.key || (e.key == b.key && e.order < b.order))
                            : (elapsed_ns(e.ready_ns, b.ready_ns) < 0 ||
                               (e.ready_ns == b.ready_ns && e.order < b.order));
    if (better) index = i;
  }
  return found;
}

void BusModel::remove(std::size_t index) noexcept {
  // Order within pending_ does not matter (pick() scans), so swap with the last.
  pending_[index] = pending_.back();
  pending_.pop_back();
}

void BusModel::count_on_bus(const CanFrame& frame) noexcept {
  ++stats_.frames_on_bus;
  const FrameBits b = worst_case_frame_bits(frame);
  stats_.bits_on_bus += b.arbitration_bits + b.data_bits;
}

std::size_t BusModel::advance(TimeNs now, BusDelivery* out, std::size_t max) noexcept {
  std::size_t count = 0;
  while (count < max) {
    if (in_flight_) {
      if (!time_reached(now, flight_end_ns_)) break;
      out[count++] = BusDelivery{flight_.frame, flight_.source, flight_end_ns_};
      count_on_bus(flight_.frame);
      bus_free_ns_ = flight_end_ns_;
      bus_used_ = true;
      in_flight_ = false;
      continue;
    }
    TimeNs start = 0;
    if (!next_event(start) || !time_reached(now, start)) break;
    std::size_t i = 0;
    if (!pick(start, i)) break;  // cannot happen: next_event() saw a ready frame
    const Entry e = pending_[i];
    remove(i);
    if (!config_.timing.enabled) {
      out[count++] = BusDelivery{e.frame, e.source, e.ready_ns};
      count_on_bus(e.frame);
      continue;
    }
    const std::int64_t d = frame_duration_ns(e.frame, config_.timing);
    flight_ = e;
    flight_end_ns_ = add_ns(start, d);
    stats_.busy_ns += static_cast<std::uint64_t>(d);
    in_flight_ = true;
  }
  return count;
}

std::size_t BusModel::drain(TimeNs start, BusDelivery* out, std::size_t max) noexcept {
  // advance(at) starts what is ready at `at`; advance(end of flight) completes that frame and
  // starts the next one only if it is ready by then, so the loop ends where the bus would fall
  // idle. A call that stopped at max resumes where the bus was freed last. Without the timing
  // model frames take no time: advance(start) is all.
  TimeNs at = start;
  if (bus_used_ && elapsed_ns(bus_free_ns_, at) > 0) at = bus_free_ns_;
  std::size_t n = 0;
  for (;;) {
    n += advance(at, out + n, max - n);
    if (n >= max || !in_flight_) return n;
    at = flight_end_ns_;
  }
}

bool BusModel::next_event(TimeNs& at) const noexcept {
  if (in_flight_) {
    at = flight_end_ns_;
    return true;
  }
  if (pending_.empty()) return false;
  TimeNs earliest = pending_[0].ready_ns;
  for (const Entry& e : pending_) {
    if (elapsed_ns(e.ready_ns, earliest) < 0) earliest = e.ready_ns;
  }
  // With the timing model, nothing starts before the bus is free again.
  if (config_.timing.enabled && bus_used_ && elapsed_ns(bus_free_ns_, earliest) > 0) {
    earliest = bus_free_ns_;
  }
  at = earliest;
  return true;
}

}  // namespace dservo::hal
