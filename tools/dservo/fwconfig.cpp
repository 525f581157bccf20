// The joint firmware's configuration (firmware/app/README.md) for one driven joint of a
// scenario: the joint's own motor data from the model (the firmware knows nothing else of
// the arm), its controller, limits, trajectory on the shared bus time base, and its planned
// coupling-torque table.
#include <cmath>
#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include "config.hpp"
#include "run.hpp"

namespace dservo::tools {

void write_firmware_config(const Scenario& s, const JointSpec& j, const sim::ArmModel& model,
                           const sim::DriveDesignData& d, const std::string& coupling_table,
                           const std::string& path) {
  const sim::Joint& mj = model.joints[static_cast<std::size_t>(j.joint - 1)];
  const ControllerSpec& c = j.controller;
  const TrajectorySpec& t = j.trajectory;
  // The amplifier input that saturates the amplifier's output: V_max / G_v, or the scenario's.
  const double v_max = c.v_max_V > 0 ? c.v_max_V : mj.drive.V_max_V / d.G_v;
  if (!app::range::kVoltageLimit_V.contains(v_max)) {
    throw ScenarioError(fmt::format("{}: joint {}: v_max_V = {} V (the drive's V_max/G_v): the firmware allows [{}, {}] V; give controller.v_max_V",
                                    s.file, j.joint, v_max, app::range::kVoltageLimit_V.lo, app::range::kVoltageLimit_V.hi));
  }
  // The bus resolution of the voltage command: 1 mV where +-32.767 V suffices, else the
  // smallest whole number of uV per LSB that covers v_max in an int16.
  const long lsb_uV = std::max(1000L, static_cast<long>(std::ceil(v_max * 1e6 / 32767.0)));
  const double k_m = d.G_v / d.k_v_V_s_rad;
  // The scenario may narrow the limits (a move that crosses its own limit: a fault scenario).
  const double qdot_max = j.limits.qdot_max_rad_s.value_or(firmware_speed_limit_rad_s(t));
  const double q_min = j.limits.q_min_rad.value_or(mj.q_min_rad), q_max = j.limits.q_max_rad.value_or(mj.q_max_rad);
  std::ostringstream f;
  f << fmt::format("# dservo-fw configuration of joint {}, generated from {} and {}\n", j.joint, s.file, s.model);
  f << fmt::format("joint: {}\nperiod_s: {:.17g}\n", j.joint, s.period_s);
  f << "motor:\n";
  f << fmt::format("  R_a_ohm: {:.17g}\n  k_t_Nm_A: {:.17g}\n  k_v_V_s_rad: {:.17g}\n  I_m_kg_m2: {:.17g}\n",
                   d.R_a_ohm, d.k_t_Nm_A, d.k_v_V_s_rad, d.I_m_kg_m2);
  f << fmt::format("  k_r: {:.17g}\n  b_avg_kg_m2: {:.17g}\n  G_v: {:.17g}\n  encoder_cpr: {}\n", d.k_r,
                   d.b_bar_kg_m2, d.G_v, mj.drive.encoder_cpr);
  f << fmt::format("scheme: {}\ndesign:\n", c.scheme);
  if (c.omega_n_rad_s > 0) f << fmt::format("  omega_n_rad_s: {:.17g}\n", c.omega_n_rad_s);
  if (c.zeta > 0) f << fmt::format("  zeta: {:.17g}\n", c.zeta);
  if (c.scheme == 1) f << fmt::format("  T_P_s: {:.17g}\n", c.T_P_s);
  if (c.scheme == 3) {
    const double xr = c.X_R > 0 ? c.X_R : c.X_R_ratio * c.omega_n_rad_s * c.omega_n_rad_s / k_m;
    f << fmt::format("  X_R: {:.17g}\n", xr);
    if (c.T_A_s > 0) f << fmt::format("  T_A_s: {:.17g}\n", c.T_A_s);
  }
  if (c.svf_omega_nf_rad_s > 0) {
    f << fmt::format("filter:\n  omega_nf_rad_s: {:.17g}\n  zeta_f: {:.17g}\n", c.svf_omega_nf_rad_s, c.svf_zeta_f);
  }
  f << fmt::format("scalar: {}\nvelocity_source: {}\n", c.scalar, c.velocity);
  f << fmt::format("feedforward: {}\n", c.feedforward ? "true" : "false");
  if (!coupling_table.empty() && c.model_feedforward) {
    // Double-quoted: the path holds the scenario's name, which may hold YAML's own characters.
    YAML::Emitter quoted;
    quoted << YAML::DoubleQuoted << coupling_table;
    f << fmt::format("disturbance_feedforward:\n  table: {}\n", quoted.c_str());
  }
  f << fmt::format("limits:\n  q_min_rad: {:.17g}\n  q_max_rad: {:.17g}\n  qdot_max_rad_s: {:.17g}\n  v_max_V: {:.17g}\n",
                   q_min, q_max, qdot_max, v_max);
  f << fmt::format("voltage_lsb_uV: {}\n", lsb_uV);
  f << "trajectory:\n";
  f << fmt::format("  type: {}\n  q0_rad: {:.17g}\n  q1_rad: {:.17g}\n  start_s: {:.17g}\n  duration_s: {:.17g}\n",
                   t.type, t.q0_rad, t.q1_rad, t.t0_s, t.duration_s);
  if (t.type == "trapezoid") f << fmt::format("  cruise_rad_s: {:.17g}\n", t.cruise_rad_s);
  f << "  time_base: bus\n";
  // The firmware's own reader is the last word: a configuration it would refuse is reported
  // here, against the scenario, before any process starts.
  app::AppConfig parsed;
  const app::ConfigResult r = app::parse_config(f.str(), path, parsed);
  if (!r.ok) {
    std::size_t index = 0;
    while (index < s.joints.size() && s.joints[index].joint != j.joint) ++index;
    const int line = index < s.joint_lines.size() ? s.joint_lines[index] : 1;
    throw ScenarioError(fmt::format("{}:{}: joints[{}]: the firmware of joint {} refuses the configuration made from this scenario and {}: {}",
                                    s.file, line, index, j.joint, s.model, r.error));
  }
  std::ofstream out(path);
  out << f.str();
  if (!out) throw ScenarioError("cannot write " + path);
}

}  // namespace dservo::tools
