#include "scenario.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <set>
#include <system_error>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "config.hpp"
#include "scenario_ctx.hpp"
#include "dservo/input/input.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace dservo::tools {
namespace {

using namespace scenario_detail;

ControllerSpec read_controller(const Ctx& c, const YAML::Node& n, const std::string& where,
                               const ControllerSpec& base) {
  c.only(n, where, {"scheme", "omega_n_rad_s", "zeta", "T_P_s", "X_R", "X_R_ratio", "T_A_s", "svf",
                    "feedforward", "model_feedforward", "v_max_V", "scalar", "velocity"});
  ControllerSpec s = base;
  const double scheme = c.num(n, where, "scheme", 1, 3, base.scheme);
  if (scheme != std::floor(scheme)) c.fail(n["scheme"], where + ".scheme", "must be 1, 2 or 3");
  s.scheme = static_cast<int>(scheme);
  s.omega_n_rad_s = c.num(n, where, "omega_n_rad_s", fwr::kOmegaN_rad_s, base.omega_n_rad_s);
  s.zeta = c.num(n, where, "zeta", fwr::kZeta, base.zeta);
  s.T_P_s = c.num(n, where, "T_P_s", fwr::kDesignTime_s, base.T_P_s);
  s.X_R = c.num(n, where, "X_R", fwr::kXR, base.X_R);
  s.X_R_ratio = c.num(n, where, "X_R_ratio", 0, 1e6, base.X_R_ratio);
  s.T_A_s = c.num(n, where, "T_A_s", fwr::kDesignTime_s, base.T_A_s);
  if (n["svf"]) {
    const YAML::Node f = n["svf"];
    c.only(f, where + ".svf", {"omega_nf_rad_s", "zeta_f"});
    s.svf_omega_nf_rad_s = c.num(f, where + ".svf", "omega_nf_rad_s", fwr::kFilterOmega_rad_s, std::nullopt);
    s.svf_zeta_f = c.num(f, where + ".svf", "zeta_f", fwr::kFilterZeta, 1.0);
  }
  s.feedforward = c.flag(n, where, "feedforward", base.feedforward);
  s.model_feedforward = c.flag(n, where, "model_feedforward", base.model_feedforward);
  s.v_max_V = c.num(n, where, "v_max_V", 0, fwr::kVoltageLimit_V.hi, base.v_max_V);
  if (n["v_max_V"] && s.v_max_V < fwr::kVoltageLimit_V.lo) {
    c.fail(n["v_max_V"], where + ".v_max_V", fmt::format("= {}: allowed [{}, {}] V, or omit it for the amplifier's limit", s.v_max_V, fwr::kVoltageLimit_V.lo, fwr::kVoltageLimit_V.hi));
  }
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

long Scenario::cycles() const { return std::lround(duration_s / period_s); }

bool Scenario::drives(int joint) const {
  for (const JointSpec& j : joints) {
    if (j.joint == joint) return true;
  }
  return false;
}

double firmware_speed_limit_rad_s(const TrajectorySpec& t) {
  const double dq = std::fabs(t.q1_rad - t.q0_rad);
  const double peak = t.type == "trapezoid" ? t.cruise_rad_s : 15.0 / 8.0 * dq / t.duration_s;
  return std::fmax(1.0, 2.0 * peak);
}

namespace {

Scenario read_scenario(const Ctx& c, const YAML::Node& root) {
  const std::string& path = c.file;
  const input::KeyProblem kp = input::key_problem(root);
  if (kp.found) throw ScenarioError(fmt::format("{}:{}: {}: {}", path, kp.line, kp.field, kp.what));
  c.only(root, "", {"name", "model", "period_s", "duration_s", "mode", "bus_bitrate", "controller",
                    "joints", "payload_change", "initial_q_rad", "faults", "bus_faults", "bus_fault_seed",
                    "expect", "cycle_deadline_ms", "inject_frames"});
  Scenario s;
  s.file = path;
  s.dir = std::filesystem::path(path).parent_path().string();
  s.name = c.str(root, "", "name", {}, std::filesystem::path(path).stem().string());
  // The name goes into file names, the generated firmware configurations and the terminal:
  // printable ASCII only (no control byte, no NUL that would cut a path).
  const bool printable = std::all_of(s.name.begin(), s.name.end(), [](char ch) {
    const auto u = static_cast<unsigned char>(ch);
    return u >= 0x20 && u < 0x7F;
  });
  if (s.name.empty() || s.name.size() > 100 || !printable || s.name.find_first_of("/\\") != std::string::npos ||
      s.name == "." || s.name == "..") {
    c.fail(root["name"], "name", "= '" + input::excerpt(s.name) + "': must be 1 to 100 printable ASCII characters, no '/' or '\\' (it names the run's folder and files)");
  }
  const std::string model = c.str(root, "", "model", {}, std::nullopt);
  s.model = std::filesystem::path(model).is_absolute() ? model : (std::filesystem::path(s.dir) / model).lexically_normal().string();
  std::error_code ec;
  const auto st = std::filesystem::status(s.model, ec);
  if (ec || !std::filesystem::exists(st)) {
    c.fail(root["model"], "model", "no such file: " + input::excerpt(s.model, 200) + (ec && ec != std::errc::no_such_file_or_directory ? " (" + ec.message() + ")" : ""));
  }
  if (std::filesystem::is_directory(st)) c.fail(root["model"], "model", input::excerpt(s.model, 200) + " is a directory, not a model file");
  sim::ArmModel arm;
  try {
    arm = sim::load_model_file(s.model);
  } catch (const sim::ModelError& e) {
    c.fail(root["model"], "model", std::string("the model file is refused: ") + e.what());
  }
  s.model_dof = arm.dof();
  // The period of the firmware (its configuration reader's range) and of the simulator.
  s.period_s = c.num(root, "", "period_s", fwr::kPeriod_s, 1e-3);
  if (std::fabs(s.period_s * 1e6 - std::round(s.period_s * 1e6)) > 1e-6) {
    c.fail(root["period_s"], "period_s", fmt::format("= {}: must be a whole number of microseconds", s.period_s));
  }
  s.duration_s = c.num(root, "", "duration_s", 0, 3600, std::nullopt, true);
  if (s.duration_s < s.period_s) {
    c.fail(root["duration_s"], "duration_s", fmt::format("= {}: shorter than one period ({} s)", s.duration_s, s.period_s));
  }
  s.mode = c.str(root, "", "mode", {"lockstep", "realtime"}, std::string("lockstep"));
  s.bus_bitrate = c.num(root, "", "bus_bitrate", 1e4, 1e7, 1e6);
  ControllerSpec base;
  if (root["controller"]) base = read_controller(c, root["controller"], "controller", base);
  const YAML::Node js = root["joints"];
  if (!js || !js.IsSequence() || js.size() == 0) c.fail(js ? js : root, "joints", "required: a list of at least one joint");
  std::set<int> seen;
  for (std::size_t i = 0; i < js.size(); ++i) {
    const YAML::Node j = js[i];
    const std::string where = fmt::format("joints[{}]", i);
    c.only(j, where, {"joint", "trajectory", "controller", "limits"});
    JointSpec spec;
    const double jn = c.num(j, where, "joint", 1, std::min(6, s.model_dof), std::nullopt);
    if (jn != std::floor(jn)) c.fail(j["joint"], where + ".joint", fmt::format("= {}: must be a whole joint number 1..{}", jn, s.model_dof));
    spec.joint = static_cast<int>(jn);
    if (!seen.insert(spec.joint).second) c.fail(j["joint"], where + ".joint", "driven twice");
    const sim::Joint& mj = arm.joints[static_cast<std::size_t>(spec.joint - 1)];
    const YAML::Node t = j["trajectory"];
    if (!t) c.fail(j, where + ".trajectory", "required");
    const std::string tw = where + ".trajectory";
    c.only(t, tw, {"type", "q0_rad", "q1_rad", "t0_s", "duration_s", "cruise_rad_s"});
    spec.trajectory.type = c.str(t, tw, "type", {"quintic", "trapezoid"}, std::string("quintic"));
    // Targets inside the model's joint limits (the firmware faults outside them).
    const std::string limits = fmt::format("joint {}'s limits in the model", spec.joint);
    spec.trajectory.q0_rad = c.num(t, tw, "q0_rad", mj.q_min_rad, mj.q_max_rad, std::nullopt, false, limits);
    spec.trajectory.q1_rad = c.num(t, tw, "q1_rad", mj.q_min_rad, mj.q_max_rad, std::nullopt, false, limits);
    spec.trajectory.t0_s = c.num(t, tw, "t0_s", 0, std::min(3600.0, fwr::kTrajectoryStart_s.hi), 0.0);
    spec.trajectory.duration_s = c.num(t, tw, "duration_s", fwr::kTrajectoryDuration_s.lo, std::min(3600.0, fwr::kTrajectoryDuration_s.hi),
                                       std::nullopt, false, "the firmware configuration's range");
    if (spec.trajectory.type == "trapezoid") {
      spec.trajectory.cruise_rad_s = c.num(t, tw, "cruise_rad_s", 0, std::min(100.0, fwr::kCruise_rad_s.hi), std::nullopt, true);
      const double dq = std::fabs(spec.trajectory.q1_rad - spec.trajectory.q0_rad) / spec.trajectory.duration_s;
      if (dq > 0 && (!(spec.trajectory.cruise_rad_s > dq) || spec.trajectory.cruise_rad_s > 2 * dq)) {
        c.fail(t["cruise_rad_s"], tw + ".cruise_rad_s",
               fmt::format("= {}: allowed ({}, {}] for this move", spec.trajectory.cruise_rad_s, dq, 2 * dq));
      }
    }
    // The speed limit the firmware will watch must be one its configuration accepts.
    const double qdot_max = firmware_speed_limit_rad_s(spec.trajectory);
    if (!fwr::kSpeedLimit_rad_s.contains(qdot_max)) {
      c.fail(t["duration_s"], tw + ".duration_s",
             fmt::format("= {}: the move needs a speed limit of {:g} rad/s, beyond the firmware's [{}, {}] rad/s; make the move longer or shorter in angle",
                         spec.trajectory.duration_s, qdot_max, fwr::kSpeedLimit_rad_s.lo, fwr::kSpeedLimit_rad_s.hi));
    }
    trajectory::Status ts;
    if (spec.trajectory.type == "trapezoid") {
      trajectory::Trapezoid<double> tr;
      ts = trajectory::Trapezoid<double>::make(spec.trajectory.q0_rad, spec.trajectory.q1_rad, spec.trajectory.t0_s,
                                               spec.trajectory.duration_s, spec.trajectory.cruise_rad_s, tr);
    } else {
      trajectory::Quintic<double> q;
      ts = trajectory::Quintic<double>::make(spec.trajectory.q0_rad, spec.trajectory.q1_rad, spec.trajectory.t0_s,
                                             spec.trajectory.duration_s, q);
    }
    if (ts != trajectory::Status::kOk) c.fail(t, tw, fmt::format("refused by the trajectory generator (status {})", static_cast<int>(ts)));
    spec.controller = j["controller"] ? read_controller(c, j["controller"], where + ".controller", base) : base;
    check_controller(c, j["controller"] ? j["controller"] : j, where + ".controller", spec.controller);
    if (j["limits"]) spec.limits = read_limits(c, j["limits"], where + ".limits", mj.q_min_rad, mj.q_max_rad);
    s.joints.push_back(spec);
    s.joint_lines.push_back(line_of(j));
  }
  if (root["payload_change"]) {
    const YAML::Node p = root["payload_change"];
    c.only(p, "payload_change", {"time_s", "mass_kg"});
    s.has_payload_change = true;
    s.payload_change_time_s = c.num(p, "payload_change", "time_s", 0, s.duration_s, std::nullopt);
    s.payload_change_mass_kg = c.num(p, "payload_change", "mass_kg", 0, 1000, std::nullopt);
  }
  if (root["cycle_deadline_ms"]) {
    // The simulator's own range (dservo-sim run --cycle-deadline-ms).
    s.cycle_deadline_ms = c.num(root, "", "cycle_deadline_ms", 0, 600000, std::nullopt, true, "dservo-sim's range");
  }
  read_fault_keys(c, root, s);
  if (root["initial_q_rad"]) {
    const YAML::Node q = root["initial_q_rad"];
    if (!q.IsSequence()) c.fail(q, "initial_q_rad", "must be a list of joint angles, rad");
    if (static_cast<int>(q.size()) != s.model_dof) {
      c.fail(q, "initial_q_rad", fmt::format("has {} entries, the model has {} joints", q.size(), s.model_dof));
    }
    for (std::size_t i = 0; i < q.size(); ++i) {
      const sim::Joint& mj = arm.joints[i];
      // The simulator's initial state: finite and inside the joint's limits.
      s.initial_q_rad.push_back(c.value(q[i], fmt::format("initial_q_rad[{}]", i), mj.q_min_rad, mj.q_max_rad, false,
                                        fmt::format("joint {}'s limits in the model", i + 1)));
    }
  }
  return s;
}

}  // namespace

Scenario parse_scenario(const std::string& text, const std::string& path) {
  const Ctx c{path};
  try {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::ParserException& e) {
      throw ScenarioError(fmt::format("{}:{}: not valid YAML: {}", path, e.mark.line + 1, e.msg));
    }
    return read_scenario(c, root);
  } catch (const ScenarioError&) {
    throw;
  } catch (const YAML::Exception& e) {  // the contract: ScenarioError and nothing else
    throw ScenarioError(fmt::format("{}:{}: {}", path, e.mark.line + 1, e.msg));
  } catch (const std::bad_alloc&) {
    throw;
  } catch (const std::exception& e) {
    throw ScenarioError(fmt::format("{}:1: {}", path, e.what()));
  }
}

Scenario load_scenario(const std::string& path) {
  const input::TextFile f = input::read_text_file(path, "scenario file");
  if (!f.ok) throw ScenarioError(f.error);
  return parse_scenario(f.text, path);
}

}  // namespace dservo::tools
