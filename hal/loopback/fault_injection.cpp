// Fault injection of the loopback bus: the rule syntax and the seeded decisions per frame.
#include <cstdlib>
#include <string>

#include "dservo/hal/loopback.h"

namespace dservo::hal {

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

FaultInjector::FaultInjector(const std::array<FaultRule, kMaxFaultRules>& rules, std::size_t count,
                             std::uint64_t seed) noexcept
    : rules_(rules), count_(count > kMaxFaultRules ? kMaxFaultRules : count), rng_(seed) {}

std::uint64_t FaultInjector::next_random() noexcept {
  // splitmix64: small, seedable and identical on every platform (std distributions are not)
  std::uint64_t z = (rng_ += 0x9e3779b97f4a7c15u);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
  return z ^ (z >> 31);
}

FaultDecision FaultInjector::decide(CanFrame& frame) noexcept {
  FaultDecision d;
  for (std::size_t i = 0; i < count_; ++i) {
    const FaultRule& rule = rules_[i];
    if (((frame.id ^ rule.match_id) & rule.mask) != 0) continue;
    // One draw per matching rule whether or not an earlier rule fired: the fault pattern then
    // depends only on the seed and the sequence of frames.
    const std::uint64_t r = next_random();
    const double u = static_cast<double>(r >> 11) * (1.0 / 9007199254740992.0);
    if (u >= rule.rate) continue;
    switch (rule.kind) {
      case FaultKind::drop:
        ++injected_[static_cast<std::size_t>(FaultKind::drop)];
        d.drop = true;
        return d;
      case FaultKind::corrupt:
        if (frame.len == 0) break;
        {
          const auto bit = static_cast<std::size_t>(next_random() % (8u * frame.len));
          frame.data[bit / 8] = static_cast<std::uint8_t>(frame.data[bit / 8] ^ (1u << (bit % 8)));
        }
        ++injected_[static_cast<std::size_t>(FaultKind::corrupt)];
        break;
      case FaultKind::duplicate:
        d.duplicate = true;
        ++injected_[static_cast<std::size_t>(FaultKind::duplicate)];
        break;
      case FaultKind::delay:
        d.delay_ns += rule.delay_ns;
        ++injected_[static_cast<std::size_t>(FaultKind::delay)];
        break;
    }
  }
  return d;
}

}  // namespace dservo::hal
