#include "scenario.hpp"

#include <cmath>
#include <filesystem>
#include <set>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace dservo::tools {
namespace {

struct Ctx {
  std::string file;
  [[noreturn]] void fail(const YAML::Node& n, const std::string& field, const std::string& rule) const {
    const int line = n.Mark().line >= 0 ? n.Mark().line + 1 : 0;
    throw ScenarioError(fmt::format("{}:{}: {}: {}", file, line, field, rule));
  }
  void only(const YAML::Node& map, const std::string& where, const std::set<std::string>& keys) const {
    if (!map.IsMap()) fail(map, where, "must be a mapping");
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      if (!keys.count(k)) {
        std::string allowed;
        for (const auto& a : keys) allowed += (allowed.empty() ? "" : ", ") + a;
        fail(kv.first, where.empty() ? k : where + "." + k, "unknown key (allowed: " + allowed + ")");
      }
    }
  }
  double num(const YAML::Node& map, const std::string& where, const std::string& key, double lo,
             double hi, std::optional<double> dflt, bool open_lo = false) const {
    const YAML::Node n = map[key];
    const std::string field = where.empty() ? key : where + "." + key;
    if (!n) {
      if (dflt) return *dflt;
      fail(map, field, fmt::format("required (allowed: {}{}, {}])", open_lo ? "(" : "[", lo, hi));
    }
    double v = 0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, field, "must be a number");
    }
    if (!std::isfinite(v) || v > hi || (open_lo ? v <= lo : v < lo)) {
      fail(n, field, fmt::format("= {}: allowed {}{}, {}]", v, open_lo ? "(" : "[", lo, hi));
    }
    return v;
  }
  std::string str(const YAML::Node& map, const std::string& where, const std::string& key,
                  const std::set<std::string>& allowed, std::optional<std::string> dflt) const {
    const YAML::Node n = map[key];
    const std::string field = where.empty() ? key : where + "." + key;
    if (!n) {
      if (dflt) return *dflt;
      fail(map, field, "required");
    }
    const std::string v = n.as<std::string>();
    if (!allowed.empty() && !allowed.count(v)) {
      std::string a;
      for (const auto& s : allowed) a += (a.empty() ? "" : " | ") + s;
      fail(n, field, "= " + v + ": allowed " + a);
    }
    return v;
  }
  bool flag(const YAML::Node& map, const std::string& where, const std::string& key, bool dflt) const {
    const YAML::Node n = map[key];
    if (!n) return dflt;
    try {
      return n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(n, where + "." + key, "must be true or false");
    }
  }
};

ControllerSpec read_controller(const Ctx& c, const YAML::Node& n, const std::string& where,
                               const ControllerSpec& base) {
  c.only(n, where, {"scheme", "omega_n_rad_s", "zeta", "T_P_s", "X_R", "X_R_ratio", "T_A_s", "svf",
                    "feedforward", "model_feedforward", "v_max_V", "scalar", "velocity"});
  ControllerSpec s = base;
  s.scheme = static_cast<int>(c.num(n, where, "scheme", 1, 3, base.scheme));
  if (n["scheme"] && n["scheme"].as<double>() != s.scheme) c.fail(n["scheme"], where + ".scheme", "must be 1, 2 or 3");
  s.omega_n_rad_s = c.num(n, where, "omega_n_rad_s", 0, 1e4, base.omega_n_rad_s);
  s.zeta = c.num(n, where, "zeta", 0, 10, base.zeta);
  s.T_P_s = c.num(n, where, "T_P_s", 0, 100, base.T_P_s);
  s.X_R = c.num(n, where, "X_R", 0, 1e12, base.X_R);
  s.X_R_ratio = c.num(n, where, "X_R_ratio", 0, 1e6, base.X_R_ratio);
  s.T_A_s = c.num(n, where, "T_A_s", 0, 100, base.T_A_s);
  if (n["svf"]) {
    const YAML::Node f = n["svf"];
    c.only(f, where + ".svf", {"omega_nf_rad_s", "zeta_f"});
    s.svf_omega_nf_rad_s = c.num(f, where + ".svf", "omega_nf_rad_s", 0, 1e5, std::nullopt, true);
    s.svf_zeta_f = c.num(f, where + ".svf", "zeta_f", 0, 10, 1.0, true);
  }
  s.feedforward = c.flag(n, where, "feedforward", base.feedforward);
  s.model_feedforward = c.flag(n, where, "model_feedforward", base.model_feedforward);
  s.v_max_V = c.num(n, where, "v_max_V", 0, 1e4, base.v_max_V);
  s.scalar = c.str(n, where, "scalar", {"double", "float", "fixed"}, base.scalar);
  s.velocity = c.str(n, where, "velocity", {"measured", "filter"}, base.velocity);
  return s;
}

void check_controller(const Ctx& c, const YAML::Node& at, const std::string& where, const ControllerSpec& s) {
  if (s.scheme == 1 && !(s.T_P_s > 0)) c.fail(at, where + ".T_P_s", "required for scheme 1 (allowed: > T_m)");
  if (s.scheme == 1 && (s.omega_n_rad_s > 0) == (s.zeta > 0)) {
    c.fail(at, where, "scheme 1 takes exactly one of omega_n_rad_s or zeta");
  }
  if (s.scheme != 1 && !(s.omega_n_rad_s > 0)) c.fail(at, where + ".omega_n_rad_s", "required (allowed: > 0)");
  if (s.scheme != 1 && !(s.zeta > 0)) c.fail(at, where + ".zeta", "required (allowed: > 0)");
  if (s.scheme == 3 && (s.X_R > 0) == (s.X_R_ratio > 0)) {
    c.fail(at, where, "scheme 3 takes exactly one of X_R or X_R_ratio (> 1)");
  }
  if (s.scheme == 3 && s.X_R_ratio > 0 && !(s.X_R_ratio > 1)) c.fail(at, where + ".X_R_ratio", "allowed: > 1");
  if ((s.scheme == 3 || s.velocity == "filter") && !(s.svf_omega_nf_rad_s > 0)) {
    c.fail(at, where + ".svf.omega_nf_rad_s", "required for scheme 3 and for velocity: filter (allowed: > 0)");
  }
}

}  // namespace

