// The scenario keys of fault scenarios: the simulator's injections (`faults:`, and frames it
// puts on the bus for another node, `inject_frames:`), the loopback
// bus's (`bus_faults:`, `bus_fault_seed:`), the outcome a scenario declares (`expect:`) and a
// joint's narrowed limits (`joints[i].limits:`). Same rules as the rest of the reader: every
// value checked where it is read, every refusal "FILE:LINE: FIELD: rule".
#include <cmath>
#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "dservo/hal/loopback.h"
#include "dservo/protocol/frame.hpp"
#include "scenario_ctx.hpp"

namespace dservo::tools {

const std::vector<SimFaultKind>& sim_fault_kinds() {
  // The value of the option: "SIM_KIND:SIM_NAME=V,..." (dservo-sim run --help, --inject-fault).
  static const SimFaultField kJoint{"joint", "joint", 1, 6, true, false, true};
  static const SimFaultField kCycle{"cycle", "cycle", 0, 0, true, true, false};
  static const std::vector<SimFaultKind> kinds = {
      {"frozen_encoder", "--inject-fault", "frozen_encoder", {kJoint, kCycle, {"cycles", "cycles", 1, 1e6, true, false, false}},
       "the joint's encoder repeats one reading for `cycles` cycles from `cycle` on"},
      {"jumping_encoder", "--inject-fault", "jump_encoder", {kJoint, kCycle, {"jump_rad", "rad", -10, 10, false, false, false}},
       "the joint's encoder reads `jump_rad` (joint side) off from cycle `cycle` on"},
      {"stall", "--inject-fault", "stall", {kJoint, kCycle}, "the joint's motor is blocked mechanically from `cycle` on"},
      {"drive_fault", "--inject-fault", "drive_fault", {kJoint, kCycle, {"error_code", "code", 0x1000, 0xFFFF, true, false, false}},
       "the joint's drive goes to Fault with 0x603F = `error_code` in cycle `cycle`"},
      {"drive_reset", "--inject-fault", "drive_reset", {kJoint, kCycle}, "the joint's drive resets (boots again) in cycle `cycle`"},
  };
  return kinds;
}

namespace scenario_detail {
namespace {

// One entry of `faults.KEY`: a mapping of exactly the kind's fields.
SimFaultSpec read_sim_fault(const Ctx& c, const YAML::Node& n, const std::string& where, const SimFaultKind& k,
                            const Scenario& s) {
  std::set<std::string> names;
  for (const SimFaultField& f : k.fields) names.insert(f.name);
  c.only(n, where, names);
  SimFaultSpec spec;
  spec.key = k.key;
  spec.option = k.option;
  spec.line = line_of(n);
  for (const SimFaultField& f : k.fields) {
    const double hi = f.is_cycle ? static_cast<double>(s.cycles() - 1) : f.hi;
    const std::string why = f.is_cycle ? fmt::format("a cycle of this run: duration_s / period_s = {} cycles", s.cycles()) : "";
    const double v = c.num(n, where, f.name, f.lo, hi, std::nullopt, false, why);
    if (f.integer && v != std::floor(v)) c.fail(n[f.name], where + "." + f.name, fmt::format("= {}: must be a whole number", v));
    if (f.is_joint && !s.drives(static_cast<int>(v))) {
      c.fail(n[f.name], where + "." + f.name, fmt::format("= {}: not a driven joint of this scenario (joints:)", v));
    }
    spec.value += (spec.value.empty() ? std::string(k.sim_kind) + ":" : std::string(",")) + f.sim_name + "=" +
                  (f.integer ? fmt::format("{}", static_cast<long long>(v)) : fmt::format("{:.17g}", v));
  }
  return spec;
}

void read_sim_faults(const Ctx& c, const YAML::Node& m, Scenario& s) {
  std::set<std::string> keys;
  for (const SimFaultKind& k : sim_fault_kinds()) keys.insert(k.key);
  c.only(m, "faults", keys);
  for (const SimFaultKind& k : sim_fault_kinds()) {
    const YAML::Node v = m[k.key];
    if (!v) continue;
    const std::string where = std::string("faults.") + k.key;
    if (v.IsSequence()) {
      if (v.size() == 0) c.fail(v, where, "an empty list (give one mapping or a list of mappings)");
      for (std::size_t i = 0; i < v.size(); ++i) s.sim_faults.push_back(read_sim_fault(c, v[i], fmt::format("{}[{}]", where, i), k, s));
    } else {
      s.sim_faults.push_back(read_sim_fault(c, v, where, k, s));
    }
  }
}

// A CAN identifier, a mask, or a count given as a YAML number (0x... is fine).
unsigned long whole(const Ctx& c, const YAML::Node& map, const std::string& where, const std::string& key, double lo,
                    double hi) {
  const double v = c.num(map, where, key, lo, hi, std::nullopt);
  if (v != std::floor(v)) c.fail(map[key], where + "." + key, fmt::format("= {}: must be a whole number", v));
  return static_cast<unsigned long>(v);
}

BusFaultSpec read_bus_fault(const Ctx& c, const YAML::Node& n, const std::string& where, const Scenario& s) {
  namespace dp = dservo::protocol;
  c.only(n, where, {"kind", "rate", "frame", "joint", "id", "mask", "us", "ms"});
  const std::string kind = c.str(n, where, "kind", {"drop", "corrupt", "duplicate", "delay"}, std::nullopt);
  const double rate = c.num(n, where, "rate", 0, 1, std::nullopt);
  unsigned long id = 0, mask = 0x7FF;
  if (n["frame"] && n["id"]) c.fail(n["id"], where + ".id", "give either frame (with joint) or id (with mask), not both");
  if (n["frame"]) {
    // The cyclic frames by name: SYNC, or a drive's TPDO1/TPDO2/RPDO1 (every drive without joint).
    const std::string frame = c.str(n, where, "frame", {"sync", "tpdo1", "tpdo2", "rpdo1"}, std::nullopt);
    if (n["mask"]) c.fail(n["mask"], where + ".mask", "a named frame sets its own mask (use id and mask instead)");
    if (frame == "sync") {
      if (n["joint"]) c.fail(n["joint"], where + ".joint", "SYNC is broadcast: no joint");
      id = dp::kSyncCobId;
    } else {
      const dp::FunctionCode fc =
          frame == "tpdo1" ? dp::FunctionCode::kTpdo1 : frame == "tpdo2" ? dp::FunctionCode::kTpdo2 : dp::FunctionCode::kRpdo1;
      if (n["joint"]) {
        const unsigned long j = whole(c, n, where, "joint", 1, 6);
        if (!s.drives(static_cast<int>(j))) c.fail(n["joint"], where + ".joint", fmt::format("= {}: not a driven joint of this scenario (joints:)", j));
        id = dp::cob_id(fc, static_cast<uint8_t>(j));  // the drive of joint j is node j
      } else {
        id = static_cast<unsigned long>(fc);
        mask = 0x7F8;  // nodes 0..7: every drive of an arm
      }
    }
  } else if (n["id"]) {
    if (n["joint"]) c.fail(n["joint"], where + ".joint", "joint goes with frame, not with id");
    id = whole(c, n, where, "id", 0, 0x1FFFFFFF);
    mask = n["mask"] ? whole(c, n, where, "mask", 0, 0x1FFFFFFF) : (id > 0x7FF ? 0x1FFFFFFFul : 0x7FFul);
  } else {
    c.fail(n, where, "required: frame (sync | tpdo1 | tpdo2 | rpdo1, with joint or for every drive) or id (with mask)");
  }
  std::string rule = fmt::format("{}:rate={:.17g},id=0x{:X},mask=0x{:X}", kind, rate, id, mask);
  if (n["us"] && n["ms"]) c.fail(n["ms"], where + ".ms", "give us or ms, not both");
  if (kind == "delay") {
    if (!n["us"] && !n["ms"]) c.fail(n, where, "delay needs us or ms (how long the frame is held back)");
    rule += n["us"] ? fmt::format(",us={}", whole(c, n, where, "us", 1, 1e8)) : fmt::format(",ms={}", whole(c, n, where, "ms", 1, 1e5));
  } else if (n["us"] || n["ms"]) {
    c.fail(n["us"] ? n["us"] : n["ms"], where + (n["us"] ? ".us" : ".ms"), "only a delay has a duration");
  }
  // The broker's own reader is the last word (as the firmware's is for its configuration).
  hal::FaultRule parsed;
  std::string error;
  if (!hal::parse_fault_rule(rule, parsed, error)) c.fail(n, where, "the loopback bus refuses the rule " + rule + ": " + error);
  return BusFaultSpec{rule, line_of(n)};
}

// The identifiers the simulator sends itself: a copy from elsewhere would pass for its own.
bool sent_by_simulator(unsigned long id, const Scenario& s) {
  namespace dp = dservo::protocol;
  if (id == dp::kSyncCobId) return true;
  dp::CobIdParts p;
  if (!dp::split_cob_id(static_cast<uint32_t>(id), p) || p.node_id < 1 || p.node_id > 6 || !s.drives(p.node_id)) return false;
  return p.function == dp::FunctionCode::kEmcy || p.function == dp::FunctionCode::kTpdo1 ||
         p.function == dp::FunctionCode::kTpdo2 || p.function == dp::FunctionCode::kSdoTx ||
         p.function == dp::FunctionCode::kHeartbeat;
}

// One entry of `inject_frames`: {cycle, id, data}, a frame another node sends, which the
// simulator puts on the bus at that SYNC cycle (`dservo-sim run --inject-frame CYCLE:ID#DATA`).
SimFaultSpec read_injected_frame(const Ctx& c, const YAML::Node& n, const std::string& where, const Scenario& s) {
  c.only(n, where, {"cycle", "id", "data"});
  const double hi = static_cast<double>(s.cycles() - 1);
  const double cycle = c.num(n, where, "cycle", 0, hi, std::nullopt, false,
                             fmt::format("a cycle of this run: duration_s / period_s = {} cycles", s.cycles()));
  if (cycle != std::floor(cycle)) c.fail(n["cycle"], where + ".cycle", fmt::format("= {}: must be a whole number", cycle));
  const unsigned long id = whole(c, n, where, "id", 0, 0x7FF);
  if (sent_by_simulator(id, s)) {
    c.fail(n["id"], where + ".id",
           fmt::format("= 0x{:03X}: the simulator sends this identifier itself (SYNC, or a drive's EMCY, TPDO, SDO answer or heartbeat)", id));
  }
  const YAML::Node d = n["data"];
  if (!d) c.fail(n, where + ".data", "required: a list of 0 to 8 bytes, each in [0, 255] (e.g. [0x81, 0x00])");
  if (!d.IsSequence() || d.size() > 8) c.fail(d, where + ".data", "must be a list of 0 to 8 bytes, each in [0, 255]");
  std::string value = fmt::format("{}:{:03X}#", static_cast<long long>(cycle), id);
  for (std::size_t i = 0; i < d.size(); ++i) {
    const std::string field = fmt::format("{}.data[{}]", where, i);
    const double b = c.value(d[i], field, 0, 255);
    if (b != std::floor(b)) c.fail(d[i], field, fmt::format("= {}: must be a whole number", b));
    value += fmt::format("{:02X}", static_cast<unsigned>(b));
  }
  return SimFaultSpec{"inject_frames", "--inject-frame", value, line_of(n)};
}

void read_expect(const Ctx& c, const YAML::Node& e, Scenario& s) {
  c.only(e, "expect", {"faults", "late_commands_max", "missed_cycles_max"});
  const double late = c.num(e, "expect", "late_commands_max", 0, 1e9, 0.0);
  const double missed = c.num(e, "expect", "missed_cycles_max", 0, 1e9, 0.0);
  if (late != std::floor(late)) c.fail(e["late_commands_max"], "expect.late_commands_max", "must be a whole number");
  if (missed != std::floor(missed)) c.fail(e["missed_cycles_max"], "expect.missed_cycles_max", "must be a whole number");
  s.expect.late_commands_max = static_cast<long>(late);
  s.expect.missed_cycles_max = static_cast<long>(missed);
  const YAML::Node fs = e["faults"];
  if (!fs) return;
  if (!fs.IsSequence()) c.fail(fs, "expect.faults", "must be a list of {joint, kind, cycle: [first, last]}");
  for (std::size_t i = 0; i < fs.size(); ++i) {
    const YAML::Node f = fs[i];
    const std::string where = fmt::format("expect.faults[{}]", i);
    c.only(f, where, {"joint", "kind", "cycle"});
    ExpectedFault x;
    x.line = line_of(f);
    const double j = c.num(f, where, "joint", 1, 6, std::nullopt);
    if (j != std::floor(j) || !s.drives(static_cast<int>(j))) {
      c.fail(f["joint"], where + ".joint", fmt::format("= {}: not a driven joint of this scenario (joints:)", j));
    }
    x.joint = static_cast<int>(j);
    // The kind as the joint's summary names it; a list: any one of them.
    const YAML::Node k = f["kind"];
    if (!k) c.fail(f, where + ".kind", "required: a fault kind (as fw*-summary.json names it) or a list of them");
    std::vector<YAML::Node> names;
    if (k.IsSequence()) {
      if (k.size() == 0) c.fail(k, where + ".kind", "an empty list");
      for (std::size_t n = 0; n < k.size(); ++n) names.push_back(k[n]);
    } else {
      names.push_back(k);
    }
    for (const YAML::Node& n : names) {
      const std::string name = n.IsScalar() ? n.Scalar() : std::string();
      const bool ok = !name.empty() && name.size() <= 64 && name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_") == std::string::npos;
      if (!ok) c.fail(n, where + ".kind", "= " + text_of(n) + ": a fault kind is a name of a-z, 0-9 and _ (as fw*-summary.json names it)");
      x.kinds.push_back(name);
    }
    const YAML::Node w = f["cycle"];
    if (!w || !w.IsSequence() || w.size() != 2) {
      c.fail(w ? w : f, where + ".cycle", "required: [first, last], the cycles in which the fault must first fire");
    }
    const double hi = static_cast<double>(s.cycles());
    const std::string why = fmt::format("the run's cycles: duration_s / period_s = {}", s.cycles());
    const double lo_c = c.value(w[0], where + ".cycle[0]", 0, hi, false, why);
    const double hi_c = c.value(w[1], where + ".cycle[1]", 0, hi, false, why);
    if (lo_c != std::floor(lo_c)) c.fail(w[0], where + ".cycle[0]", "must be a whole cycle number");
    if (hi_c != std::floor(hi_c)) c.fail(w[1], where + ".cycle[1]", "must be a whole cycle number");
    if (hi_c < lo_c) c.fail(w, where + ".cycle", fmt::format("= [{}, {}]: the last cycle is before the first", lo_c, hi_c));
    x.first_cycle = static_cast<long>(lo_c);
    x.last_cycle = static_cast<long>(hi_c);
    s.expect.faults.push_back(x);
  }
}

}  // namespace

LimitsSpec read_limits(const Ctx& c, const YAML::Node& n, const std::string& where, double q_min_rad,
                       double q_max_rad) {
  c.only(n, where, {"q_min_rad", "q_max_rad", "qdot_max_rad_s"});
  LimitsSpec l;
  const std::string model = "inside the model's joint limits";
  if (n["q_min_rad"]) l.q_min_rad = c.num(n, where, "q_min_rad", q_min_rad, q_max_rad, std::nullopt, false, model);
  if (n["q_max_rad"]) l.q_max_rad = c.num(n, where, "q_max_rad", q_min_rad, q_max_rad, std::nullopt, false, model);
  if (n["qdot_max_rad_s"]) l.qdot_max_rad_s = c.num(n, where, "qdot_max_rad_s", fwr::kSpeedLimit_rad_s, std::nullopt);
  if (l.q_min_rad.value_or(q_min_rad) >= l.q_max_rad.value_or(q_max_rad)) {
    c.fail(n, where, fmt::format("q_min_rad = {} is not below q_max_rad = {}", l.q_min_rad.value_or(q_min_rad), l.q_max_rad.value_or(q_max_rad)));
  }
  return l;
}

void read_fault_keys(const Ctx& c, const YAML::Node& root, Scenario& s) {
  if (root["faults"]) read_sim_faults(c, root["faults"], s);
  if (const YAML::Node b = root["bus_faults"]) {
    if (!b.IsSequence() || b.size() == 0) c.fail(b, "bus_faults", "must be a list of {kind, rate, frame | id, ...}");
    if (b.size() > hal::kMaxFaultRules) {
      c.fail(b, "bus_faults", fmt::format("has {} rules; the loopback bus takes at most {}", b.size(), hal::kMaxFaultRules));
    }
    for (std::size_t i = 0; i < b.size(); ++i) s.bus_faults.push_back(read_bus_fault(c, b[i], fmt::format("bus_faults[{}]", i), s));
  }
  if (root["bus_fault_seed"]) {
    const double seed = c.num(root, "", "bus_fault_seed", 0, 9007199254740992.0, std::nullopt);
    if (seed != std::floor(seed)) c.fail(root["bus_fault_seed"], "bus_fault_seed", "must be a whole number");
    s.bus_fault_seed = static_cast<unsigned long long>(seed);
  }
  if (root["expect"]) read_expect(c, root["expect"], s);
  if (const YAML::Node f = root["inject_frames"]) {
    if (!f.IsSequence() || f.size() == 0) c.fail(f, "inject_frames", "must be a list of {cycle, id, data}");
    if (f.size() > 16) c.fail(f, "inject_frames", fmt::format("has {} frames; at most 16", f.size()));
    for (std::size_t i = 0; i < f.size(); ++i) s.sim_faults.push_back(read_injected_frame(c, f[i], fmt::format("inject_frames[{}]", i), s));
  }
}

}  // namespace scenario_detail
}  // namespace dservo::tools
