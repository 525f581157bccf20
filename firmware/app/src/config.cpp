#include "config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include "dservo/input/input.hpp"
#include <fstream>
#include <set>
#include <sstream>

namespace dservo::app {
namespace {

struct Error {
  std::string text;
};

std::string fmt(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

// A value quoted in a message: the scalar (shortened, printable), or what kind of node it is.
std::string text_of(const YAML::Node& n) {
  if (n.IsScalar()) return input::excerpt(n.Scalar());
  if (n.IsSequence()) return "[...] (a list)";
  if (n.IsMap()) return "{...} (a mapping)";
  return "null";
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const YAML::Node& n, const std::string& field, const std::string& what) {
    const int line = n.IsDefined() ? n.Mark().line + 1 : 0;
    throw Error{file_ + ":" + std::to_string(line > 0 ? line : 1) + ": " + field + ": " + what};
  }

  // A mapping whose keys must all be in `allowed`.
  void keys(const YAML::Node& map, const std::string& where, const std::set<std::string>& allowed) {
    if (!map.IsMap()) fail(map, where, "must be a mapping");
    for (const auto& kv : map) {
      const std::string k = kv.first.Scalar();
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        const std::string shown = input::excerpt(k);  // printable: a key may hold any byte
        fail(kv.first, where.empty() ? shown : where + "." + shown, "unknown key (allowed: " + list + ")");
      }
    }
  }

  double number(const YAML::Node& map, const std::string& where, const char* key, double lo,
                double hi, const char* unit, const double* def) {
    const std::string field = where.empty() ? key : where + "." + key;
    const YAML::Node n = map[key];
    if (!n.IsDefined() || n.IsNull()) {
      if (def) return *def;
      fail(map, field, std::string("missing (required, ") + range(lo, hi, unit) + ")");
    }
    double v = 0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, field, "'" + text_of(n) + "' is not a number (" + range(lo, hi, unit) + ")");
    }
    if (!std::isfinite(v) || v < lo || v > hi) {
      fail(n, field, fmt(v) + " outside the allowed range " + range(lo, hi, unit));
    }
    return v;
  }
  double number(const YAML::Node& map, const std::string& where, const char* key, double lo,
                double hi, const char* unit, double def) {
    return number(map, where, key, lo, hi, unit, &def);
  }
  double required(const YAML::Node& map, const std::string& where, const char* key, double lo,
                  double hi, const char* unit) {
    return number(map, where, key, lo, hi, unit, nullptr);
  }
  double number(const YAML::Node& map, const std::string& where, const char* key, Range r,
                const char* unit, double def) {
    return number(map, where, key, r.lo, r.hi, unit, &def);
  }
  double required(const YAML::Node& map, const std::string& where, const char* key, Range r,
                  const char* unit) {
    return number(map, where, key, r.lo, r.hi, unit, nullptr);
  }
  // A text field (a file name): a scalar, else an error naming the field.
  std::string text(const YAML::Node& n, const std::string& field) {
    if (!n.IsScalar()) fail(n, field, "must be a file name, not " + text_of(n));
    return n.Scalar();
  }
  long integer(const YAML::Node& map, const std::string& where, const char* key, long lo, long hi,
               long def, bool req = false) {
    const std::string field = where.empty() ? key : where + "." + key;
    const YAML::Node n = map[key];
    if (!n.IsDefined() || n.IsNull()) {
      if (!req) return def;
      fail(map, field,
           "missing (required, integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
               "])");
    }
    long v = 0;
    try {
      v = n.as<long>();
    } catch (const YAML::Exception&) {
      fail(n, field,
           "'" + text_of(n) + "' is not an integer in [" + std::to_string(lo) + ", " +
               std::to_string(hi) + "]");
    }
    if (v < lo || v > hi) {
      fail(n, field,
           std::to_string(v) + " outside the allowed range [" + std::to_string(lo) + ", " +
               std::to_string(hi) + "]");
    }
    return v;
  }
  bool boolean(const YAML::Node& map, const std::string& where, const char* key, bool def) {
    const YAML::Node n = map[key];
    if (!n.IsDefined() || n.IsNull()) return def;
    try {
      return n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(n, where.empty() ? key : where + "." + key, "must be true or false");
    }
  }
  std::string choice(const YAML::Node& map, const std::string& where, const char* key,
                     const std::set<std::string>& allowed, const char* def) {
    const std::string field = where.empty() ? key : where + "." + key;
    const YAML::Node n = map[key];
    if (!n.IsDefined() || n.IsNull()) {
      if (def) return def;
      fail(map, field, "missing (required)");
    }
    const std::string v = n.IsScalar() ? n.Scalar() : std::string();
    if (!n.IsScalar() || !allowed.count(v)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(n, field, "'" + text_of(n) + "' is not one of " + list);
    }
    return v;
  }

  static std::string range(double lo, double hi, const char* unit) {
    std::string u = unit && *unit ? std::string(" ") + unit : "";
    return "[" + fmt(lo) + ", " + fmt(hi) + "]" + u;
  }

 private:
  std::string file_;
};