Scenario load_scenario(const std::string& path) {
  Ctx c{path};
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ScenarioError(path + ": cannot open the scenario file");
  } catch (const YAML::ParserException& e) {
    throw ScenarioError(fmt::format("{}:{}: not valid YAML: {}", path, e.mark.line + 1, e.msg));
  }
  c.only(root, "", {"name", "model", "period_s", "duration_s", "mode", "bus_bitrate", "controller",
                    "joints", "payload_change", "initial_q_rad"});
  Scenario s;
  s.file = path;
  s.dir = std::filesystem::path(path).parent_path().string();
  s.name = c.str(root, "", "name", {}, std::filesystem::path(path).stem().string());
  const std::string model = c.str(root, "", "model", {}, std::nullopt);
  s.model = std::filesystem::path(model).is_absolute() ? model : (std::filesystem::path(s.dir) / model).lexically_normal().string();
  if (!std::filesystem::exists(s.model)) c.fail(root["model"], "model", "no such file: " + s.model);
  s.period_s = c.num(root, "", "period_s", 1e-5, 0.1, 1e-3);
  s.duration_s = c.num(root, "", "duration_s", 0, 3600, std::nullopt, true);
  s.mode = c.str(root, "", "mode", {"lockstep", "realtime"}, std::string("lockstep"));
  s.bus_bitrate = c.num(root, "", "bus_bitrate", 1e4, 1e7, 1e6);
  ControllerSpec base;
  if (root["controller"]) base = read_controller(c, root["controller"], "controller", base);
  const YAML::Node js = root["joints"];
  if (!js || !js.IsSequence() || js.size() == 0) c.fail(root, "joints", "required: a list of at least one joint");
  std::set<int> seen;
  for (std::size_t i = 0; i < js.size(); ++i) {
    const YAML::Node j = js[i];
    const std::string where = fmt::format("joints[{}]", i);
    c.only(j, where, {"joint", "trajectory", "controller"});
    JointSpec spec;
    spec.joint = static_cast<int>(c.num(j, where, "joint", 1, 6, std::nullopt));
    if (!seen.insert(spec.joint).second) c.fail(j["joint"], where + ".joint", "driven twice");
    const YAML::Node t = j["trajectory"];
    if (!t) c.fail(j, where + ".trajectory", "required");
    const std::string tw = where + ".trajectory";
    c.only(t, tw, {"type", "q0_rad", "q1_rad", "t0_s", "duration_s", "cruise_rad_s"});
    spec.trajectory.type = c.str(t, tw, "type", {"quintic", "trapezoid"}, std::string("quintic"));
    spec.trajectory.q0_rad = c.num(t, tw, "q0_rad", -100, 100, std::nullopt);
    spec.trajectory.q1_rad = c.num(t, tw, "q1_rad", -100, 100, std::nullopt);
    spec.trajectory.t0_s = c.num(t, tw, "t0_s", 0, 3600, 0.0);
    spec.trajectory.duration_s = c.num(t, tw, "duration_s", 0, 3600, std::nullopt, true);
    if (spec.trajectory.type == "trapezoid") {
      spec.trajectory.cruise_rad_s = c.num(t, tw, "cruise_rad_s", 0, 100, std::nullopt, true);
      const double dq = std::fabs(spec.trajectory.q1_rad - spec.trajectory.q0_rad) / spec.trajectory.duration_s;
      if (dq > 0 && (!(spec.trajectory.cruise_rad_s > dq) || spec.trajectory.cruise_rad_s > 2 * dq)) {
        c.fail(t["cruise_rad_s"], tw + ".cruise_rad_s",
               fmt::format("= {}: allowed ({}, {}] for this move", spec.trajectory.cruise_rad_s, dq, 2 * dq));
      }
    }
    spec.controller = j["controller"] ? read_controller(c, j["controller"], where + ".controller", base) : base;
    check_controller(c, j["controller"] ? j["controller"] : j, where + ".controller", spec.controller);
    s.joints.push_back(spec);
  }
  if (root["payload_change"]) {
    const YAML::Node p = root["payload_change"];
    c.only(p, "payload_change", {"time_s", "mass_kg"});
    s.has_payload_change = true;
    s.payload_change_time_s = c.num(p, "payload_change", "time_s", 0, s.duration_s, std::nullopt);
    s.payload_change_mass_kg = c.num(p, "payload_change", "mass_kg", 0, 1000, std::nullopt);
  }
  if (root["initial_q_rad"]) {
    const YAML::Node q = root["initial_q_rad"];
    if (!q.IsSequence()) c.fail(q, "initial_q_rad", "must be a list of joint angles, rad");
    for (std::size_t i = 0; i < q.size(); ++i) {
      try {
        s.initial_q_rad.push_back(q[i].as<double>());
      } catch (const YAML::Exception&) {
        c.fail(q[i], fmt::format("initial_q_rad[{}]", i), "must be a number (rad)");
      }
    }
  }
  return s;
}

}  // namespace dservo::tools
