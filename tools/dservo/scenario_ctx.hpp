// The scenario reader's helpers (scenario.cpp, scenario_faults.cpp): each reads one value of a
// YAML node and checks it, or throws ScenarioError "FILE:LINE: FIELD: rule". Internal to the
// scenario reader.
#pragma once

#include <cmath>
#include <optional>
#include <set>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "config.hpp"
#include "dservo/input/input.hpp"
#include "scenario.hpp"

namespace dservo::tools::scenario_detail {

namespace fwr = app::range;  // the firmware configuration's ranges: checked by the reader

inline int line_of(const YAML::Node& n) {
  return n.IsDefined() && n.Mark().line >= 0 ? n.Mark().line + 1 : 1;
}

inline std::string text_of(const YAML::Node& n) {
  if (n.IsScalar()) return input::excerpt(n.Scalar());
  if (n.IsSequence()) return "[...]";
  if (n.IsMap()) return "{...}";
  return "null";
}

struct Ctx {
  std::string file;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& field, const std::string& rule) const {
    // "field = value: why" where the rule quotes the value, else "field: rule".
    const bool quotes_value = rule.rfind("= ", 0) == 0;
    throw ScenarioError(fmt::format("{}:{}: {}{}{}", file, line_of(n), field, quotes_value ? " " : ": ", rule));
  }
  void only(const YAML::Node& map, const std::string& where, const std::set<std::string>& keys) const {
    if (!map.IsMap()) fail(map, where.empty() ? "(file)" : where, "must be a mapping");
    for (const auto& kv : map) {
      const std::string k = kv.first.Scalar();  // key_problem() refused non-scalar keys
      if (!keys.count(k)) {
        std::string allowed;
        for (const auto& a : keys) allowed += (allowed.empty() ? "" : ", ") + a;
        const std::string shown = input::excerpt(k);  // printable: a key may hold any byte
        fail(kv.first, where.empty() ? shown : where + "." + shown, "unknown key (allowed: " + allowed + ")");
      }
    }
  }
  double num(const YAML::Node& map, const std::string& where, const std::string& key, double lo,
             double hi, std::optional<double> dflt, bool open_lo = false, const std::string& why = "") const {
    const YAML::Node n = map[key];
    const std::string field = where.empty() ? key : where + "." + key;
    if (!n) {
      if (dflt) return *dflt;
      fail(map, field, fmt::format("required (allowed: {}{}, {}])", open_lo ? "(" : "[", lo, hi));
    }
    return value(n, field, lo, hi, open_lo, why);
  }
  // One number node (a list element, or the value of a key).
  // `why` says whose range it is, when it is not this file's own ("the firmware's", ...).
  double value(const YAML::Node& n, const std::string& field, double lo, double hi, bool open_lo = false,
               const std::string& why = "") const {
    double v = 0;
    if (!n.IsScalar()) fail(n, field, fmt::format("{} must be a number (allowed: {}{}, {}])", text_of(n), open_lo ? "(" : "[", lo, hi));
    const std::string& t = n.Scalar();
    if (t.size() > 2 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X') && t.size() <= 10 &&
        t.find_first_not_of("0123456789abcdefABCDEF", 2) == std::string::npos) {
      v = static_cast<double>(std::stoull(t.substr(2), nullptr, 16));  // a CAN id, an error code: 0x...
    } else {
      try {
        v = n.as<double>();
      } catch (const YAML::Exception&) {
        fail(n, field, fmt::format("'{}' must be a number (allowed: {}{}, {}])", text_of(n), open_lo ? "(" : "[", lo, hi));
      }
    }
    if (!std::isfinite(v) || v > hi || (open_lo ? v <= lo : v < lo)) {
      fail(n, field, fmt::format("= {}: allowed {}{}, {}]{}", v, open_lo ? "(" : "[", lo, hi, why.empty() ? "" : " (" + why + ")"));
    }
    return v;
  }
  double num(const YAML::Node& map, const std::string& where, const std::string& key, app::Range r,
             std::optional<double> dflt, bool open_lo = false) const {
    return num(map, where, key, r.lo, r.hi, dflt, open_lo, "the firmware configuration's range");
  }
  std::string str(const YAML::Node& map, const std::string& where, const std::string& key,
                  const std::set<std::string>& allowed, std::optional<std::string> dflt) const {
    const YAML::Node n = map[key];
    const std::string field = where.empty() ? key : where + "." + key;
    if (!n) {
      if (dflt) return *dflt;
      fail(map, field, "required");
    }
    std::string a;
    for (const auto& x : allowed) a += (a.empty() ? "" : " | ") + x;
    if (!n.IsScalar()) {
      fail(n, field, allowed.empty() ? "= " + text_of(n) + ": must be a text" : "= " + text_of(n) + ": allowed " + a);
    }
    const std::string v = n.Scalar();
    if (!allowed.empty() && !allowed.count(v)) fail(n, field, "= " + input::excerpt(v) + ": allowed " + a);
    return v;
  }
  bool flag(const YAML::Node& map, const std::string& where, const std::string& key, bool dflt) const {
    const YAML::Node n = map[key];
    if (!n) return dflt;
    try {
      if (n.IsScalar()) return n.as<bool>();
    } catch (const YAML::Exception&) {
    }
    fail(n, where + "." + key, "= " + text_of(n) + ": must be true or false");
  }
};

// The scenario keys of faults and outcomes (scenario_faults.cpp): `faults`, `bus_faults`,
// `bus_fault_seed`, `expect`, and a joint's `limits`.
void read_fault_keys(const Ctx& c, const YAML::Node& root, Scenario& s);
LimitsSpec read_limits(const Ctx& c, const YAML::Node& n, const std::string& where, double q_min_rad,
                       double q_max_rad);

}  // namespace dservo::tools::scenario_detail