// `supervision`, `fault_reactions` and `stop` (firmware/app/README.md, "Supervision and fault
// reactions"); defaults in joint::SupervisionConfig and joint::StopConfig, the following-error
// window's by `feedforward`.
void read_supervision(Reader& r, const YAML::Node& root, joint::JointConfig& c) {
  joint::SupervisionConfig& v = c.supervision;
  v.following_error_window_rad = c.servo.feedforward ? range::kFollowingErrorWindowFeedforward_rad
                                                     : range::kFollowingErrorWindowNoFeedforward_rad;
  if (root["supervision"]) {
    const YAML::Node n = root["supervision"];
    r.keys(n, "supervision",
           {"following_error", "saturation_ms", "position_step_factor", "frozen", "sync_lost_periods",
            "feedback_window"});
    if (n["following_error"]) {
      const YAML::Node f = n["following_error"];
      r.keys(f, "supervision.following_error", {"window_rad", "time_ms"});
      v.following_error_window_rad = r.number(f, "supervision.following_error", "window_rad",
                                              range::kFollowingErrorWindow_rad, "rad",
                                              v.following_error_window_rad);
      v.following_error_time_s = 1e-3 * r.number(f, "supervision.following_error", "time_ms",
                                                 range::kSupervisionTime_ms, "ms",
                                                 1e3 * v.following_error_time_s);
    }
    v.saturation_time_s = 1e-3 * r.number(n, "supervision", "saturation_ms",
                                          range::kSupervisionTime_ms, "ms", 1e3 * v.saturation_time_s);
    v.position_step_factor = r.number(n, "supervision", "position_step_factor",
                                      range::kPositionStepFactor, "", v.position_step_factor);
    if (n["frozen"]) {
      const YAML::Node f = n["frozen"];
      r.keys(f, "supervision.frozen", {"cycles", "reference_counts", "velocity_counts"});
      v.frozen_cycles = static_cast<uint32_t>(
          r.integer(f, "supervision.frozen", "cycles", 2, 1000000, static_cast<long>(v.frozen_cycles)));
      v.frozen_reference_counts = static_cast<uint32_t>(r.integer(
          f, "supervision.frozen", "reference_counts", 1, 1000000000, static_cast<long>(v.frozen_reference_counts)));
      v.frozen_velocity_counts = static_cast<uint32_t>(r.integer(
          f, "supervision.frozen", "velocity_counts", 1, 1000000000, static_cast<long>(v.frozen_velocity_counts)));
    }
    v.sync_lost_periods = static_cast<uint32_t>(
        r.integer(n, "supervision", "sync_lost_periods", 2, 1000000, static_cast<long>(v.sync_lost_periods)));
    if (n["feedback_window"]) {
      const YAML::Node f = n["feedback_window"];
      r.keys(f, "supervision.feedback_window", {"cycles", "bad_max"});
      v.feedback_window_cycles = static_cast<uint32_t>(r.integer(
          f, "supervision.feedback_window", "cycles", 2, joint::kMaxFeedbackWindowCycles,
          static_cast<long>(v.feedback_window_cycles)));
      v.feedback_window_bad_max = static_cast<uint32_t>(r.integer(
          f, "supervision.feedback_window", "bad_max", 0, static_cast<long>(v.feedback_window_cycles) - 1,
          static_cast<long>(std::min(v.feedback_window_bad_max, v.feedback_window_cycles - 1))));
    }
  }
  if (root["fault_reactions"]) {
    const YAML::Node n = root["fault_reactions"];
    std::set<std::string> kinds;
    for (std::size_t i = 1; i < joint::kFaultKinds; ++i) {
      kinds.insert(joint::to_string(static_cast<joint::FaultKind>(i)));
    }
    r.keys(n, "fault_reactions", kinds);
    std::string ss1_kinds;
    for (std::size_t i = 1; i < joint::kFaultKinds; ++i) {
      const auto k = static_cast<joint::FaultKind>(i);
      if (joint::ss1_allowed(k)) ss1_kinds += (ss1_kinds.empty() ? "" : ", ") + std::string(joint::to_string(k));
    }
    for (std::size_t i = 1; i < joint::kFaultKinds; ++i) {
      const auto k = static_cast<joint::FaultKind>(i);
      const char* name = joint::to_string(k);
      const YAML::Node e = n[name];
      if (!e.IsDefined() || e.IsNull()) continue;
      const std::string field = std::string("fault_reactions.") + name;
      const std::string v_text = e.IsScalar() ? e.Scalar() : std::string();
      if (!e.IsScalar() || (v_text != "ss1" && v_text != "sto")) {
        r.fail(e, field, "'" + text_of(e) + "' is not one of ss1, sto");
      }
      if (v_text == "ss1" && !joint::ss1_allowed(k)) {
        r.fail(e, field,
               "ss1 needs valid feedback to ramp on; this fault has none: only sto (ss1 is "
               "allowed for " + ss1_kinds + ")");
      }
      c.reactions[i] = v_text == "ss1" ? joint::FaultReaction::kSs1 : joint::FaultReaction::kSto;
    }
  }
  if (root["stop"]) {
    const YAML::Node n = root["stop"];
    joint::StopConfig& s = c.stop;
    r.keys(n, "stop",
           {"deceleration_rad_s2", "jerk_rad_s3", "timeout_s", "rest_velocity_rad_s", "rest_cycles"});
    s.deceleration_rad_s2 = r.number(n, "stop", "deceleration_rad_s2",
                                     range::kStopDeceleration_rad_s2, "rad/s^2", s.deceleration_rad_s2);
    s.jerk_rad_s3 = r.number(n, "stop", "jerk_rad_s3", range::kStopJerk_rad_s3, "rad/s^3", s.jerk_rad_s3);
    s.timeout_s = r.number(n, "stop", "timeout_s", range::kStopTimeout_s, "s", s.timeout_s);
    s.rest_velocity_rad_s = r.number(n, "stop", "rest_velocity_rad_s", range::kRestVelocity_rad_s,
                                     "rad/s", s.rest_velocity_rad_s);
    s.rest_cycles = static_cast<uint32_t>(r.integer(n, "stop", "rest_cycles", 1, 100000, static_cast<long>(s.rest_cycles)));
  }
}

