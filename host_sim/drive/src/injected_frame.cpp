#include "dservo/sim/injected_frame.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>

namespace dservo::sim {
namespace {

bool hex_digit(char c, unsigned& v) {
  if (c >= '0' && c <= '9') {
    v = static_cast<unsigned>(c - '0');
  } else if (c >= 'a' && c <= 'f') {
    v = static_cast<unsigned>(c - 'a' + 10);
  } else if (c >= 'A' && c <= 'F') {
    v = static_cast<unsigned>(c - 'A' + 10);
  } else {
    return false;
  }
  return true;
}

}  // namespace

bool parse_injected_frame(const std::string& text, InjectedFrame& out, std::string& error) {
  const auto colon = text.find(':');
  const auto hash = text.find('#');
  if (colon == std::string::npos || hash == std::string::npos || hash < colon) {
    error = "'" + text + "': must be CYCLE:ID#DATA, e.g. 800:000#8100";
    return false;
  }
  const std::string cycle = text.substr(0, colon);
  const std::string id = text.substr(colon + 1, hash - colon - 1);
  const std::string data = text.substr(hash + 1);
  InjectedFrame f;
  errno = 0;
  char* end = nullptr;
  const unsigned long long c = std::strtoull(cycle.c_str(), &end, 10);
  if (cycle.empty() || cycle[0] == '-' || cycle[0] == '+' || errno != 0 || *end != '\0' ||
      c > 1000000000ull) {
    error = "'" + text + "': cycle = '" + cycle + "' must be an integer in [0, 1e9]";
    return false;
  }
  f.cycle = c;
  unsigned long v = 0;
  bool id_ok = !id.empty() && id.size() <= 3;
  for (char ch : id) {
    unsigned d = 0;
    id_ok = id_ok && hex_digit(ch, d);
    v = v * 16u + d;
  }
  if (!id_ok || v > protocol::kMaxStandardId) {
    error = "'" + text + "': id = '" + id + "' must be a standard id, 1 to 3 hex digits in [000, 7FF]";
    return false;
  }
  f.frame.id = static_cast<std::uint32_t>(v);
  if (data.size() % 2 != 0 || data.size() > 2u * protocol::kClassicMaxLen) {
    error = "'" + text + "': data = '" + data + "' must be 0 to 8 bytes, two hex digits each";
    return false;
  }
  for (std::size_t i = 0; i < data.size(); i += 2) {
    unsigned hi = 0, lo = 0;
    if (!hex_digit(data[i], hi) || !hex_digit(data[i + 1], lo)) {
      error = "'" + text + "': data = '" + data + "' must be 0 to 8 bytes, two hex digits each";
      return false;
    }
    f.frame.data[i / 2] = static_cast<std::uint8_t>(hi * 16u + lo);
  }
  f.frame.len = static_cast<std::uint8_t>(data.size() / 2);
  out = f;
  return true;
}

std::string describe(const InjectedFrame& f) {
  char buf[64];
  int n = std::snprintf(buf, sizeof buf, "%llu:%03X#", static_cast<unsigned long long>(f.cycle),
                        static_cast<unsigned>(f.frame.id));
  for (std::uint8_t i = 0; i < f.frame.len && n > 0 && n < static_cast<int>(sizeof buf) - 2; ++i) {
    n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), "%02X", f.frame.data[i]);
  }
  return buf;
}

}  // namespace dservo::sim
