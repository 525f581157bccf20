// The loopback bus model: timing (worst-case bit times, arbitration by priority) and fault
// injection, on whatever clock the caller passes in. Pure: no I/O, no allocation after
// construction.
#include <cstdlib>
#include <string>

#include "dservo/hal/loopback.h"

namespace dservo::hal {

FrameBits worst_case_frame_bits(const CanFrame& f) noexcept {
  const bool ext = (f.flags & kCanFlagIde) != 0;
  const std::uint32_t n = f.len;
  FrameBits b;
  if ((f.flags & kCanFlagFdf) == 0) {
    // SOF, id, RTR/SRR+IDE(+ext id, RTR), reserved, DLC, data, CRC-15: all subject to stuffing
    const std::uint32_t data_bits = (f.flags & kCanFlagRtr) != 0 ? 0u : 8u * n;
    const std::uint32_t stuffable = (ext ? 54u : 34u) + data_bits;
    // at most one stuff bit per 4 bits after the first; then CRC delimiter, ACK (2), EOF (7)
    // and the 3-bit intermission, which are never stuffed
    b.arbitration_bits = stuffable + (stuffable - 1) / 4 + 13;
    return b;
  }
  // CAN FD (ISO 11898-1:2015): arbitration phase SOF..BRS at the nominal rate, then
  // ESI, DLC, data, stuff count and CRC (17 or 21 bits with fixed stuff bits) at the data rate
  // when BRS is set, and CRC delimiter, ACK, EOF, intermission back at the nominal rate.
  const std::uint32_t arb = ext ? 36u : 17u;
  const std::uint32_t dyn = 5u + 8u * n;
  const std::uint32_t crc = n <= 16 ? 17u : 21u;
  b.arbitration_bits = arb + (arb - 1) / 4 + 13;
  b.data_bits = dyn + dyn / 4 + 5 + crc + (crc + 3) / 4;
  if ((f.flags & kCanFlagBrs) == 0) {
    b.arbitration_bits += b.data_bits;
    b.data_bits = 0;
  }
  return b;
}

std::int64_t frame_duration_ns(const CanFrame& frame, const TimingConfig& timing) noexcept {
  const FrameBits b = worst_case_frame_bits(frame);
  auto span = [](std::uint64_t bits, std::uint64_t rate) -> std::uint64_t {
    if (bits == 0 || rate == 0) return 0;
    return (bits * 1000000000u + rate - 1) / rate;
  };
  return static_cast<std::int64_t>(span(b.arbitration_bits, timing.nominal_bitrate) +
                                   span(b.data_bits, timing.data_bitrate));
}

std::uint64_t arbitration_key(const CanFrame& f) noexcept {
  const bool ext = (f.flags & kCanFlagIde) != 0;
  const std::uint64_t rtr = (f.flags & kCanFlagRtr) != 0 ? 1u : 0u;
  if (!ext) {
    // base id, then RTR (std) in the place where an extended frame has its recessive SRR
    return (static_cast<std::uint64_t>(f.id & kCanStdIdMask) << 21) | (rtr << 20);
  }
  const std::uint64_t base = (f.id >> 18) & kCanStdIdMask;
  const std::uint64_t low = f.id & 0x3ffffu;
  return (base << 21) | (1u << 20) | (1u << 19) | (low << 1) | rtr;
}

const char* to_string(FaultKind kind) noexcept {
  switch (kind) {
    case FaultKind::drop:
      return "drop";
    case FaultKind::corrupt:
      return "corrupt";
    case FaultKind::duplicate:
      return "duplicate";
    case FaultKind::delay:
      return "delay";
  }
  return "unknown";
}

bool parse_fault_rule(const std::string& text, FaultRule& out, std::string& error) {
  out = FaultRule{};
  const std::size_t colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  if (kind == "drop") {
    out.kind = FaultKind::drop;
  } else if (kind == "corrupt") {
    out.kind = FaultKind::corrupt;
  } else if (kind == "duplicate" || kind == "dup") {
    out.kind = FaultKind::duplicate;
  } else if (kind == "delay") {
    out.kind = FaultKind::delay;
  } else {
    error = "fault '" + text + "': kind must be drop, corrupt, duplicate or delay";
    return false;
  }
  bool have_rate = false;
  std::size_t pos = colon == std::string::npos ? text.size() : colon + 1;
  while (pos < text.size()) {
    std::size_t comma = text.find(',', pos);
    if (comma == std::string::npos) comma = text.size();
    const std::string item = text.substr(pos, comma - pos);
    pos = comma + 1;
    const std::size_t eq = item.find('=');
    if (eq == std::string::npos) {
      error = "fault '" + text + "': expected key=value, got '" + item + "'";
      return false;
    }
    const std::string key = item.substr(0, eq);
    const std::string value = item.substr(eq + 1);
    char* end = nullptr;
    if (key == "rate") {
      out.rate = std::strtod(value.c_str(), &end);
      have_rate = true;
      if (out.rate < 0.0 || out.rate > 1.0) end = nullptr;
    } else if (key == "id" || key == "mask") {
      const unsigned long v = std::strtoul(value.c_str(), &end, 0);
      if (v > kCanExtIdMask) end = nullptr;
      (key == "id" ? out.match_id : out.mask) = static_cast<std::uint32_t>(v);
    } else if (key == "us" || key == "ms") {
      const long v = std::strtol(value.c_str(), &end, 10);
      if (v < 0) end = nullptr;
      out.delay_ns = v * (key == "us" ? 1000 : 1000000);
    } else {
      error = "fault '" + text + "': unknown key '" + key + "' (rate, id, mask, us, ms)";
      return false;
    }
    if (end == nullptr || value.empty() || *end != '\0') {
      error = "fault '" + text + "': bad value for " + key;
      return false;
    }
  }
  if (!have_rate) {
    error = "fault '" + text + "': needs rate=P (0..1)";
    return false;
  }
  if (out.kind == FaultKind::delay && out.delay_ns <= 0) {
    error = "fault '" + text + "': delay needs us=N or ms=N";
    return false;
  }
  return true;
}

BusModel::BusModel(const BusModelConfig& config) : config_(config), rng_(config.seed) {
  if (config_.queue_frames == 0) config_.queue_frames = 1;
  if (config_.rule_count > kMaxFaultRules) config_.rule_count = kMaxFaultRules;
  pending_.reserve(config_.queue_frames);
}

std::uint64_t BusModel::next_random() noexcept {
  // splitmix64: small, seedable and identical on every platform (std distributions are not)
  std::uint64_t z = (rng_ += 0x9e3779b97f4a7c15u);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
  return z ^ (z >> 31);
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
  TimeNs ready = now;
  bool duplicate = false;
  for (std::size_t i = 0; i < config_.rule_count; ++i) {
    const FaultRule& rule = config_.rules[i];
    if (((frame.id ^ rule.match_id) & rule.mask) != 0) continue;
    // One draw per matching rule whether or not an earlier rule fired: the fault pattern then
    // depends only on the seed and the sequence of frames.
    const std::uint64_t r = next_random();
    const double u = static_cast<double>(r >> 11) * (1.0 / 9007199254740992.0);
    if (u >= rule.rate) continue;
    switch (rule.kind) {
      case FaultKind::drop:
        ++stats_.injected[static_cast<std::size_t>(FaultKind::drop)];
        return;
      case FaultKind::corrupt:
        if (frame.len == 0) break;
        {
          const auto bit = static_cast<std::size_t>(next_random() % (8u * frame.len));
          frame.data[bit / 8] = static_cast<std::uint8_t>(frame.data[bit / 8] ^ (1u << (bit % 8)));
        }
        ++stats_.injected[static_cast<std::size_t>(FaultKind::corrupt)];
        break;
      case FaultKind::duplicate:
        duplicate = true;
        ++stats_.injected[static_cast<std::size_t>(FaultKind::duplicate)];
        break;
      case FaultKind::delay:
        ready = add_ns(ready, rule.delay_ns);
        ++stats_.injected[static_cast<std::size_t>(FaultKind::delay)];
        break;
    }
  }
  enqueue(frame, source, ready);
  if (duplicate) enqueue(frame, source, ready);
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

std::size_t BusModel::advance(TimeNs now, BusDelivery* out, std::size_t max) noexcept {
  std::size_t count = 0;
  while (count < max) {
    if (in_flight_) {
      if (!time_reached(now, flight_end_ns_)) break;
      out[count++] = BusDelivery{flight_.frame, flight_.source, flight_end_ns_};
      ++stats_.frames_on_bus;
      const FrameBits b = worst_case_frame_bits(flight_.frame);
      stats_.bits_on_bus += b.arbitration_bits + b.data_bits;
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
      ++stats_.frames_on_bus;
      const FrameBits b = worst_case_frame_bits(e.frame);
      stats_.bits_on_bus += b.arbitration_bits + b.data_bits;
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