// The `command` section: present = the joint is commanded by a supervisor on the system bus
// (firmware/protocol README, "The commandable joint"); each key is an object of the
// controller's dictionary, in SI units at the joint.
void read_command(Reader& r, const YAML::Node& root, joint::JointConfig& c) {
  if (!root["command"]) return;
  const YAML::Node n = root["command"];
  if (n.IsNull()) {
    c.commanded = true;
    return;
  }
  r.keys(n, "command",
         {"knot_period_ms", "gap_limit_knots", "supervisor_heartbeat_ms", "slot_period", "torque_lsb_uNm",
          "profile", "profile_velocity_rad_s", "profile_acceleration_rad_s2", "profile_deceleration_rad_s2",
          "quick_stop_deceleration_rad_s2", "stop_jerk_rad_s3", "following_error_window_rad",
          "position_window_rad"});
  joint::CommandPortConfig& p = c.command;
  c.commanded = true;
  // 0x60C2.1 and 0x1800.2 divide the SYNC counter's overflow (240): a knot or a slot falls on
  // the same counters every period of the counter.
  auto divisor_of_240 = [&](const char* key, long def) {
    const long v = r.integer(n, "command", key, 1, 240, def);
    if (240 % v != 0) {
      r.fail(n[key], std::string("command.") + key,
             std::to_string(v) + " does not divide the SYNC counter overflow 240 (allowed: 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 16, 20, 24, 30, 40, 48, 60, 80, 120, 240)");
    }
    return static_cast<uint8_t>(v);
  };
  p.knot_period = divisor_of_240("knot_period_ms", p.knot_period);
  p.slot_period = divisor_of_240("slot_period", p.slot_period);
  p.gap_limit = static_cast<uint8_t>(r.integer(n, "command", "gap_limit_knots", 1, 12, p.gap_limit));
  const long hb_ms = r.integer(n, "command", "supervisor_heartbeat_ms", 0, 65535, 250);
  p.supervisor_heartbeat =
      protocol::nmt::consumer_entry(protocol::system::kSupervisorNodeId, static_cast<uint16_t>(hb_ms));
  p.torque_lsb_uNm = static_cast<uint32_t>(r.integer(n, "command", "torque_lsb_uNm", 1, 1000000, static_cast<long>(p.torque_lsb_uNm)));
  p.profile_type = r.choice(n, "command", "profile", {"quintic", "trapezoid"}, "quintic") == "quintic" ? -1 : 0;
  p.profile_velocity_rad_s =
      r.number(n, "command", "profile_velocity_rad_s", range::kProfileRate, "rad/s", p.profile_velocity_rad_s);
  p.profile_acceleration_rad_s2 = r.number(n, "command", "profile_acceleration_rad_s2", range::kProfileRate,
                                           "rad/s^2", p.profile_acceleration_rad_s2);
  p.profile_deceleration_rad_s2 = r.number(n, "command", "profile_deceleration_rad_s2", range::kProfileRate,
                                           "rad/s^2", p.profile_deceleration_rad_s2);
  p.quick_stop_deceleration_rad_s2 =
      r.number(n, "command", "quick_stop_deceleration_rad_s2", range::kStopDeceleration_rad_s2, "rad/s^2",
               p.quick_stop_deceleration_rad_s2);
  p.stop_jerk_rad_s3 =
      r.number(n, "command", "stop_jerk_rad_s3", range::kStopJerk_rad_s3, "rad/s^3", p.stop_jerk_rad_s3);
  p.following_error_window_rad = r.number(n, "command", "following_error_window_rad",
                                          range::kFollowingErrorWindow_rad, "rad", p.following_error_window_rad);
  p.position_window_rad =
      r.number(n, "command", "position_window_rad", range::kFollowingErrorWindow_rad, "rad", p.position_window_rad);
}

