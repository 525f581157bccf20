#include "dservo/sim/sim_fault.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>

namespace dservo::sim {
namespace {

struct KindInfo {
  const char* name;
  SimFaultKind kind;
  std::set<std::string> keys;  // besides joint and cycle
};

const KindInfo kKinds[] = {
    {"frozen_encoder", SimFaultKind::kFrozenEncoder, {"cycles"}},
    {"jump_encoder", SimFaultKind::kJumpEncoder, {"rad"}},
    {"stall", SimFaultKind::kStall, {}},
    {"drive_fault", SimFaultKind::kDriveFault, {"code"}},
    {"drive_reset", SimFaultKind::kDriveReset, {}},
};

bool parse_uint(const std::string& s, std::uint64_t lo, std::uint64_t hi, std::uint64_t& out) {
  if (s.empty() || s[0] == '-' || s[0] == '+') return false;
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 0);  // 0x... accepted
  if (errno != 0 || end == s.c_str() || *end != '\0' || v < lo || v > hi) return false;
  out = v;
  return true;
}

}  // namespace

bool parse_sim_fault(const std::string& text, SimFault& out, std::string& error) {
  const auto colon = text.find(':');
  const std::string name = text.substr(0, colon);
  const KindInfo* info = nullptr;
  for (const KindInfo& k : kKinds) {
    if (name == k.name) info = &k;
  }
  if (info == nullptr) {
    error = "'" + text +
            "': the kind must be one of frozen_encoder, jump_encoder, stall, drive_fault, "
            "drive_reset";
    return false;
  }
  std::map<std::string, std::string> kv;
  if (colon != std::string::npos) {
    std::stringstream ss(text.substr(colon + 1));
    std::string item;
    while (std::getline(ss, item, ',')) {
      const auto eq = item.find('=');
      const std::string key = item.substr(0, eq);
      if (eq == std::string::npos || key.empty()) {
        error = "'" + text + "': '" + item + "' is not key=value";
        return false;
      }
      if (key != "joint" && key != "cycle" && info->keys.count(key) == 0) {
        error = "'" + text + "': unknown key '" + key + "' for " + name;
        return false;
      }
      if (!kv.emplace(key, item.substr(eq + 1)).second) {
        error = "'" + text + "': key '" + key + "' given twice";
        return false;
      }
    }
  }
  std::set<std::string> needed = info->keys;
  needed.insert("joint");
  needed.insert("cycle");
  for (const std::string& k : needed) {
    if (kv.count(k) == 0) {
      error = "'" + text + "': " + name + " needs '" + k + "='";
      return false;
    }
  }
  SimFault f;
  f.kind = info->kind;
  std::uint64_t v = 0;
  if (!parse_uint(kv["joint"], 1, 6, v)) {
    error = "'" + text + "': joint = '" + kv["joint"] + "' must be an integer in [1, 6]";
    return false;
  }
  f.joint = static_cast<int>(v);
  if (!parse_uint(kv["cycle"], 0, 1000000000ull, f.cycle)) {
    error = "'" + text + "': cycle = '" + kv["cycle"] + "' must be an integer in [0, 1e9]";
    return false;
  }
  if (kv.count("cycles") != 0 && !parse_uint(kv["cycles"], 1, 1000000000ull, f.cycles)) {
    error = "'" + text + "': cycles = '" + kv["cycles"] + "' must be an integer in [1, 1e9]";
    return false;
  }
  if (kv.count("code") != 0) {
    if (!parse_uint(kv["code"], 0x1000, 0xFFFF, v)) {
      error = "'" + text + "': code = '" + kv["code"] +
              "' must be a CiA 301 error code in [0x1000, 0xFFFF]";
      return false;
    }
    f.error_code = static_cast<std::uint16_t>(v);
  }
  if (kv.count("rad") != 0) {
    const std::string& s = kv["rad"];
    char* end = nullptr;
    const double x = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0' || !std::isfinite(x) || x == 0.0 || std::fabs(x) > 100.0) {
      error = "'" + text + "': rad = '" + s + "' must be a non-zero number in [-100, 100] rad";
      return false;
    }
    f.jump_rad = x;
  }
  out = f;
  return true;
}

std::string describe(const SimFault& f) {
  std::ostringstream o;
  const char* name = "";
  for (const KindInfo& k : kKinds) {
    if (k.kind == f.kind) name = k.name;
  }
  o << name << ":joint=" << f.joint << ",cycle=" << f.cycle;
  if (f.kind == SimFaultKind::kFrozenEncoder) o << ",cycles=" << f.cycles;
  if (f.kind == SimFaultKind::kJumpEncoder) o << ",rad=" << f.jump_rad;
  if (f.kind == SimFaultKind::kDriveFault) {
    o << ",code=0x" << std::hex << std::uppercase << f.error_code;
  }
  return o.str();
}

}  // namespace dservo::sim