std::string dir_of(const std::string& path) {
  const auto p = path.find_last_of('/');
  return p == std::string::npos ? std::string() : path.substr(0, p + 1);
}

}  // namespace

ConfigResult parse_config(const std::string& text, const std::string& file, AppConfig& out) {
  ConfigResult res;
  AppConfig a;
  a.source = file;
  joint::JointConfig& c = a.joint;
  Reader r(file);
  try {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::ParserException& e) {
      throw Error{file + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax: " + e.msg};
    }
    const input::KeyProblem kp = input::key_problem(root);
    if (kp.found) throw Error{file + ":" + std::to_string(kp.line) + ": " + kp.field + ": " + kp.what};
    r.keys(root, "",
           {"joint",
            "node_ids",
            "period_s",
            "motor",
            "scheme",
            "design",
            "gains",
            "filter",
            "velocity_source",
            "feedforward",
            "disturbance_feedforward",
            "limits",
            "voltage_lsb_uV",
            "hold_voltage_V",
            "timeouts",
            "heartbeat",
            "e2e_max_delta",
            "trajectory",
            "lockstep",
            "realtime",
            "autostart",
            "scalar",
            "supervision",
            "fault_reactions",
            "stop",
            "command"});
    a.scalar = r.choice(root, "", "scalar", {"double", "float", "fixed"}, "double");
    c.joint = static_cast<uint8_t>(r.integer(root, "", "joint", 1, 6, 1, true));
    c.controller_node_id = protocol::controller_node_id(c.joint);
    c.drive_node_id = protocol::drive_node_id(c.joint);
    if (root["node_ids"]) {
      const YAML::Node n = root["node_ids"];
      r.keys(n, "node_ids", {"controller", "drive"});
      c.controller_node_id = static_cast<uint8_t>(
          r.integer(n, "node_ids", "controller", 1, 127, c.controller_node_id));
      c.drive_node_id =
          static_cast<uint8_t>(r.integer(n, "node_ids", "drive", 1, 127, c.drive_node_id));
      if (c.drive_node_id == c.controller_node_id) {
        r.fail(n, "node_ids", "controller and drive need different node ids");
      }
    }
    const double period = r.number(root, "", "period_s", range::kPeriod_s, "s", 0.001);
    c.servo.period_s = period;

    // Motor data (section 3 of the paper).
    const YAML::Node m = root["motor"];
    if (!m) r.fail(root, "motor", "missing (required: R_a_ohm, k_t_Nm_A, k_v_V_s_rad, ...)");
    r.keys(m, "motor",
           {"R_a_ohm", "k_t_Nm_A", "k_v_V_s_rad", "I_m_kg_m2", "k_r", "b_avg_kg_m2", "G_v",
            "encoder_cpr"});
    control::MotorData md;
    md.R_a_ohm = r.required(m, "motor", "R_a_ohm", range::kR_a_ohm, "ohm");
    md.k_t_Nm_A = r.required(m, "motor", "k_t_Nm_A", range::kK_t_Nm_A, "N m/A");
    md.k_v_V_s_rad = r.required(m, "motor", "k_v_V_s_rad", range::kK_v_V_s_rad, "V s/rad");
    md.I_m_kg_m2 = r.required(m, "motor", "I_m_kg_m2", range::kI_m_kg_m2, "kg m^2");
    md.k_r = r.required(m, "motor", "k_r", -range::kGearRatioMagnitude.hi,
                        range::kGearRatioMagnitude.hi, "");
    if (!range::kGearRatioMagnitude.contains(std::fabs(md.k_r))) {
      r.fail(m["k_r"], "motor.k_r", "must satisfy 1e-3 <= |k_r| <= 1e4 (negative: the gear reverses)");
    }
    md.b_avg_kg_m2 = r.number(m, "motor", "b_avg_kg_m2", range::kB_avg_kg_m2, "kg m^2", 0.0);
    md.G_v = r.number(m, "motor", "G_v", range::kG_v, "", 1.0);
    c.k_r = md.k_r;
    c.encoder_cpr = static_cast<uint32_t>(r.integer(m, "motor", "encoder_cpr", 4, 1 << 30, 4096));

    const long scheme = r.integer(root, "", "scheme", 1, 3, 2, true);
    control::DesignSpec spec;
    spec.scheme = static_cast<control::Scheme>(scheme);  // enum values are the paper's 1, 2, 3
    const bool has_design = static_cast<bool>(root["design"]);
    const bool has_gains = static_cast<bool>(root["gains"]);
    if (has_design == has_gains) {
      r.fail(root, "design/gains",
             "give exactly one of `design` (a spec for design_gains) or "
             "`gains` (the gains themselves)");
    }
    if (has_design) {
      const YAML::Node d = root["design"];
      r.keys(d, "design", {"omega_n_rad_s", "zeta", "X_R", "T_P_s", "T_A_s"});
      spec.omega_n_rad_s = r.number(d, "design", "omega_n_rad_s", range::kOmegaN_rad_s, "rad/s", 0.0);
      spec.zeta = r.number(d, "design", "zeta", range::kZeta, "", 0.0);
      spec.X_R = r.number(d, "design", "X_R", range::kXR, "", 0.0);
      spec.T_P_s = r.number(d, "design", "T_P_s", range::kDesignTime_s, "s", 0.0);
      spec.T_A_s = r.number(d, "design", "T_A_s", range::kDesignTime_s, "s", 0.0);
      const control::DesignResult dr = control::design_gains(md, spec);
      if (!dr.ok()) {
        std::ostringstream s;
        s << "design_gains refused " << dr.field << " = " << dr.value << " (allowed (" << dr.lower
          << ", " << (dr.upper == 0 ? std::string("inf") : fmt(dr.upper)) << ")"
          << (*dr.why ? std::string("): ") + dr.why : std::string(")"));
        r.fail(d, "design", s.str());
      }
      c.design = dr.design;
    } else {
      const YAML::Node g = root["gains"];
      r.keys(g, "gains", {"K_P", "T_P_s", "K_V", "T_V_s", "K_A", "T_A_s"});
      // The ranges design_gains holds its own results to (what the firmware realises).
      const Range kGain{control::kRealisableGain.lo, control::kRealisableGain.hi};
      const Range kTime{control::kRealisableTime_s.lo, control::kRealisableTime_s.hi};
      control::Design& d = c.design;
      d.scheme = spec.scheme;
      const control::MotorConstants mc = control::motor_constants(md);
      d.I_T_kg_m2 = mc.I_T_kg_m2;
      d.k_m = mc.k_m;
      d.T_m_s = mc.T_m_s;
      d.K_P = r.required(g, "gains", "K_P", kGain, "");
      d.k_TP = 1;
      if (scheme == 1) {
        d.T_P_s = r.required(g, "gains", "T_P_s", kTime, "s");
      } else {
        d.K_V = r.required(g, "gains", "K_V", kGain, "");
        d.k_TV = 1;
        if (scheme == 2) d.T_V_s = r.number(g, "gains", "T_V_s", kTime, "s", d.T_m_s);
        if (scheme == 3) {
          d.K_A = r.required(g, "gains", "K_A", kGain, "");
          d.T_A_s = r.number(g, "gains", "T_A_s", kTime, "s", d.T_m_s);
          d.k_TA = 1;
        }
      }
    }
    if (root["filter"]) {
      const YAML::Node f = root["filter"];
      r.keys(f, "filter", {"omega_nf_rad_s", "zeta_f"});
      const double wn = r.required(f, "filter", "omega_nf_rad_s", range::kFilterOmega_rad_s, "rad/s");
      const double z = r.number(f, "filter", "zeta_f", range::kFilterZeta, "", 0.7);
      c.servo.svf = control::SvfDesign::from_bandwidth(wn, z);
    } else if (scheme == 3) {
      r.fail(root, "filter",
             "missing (scheme 3 needs the state variable filter: omega_nf_rad_s, "
             "zeta_f)");
    }
    const std::string vs =
        r.choice(root, "", "velocity_source", {"measured", "filter"}, "measured");
    c.servo.velocity =
        vs == "filter" ? control::VelocitySource::kFilter : control::VelocitySource::kMeasured;
    if (vs == "filter" && !root["filter"])
      r.fail(root, "velocity_source", "'filter' needs `filter`");
    c.servo.feedforward = r.boolean(root, "", "feedforward", true);

    // Limits.
    const YAML::Node l = root["limits"];
    if (!l)
      r.fail(root, "limits", "missing (required: q_min_rad, q_max_rad, qdot_max_rad_s, v_max_V)");
    r.keys(l, "limits", {"q_min_rad", "q_max_rad", "qdot_max_rad_s", "v_max_V"});
    c.limits.q_min_rad = r.required(l, "limits", "q_min_rad", range::kPosition_rad, "rad");
    c.limits.q_max_rad = r.required(l, "limits", "q_max_rad", range::kPosition_rad, "rad");
    if (!(c.limits.q_min_rad < c.limits.q_max_rad)) {
      r.fail(l["q_max_rad"], "limits.q_max_rad", "must be above limits.q_min_rad");
    }
    c.limits.qdot_max_rad_s = r.required(l, "limits", "qdot_max_rad_s", range::kSpeedLimit_rad_s, "rad/s");
    c.voltage_lsb_uV = static_cast<uint32_t>(
        r.integer(root, "", "voltage_lsb_uV", 1, 100000, protocol::kVoltageLsbDefault_uV));
    const double bus_max = 32767.0 * c.voltage_lsb_uV * 1e-6;
    c.servo.v_max_V = r.required(l, "limits", "v_max_V", range::kVoltageLimit_V.lo,
                                 std::min(bus_max, range::kVoltageLimit_V.hi), "V");
    c.hold_voltage_V =
        r.number(root, "", "hold_voltage_V", -c.servo.v_max_V, c.servo.v_max_V, "V", 0.0);

    // Disturbance feedforward.
    if (root["disturbance_feedforward"]) {
      const YAML::Node d = root["disturbance_feedforward"];
      r.keys(d, "disturbance_feedforward", {"table", "V_per_Nm"});
      if (!d["table"]) r.fail(d, "disturbance_feedforward.table", "missing (a CSV file)");
      if (root["command"]) {
        // A planned table is indexed by the configured trajectory's time; a commanded joint
        // follows its supervisor instead, and takes the model torque as the stream's offset.
        r.fail(d["table"], "disturbance_feedforward.table",
               "a commanded joint (command) takes its torque feedforward from its supervisor's stream (0x60B2), not from a planned table: remove one of the two");
      }
      std::string path = r.text(d["table"], "disturbance_feedforward.table");
      if (!path.empty() && path[0] != '/') path = dir_of(file) + path;
      const input::TextFile tf = input::read_text_file(path, "feedforward table");
      if (!tf.ok) r.fail(d["table"], "disturbance_feedforward.table", tf.error);
      ConfigResult tr = parse_disturbance_table(tf.text, path, period, a.disturbance_Nm);
      if (!tr.ok) throw Error{tr.error};
      a.disturbance_file = path;
      // R_a / (k_t G_v): where d enters in Fig. 3; may be overridden.
      c.servo.disturbance_V_per_Nm = r.number(d, "disturbance_feedforward", "V_per_Nm", -1e6, 1e6,
                                              "V/(N m)", md.R_a_ohm / (md.k_t_Nm_A * md.G_v));
    }

    // Timeouts and heartbeats.
    if (root["timeouts"]) {
      const YAML::Node t = root["timeouts"];
      r.keys(t, "timeouts",
             {"feedback_missing_cycles", "drive_boot_cycles", "sdo_cycles", "start_cycles",
              "enable_cycles", "drive_heartbeat_ms"});
      c.feedback_missing_cycles = static_cast<uint32_t>(r.integer(
          t, "timeouts", "feedback_missing_cycles", 1, 100000, static_cast<long>(c.feedback_missing_cycles)));
      c.drive_boot_timeout_cycles = static_cast<uint32_t>(
          r.integer(t, "timeouts", "drive_boot_cycles", 1, 10000000, static_cast<long>(c.drive_boot_timeout_cycles)));
      c.sdo_timeout_cycles = static_cast<uint32_t>(
          r.integer(t, "timeouts", "sdo_cycles", 1, 10000000, static_cast<long>(c.sdo_timeout_cycles)));
      c.start_timeout_cycles = static_cast<uint32_t>(
          r.integer(t, "timeouts", "start_cycles", 1, 10000000, static_cast<long>(c.start_timeout_cycles)));
      c.enable_timeout_cycles = static_cast<uint32_t>(
          r.integer(t, "timeouts", "enable_cycles", 1, 10000000, static_cast<long>(c.enable_timeout_cycles)));
      c.drive_heartbeat_timeout_ms =
          static_cast<uint32_t>(r.integer(t, "timeouts", "drive_heartbeat_ms", 0, 60000, 0));
    }
    if (root["heartbeat"]) {
      const YAML::Node h = root["heartbeat"];
      r.keys(h, "heartbeat", {"period_ms", "drive_period_ms", "drive_consumer_ms"});
      c.heartbeat_period_ms =
          static_cast<uint16_t>(r.integer(h, "heartbeat", "period_ms", 0, 65535, 100));
      c.drive_heartbeat_period_ms =
          static_cast<uint16_t>(r.integer(h, "heartbeat", "drive_period_ms", 0, 65535, 100));
      c.drive_consumer_time_ms =
          static_cast<uint16_t>(r.integer(h, "heartbeat", "drive_consumer_ms", 0, 65535, 0));
    }
    c.feedback_max_delta = static_cast<uint8_t>(r.integer(root, "", "e2e_max_delta", 1, 14, 2));
    c.autostart = r.boolean(root, "", "autostart", true);

    // Trajectory, joint side.
    const YAML::Node t = root["trajectory"];
    if (!t) r.fail(root, "trajectory", "missing (required: type, q0_rad, q1_rad, duration_s)");
    r.keys(t, "trajectory",
           {"type", "q0_rad", "q1_rad", "start_s", "duration_s", "cruise_rad_s", "time_base"});
    c.trajectory.bus_time =
        r.choice(t, "trajectory", "time_base", {"enable", "bus"}, "enable") == std::string("bus");
    const std::string type = r.choice(t, "trajectory", "type", {"quintic", "trapezoid"}, nullptr);
    c.trajectory.kind =
        type == "quintic" ? joint::TrajectoryKind::kQuintic : joint::TrajectoryKind::kTrapezoid;
    c.trajectory.q0_rad =
        r.required(t, "trajectory", "q0_rad", c.limits.q_min_rad, c.limits.q_max_rad, "rad");
    c.trajectory.q1_rad =
        r.required(t, "trajectory", "q1_rad", c.limits.q_min_rad, c.limits.q_max_rad, "rad");
    c.trajectory.t0_s = r.number(t, "trajectory", "start_s", range::kTrajectoryStart_s, "s", 0.0);
    c.trajectory.duration_s = r.required(t, "trajectory", "duration_s", range::kTrajectoryDuration_s, "s");
    if (c.trajectory.kind == joint::TrajectoryKind::kTrapezoid) {
      const double dq = std::fabs(c.trajectory.q1_rad - c.trajectory.q0_rad);
      const double T = c.trajectory.duration_s;
      c.trajectory.cruise_rad_s =
          r.required(t, "trajectory", "cruise_rad_s", range::kCruise_rad_s.lo,
                     range::kCruise_rad_s.hi, "rad/s (in (|dq|/T, 2|dq|/T])");
      if (dq > 0 &&
          (!(c.trajectory.cruise_rad_s > dq / T) || c.trajectory.cruise_rad_s > 2 * dq / T)) {
        r.fail(t["cruise_rad_s"], "trajectory.cruise_rad_s",
               fmt(c.trajectory.cruise_rad_s) + " outside the allowed range (" + fmt(dq / T) +
                   ", " + fmt(2 * dq / T) + "] rad/s (|q1 - q0|/T, 2|q1 - q0|/T]");
      }
    }
    if (root["lockstep"]) {
      const YAML::Node ls = root["lockstep"];
      r.keys(ls, "lockstep", {"feedback_wait_ms", "sync_overflow"});
      a.lockstep_feedback_wait_ms =
          r.number(ls, "lockstep", "feedback_wait_ms", 1, 10000, "ms", 100.0);
      a.sync_overflow = static_cast<int>(r.integer(ls, "lockstep", "sync_overflow", 2, 240, 240));
    }
    // Realtime: the drive's TPDO1 follows the SYNC within a few frame times, and the answer
    // must reach the drive before its next SYNC: the wait is bounded by part of the period.
    // Without realtime.feedback_wait_us, or without a realtime block at all: half the period.
    const double period_us = c.servo.period_s * 1e6;
    const double default_feedback_wait_us = 0.5 * period_us;
    a.realtime_feedback_wait_us = default_feedback_wait_us;
    if (root["realtime"]) {
      const YAML::Node rt = root["realtime"];
      r.keys(rt, "realtime", {"feedback_wait_us"});
      a.realtime_feedback_wait_us =
          r.number(rt, "realtime", "feedback_wait_us", 1, 0.9 * period_us,
                   "us (at most 90 % of period_s)", default_feedback_wait_us);
    }
    read_supervision(r, root, c);
    read_command(r, root, c);
    c.disturbance_Nm = a.disturbance_Nm.empty() ? nullptr : a.disturbance_Nm.data();
    c.disturbance_count = a.disturbance_Nm.size();
    // The library's own check (and the control core's): the last word on consistency, with
    // the scalar set the firmware will run (fixed point converts other values than double).
    joint::ConfigCheck chk;
    if (a.scalar == "fixed") {
      chk = joint::Joint<control::FixedScalars>{}.init(c);
    } else if (a.scalar == "float") {
      chk = joint::Joint<control::FloatScalars<float>>{}.init(c);
    } else {
      chk = joint::Joint<control::FloatScalars<double>>{}.init(c);
    }
    if (!chk.ok()) {
      r.fail(root, chk.field,
             "refused by the joint application with scalar: " + a.scalar +
                 " (the values derived from the gains, period and filter are not representable)");
    }
  } catch (const Error& e) {
    res.error = e.text;
    return res;
  } catch (const YAML::Exception& e) {
    res.error = file + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg;
    return res;
  } catch (const std::exception& e) {  // the contract: no exception leaves the reader
    res.error = file + ":1: " + e.what();
    return res;
  }
  out = std::move(a);
  // The table moved with the struct: point the joint at the copy it owns now.
  out.joint.disturbance_Nm = out.disturbance_Nm.empty() ? nullptr : out.disturbance_Nm.data();
  res.ok = true;
  return res;
}

ConfigResult load_config(const std::string& path, AppConfig& out) {
  const input::TextFile f = input::read_text_file(path, "configuration file");
  if (!f.ok) return {false, f.error};
  return parse_config(f.text, path, out);
}

}  // namespace dservo::app
