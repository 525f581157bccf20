// `dservo design`: the gains of one joint from motor data and a specification (section 3 of
// the paper), as a table or as one JSON object.
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "config.hpp"
#include "dservo/control/design.hpp"

namespace dservo::tools {
namespace {

using control::DesignResult;
using control::DesignSpec;
using control::DesignStatus;
using control::MotorData;
using control::Scheme;

constexpr double kNotGiven = std::numeric_limits<double>::quiet_NaN();

struct DesignArgs {
  int scheme = 0;
  double Ra = kNotGiven, kt = kNotGiven, kv = kNotGiven, Im = kNotGiven, kr = kNotGiven, b_avg = kNotGiven, Gv = 1.0;
  double wn = kNotGiven, zeta = kNotGiven, xr = kNotGiven, tp = kNotGiven, ta = kNotGiven;
  double kTP = 1, kTV = 1, kTA = 1;
  bool json = false;
  // The flags the user typed (a NaN value typed by the user is not "not given").
  std::map<std::string, const CLI::Option*> opts;
  bool given(const char* flag) const {
    const auto it = opts.find(flag);
    return it != opts.end() && it->second->count() > 0;
  }
};

// Maps the design's field names back to the flags a user typed.
const std::map<std::string, std::string>& flag_of() {
  static const std::map<std::string, std::string> m = {
      {"R_a_ohm", "--Ra"},   {"k_t_Nm_A", "--kt"}, {"k_v_V_s_rad", "--kv"}, {"I_m_kg_m2", "--Im"},
      {"k_r", "--kr"},       {"b_avg_kg_m2", "--b-avg"}, {"G_v", "--Gv"},  {"omega_n_rad_s", "--wn"},
      {"zeta", "--zeta"},    {"X_R", "--xr"},      {"T_P_s", "--tp"},      {"T_A_s", "--ta"},
      {"k_TP", "--kTP"},     {"k_TV", "--kTV"},    {"k_TA", "--kTA"},      {"scheme", "--scheme"}};
  return m;
}

int bad(const std::string& msg) {
  std::fprintf(stderr, "dservo design: %s\n", msg.c_str());
  return 2;
}

int run_design(const DesignArgs& a) {
  struct Need {
    const char* flag;
    double v;
    const char* range;
  };
  const Need motor[] = {{"--Ra", a.Ra, "> 0 ohm"},        {"--kt", a.kt, "> 0 N m/A"},
                        {"--kv", a.kv, "> 0 V s/rad"},     {"--Im", a.Im, "> 0 kg m^2"},
                        {"--kr", a.kr, "!= 0 (gear ratio)"}, {"--b-avg", a.b_avg, ">= 0 kg m^2"}};
  for (const Need& n : motor) {
    if (!a.given(n.flag)) return bad(fmt::format("{} is required (allowed: {})", n.flag, n.range));
  }
  // Every number typed must be finite: NaN is not "not given" and inf is not a value.
  const Need typed[] = {{"--Ra", a.Ra, "> 0 ohm"},          {"--kt", a.kt, "> 0 N m/A"},
                        {"--kv", a.kv, "> 0 V s/rad"},      {"--Im", a.Im, "> 0 kg m^2"},
                        {"--kr", a.kr, "!= 0 (gear ratio)"}, {"--b-avg", a.b_avg, ">= 0 kg m^2"},
                        {"--Gv", a.Gv, "> 0"},              {"--wn", a.wn, "> 0 rad/s"},
                        {"--zeta", a.zeta, "> 0"},          {"--xr", a.xr, "> omega_n^2/k_m"},
                        {"--tp", a.tp, "> T_m s"},          {"--ta", a.ta, "> 0 s"},
                        {"--kTP", a.kTP, "> 0"},            {"--kTV", a.kTV, "> 0"},
                        {"--kTA", a.kTA, "> 0"}};
  for (const Need& n : typed) {
    if (a.given(n.flag) && !std::isfinite(n.v)) {
      return bad(fmt::format("{} = {}: must be a finite number ({})", n.flag, n.v, n.range));
    }
  }
  // The ranges of the firmware's configuration (firmware/app/src/config.hpp): a design it
  // would refuse to run is refused here, naming the flag.
  struct Bounded {
    const char* flag;
    double v;
    app::Range range;
    bool magnitude;  // the sign is free (the gear ratio)
  };
  namespace fr = app::range;
  const Bounded bounded[] = {
      {"--Ra", a.Ra, fr::kR_a_ohm, false},        {"--kt", a.kt, fr::kK_t_Nm_A, false},
      {"--kv", a.kv, fr::kK_v_V_s_rad, false},    {"--Im", a.Im, fr::kI_m_kg_m2, false},
      {"--kr", a.kr, fr::kGearRatioMagnitude, true}, {"--b-avg", a.b_avg, fr::kB_avg_kg_m2, false},
      {"--Gv", a.Gv, fr::kG_v, false},            {"--wn", a.wn, fr::kOmegaN_rad_s, false},
      {"--zeta", a.zeta, fr::kZeta, false},       {"--xr", a.xr, fr::kXR, false},
      {"--tp", a.tp, fr::kDesignTime_s, false},   {"--ta", a.ta, fr::kDesignTime_s, false},
  };
  for (const Bounded& b : bounded) {
    if (a.given(b.flag) && !b.range.contains(b.magnitude ? std::fabs(b.v) : b.v)) {
      return bad(fmt::format("{} = {}: outside {}[{:g}, {:g}], the range the firmware's configuration takes",
                             b.flag, b.v, b.magnitude ? "|value| in " : "", b.range.lo, b.range.hi));
    }
  }
  const bool s1 = a.scheme == 1, s3 = a.scheme == 3;
  const bool has_wn = a.given("--wn"), has_zeta = a.given("--zeta"), has_xr = a.given("--xr");
  const bool has_tp = a.given("--tp"), has_ta = a.given("--ta");
  if (s1 && !has_tp) return bad("--tp (T_P, s) is required for scheme 1 (allowed: > T_m)");
  if (!s1 && !has_wn) return bad(fmt::format("--wn is required for scheme {} (allowed: > 0 rad/s)", a.scheme));
  if (!s1 && !has_zeta) return bad(fmt::format("--zeta is required for scheme {} (allowed: > 0)", a.scheme));
  if (s1 && has_wn == has_zeta) {
    return bad("scheme 1 takes exactly one of --wn or --zeta: its dominant pair has zeta*omega_n = 1/(2 T_m)");
  }
  if (s3 && !has_xr) return bad("--xr (X_R) is required for scheme 3 (allowed: > omega_n^2/k_m)");
  if (!s1 && has_tp) return bad("--tp applies to scheme 1 only");
  if (!s3 && has_xr) return bad("--xr applies to scheme 3 only");
  if (!s3 && has_ta) return bad("--ta applies to scheme 3 only");

  MotorData m{a.Ra, a.kt, a.kv, a.Im, a.kr, a.b_avg, a.Gv};
  DesignSpec sp;
  sp.scheme = static_cast<Scheme>(a.scheme);
  sp.omega_n_rad_s = has_wn ? a.wn : 0.0;
  sp.zeta = has_zeta ? a.zeta : 0.0;
  sp.X_R = has_xr ? a.xr : 0.0;
  sp.T_P_s = has_tp ? a.tp : 0.0;
  sp.T_A_s = has_ta ? a.ta : 0.0;
  sp.k_TP = a.kTP;
  sp.k_TV = a.kTV;
  sp.k_TA = a.kTA;
  if (has_wn && !(a.wn > 0)) return bad(fmt::format("--wn = {}: must be > 0 rad/s", a.wn));
  if (has_zeta && !(a.zeta > 0)) return bad(fmt::format("--zeta = {}: must be > 0", a.zeta));
  if (has_ta && !(a.ta > 0)) return bad(fmt::format("--ta = {}: must be > 0 s (omit it for T_A = T_m)", a.ta));

  const DesignResult r = control::design_gains(m, sp);
  if (!r.ok()) {
    const auto it = flag_of().find(r.field);
    const std::string flag = it == flag_of().end() ? r.field : it->second;
    std::string range = r.why;
    if (r.status == DesignStatus::kUnstableTp) {
      range = fmt::format("must exceed T_m = {:.6g} s: with T_P <= T_m the position loop has closed-loop poles in the right half plane for every gain (Fig. 4a)", r.lower);
    } else if (r.status == DesignStatus::kXrTooSmall) {
      range = fmt::format("must exceed omega_n^2/k_m = {:.6g}, or (25) gives K_A k_TA <= 0", r.lower);
    } else if (r.status == DesignStatus::kNotRealisable) {
      // A result, not a flag: say which result and the range the firmware realises.
      range = r.upper > r.lower
                  ? fmt::format("the design is not realisable: the result is outside [{:g}, {:g}], the range the firmware takes; change the specification (--wn, --zeta, --xr, --tp) or the motor data", r.lower, r.upper)
                  : "the design is not realisable: the result is not a finite positive number; check the motor data and the specification";
      return bad(fmt::format("result {} = {:g}: {}", flag, r.value, range));
    }
    return bad(fmt::format("{} = {}: {}", flag, r.value, range));
  }
  const control::Design& d = r.design;
  nlohmann::ordered_json j;
  j["scheme"] = a.scheme;
  j["k_m"] = d.k_m;
  j["T_m_s"] = d.T_m_s;
  j["K_P"] = d.K_P;
  if (s1) j["T_P_s"] = d.T_P_s;
  if (a.scheme >= 2) j["K_V"] = d.K_V;
  if (a.scheme == 2) j["T_V_s"] = d.T_V_s;
  if (s3) {
    j["K_A"] = d.K_A;
    j["T_A_s"] = d.T_A_s;
  }
  j["k_TP"] = d.k_TP;
  if (a.scheme >= 2) j["k_TV"] = d.k_TV;
  if (s3) j["k_TA"] = d.k_TA;
  j["omega_n_rad_s"] = d.omega_n_rad_s;
  j["zeta"] = d.zeta;
  j["X_R"] = d.X_R;
  j["T_R_s"] = d.T_R_s;
  if (s3 && !d.tf_exact && d.high_gain_ratio < 10.0) {
    std::fprintf(stderr,
                 "dservo design: warning: T_A != T_m and k_m K_A k_TA T_A / T_m = %.3g is not >> 1: "
                 "(20)-(23) are only approximate\n",
                 d.high_gain_ratio);
  }
  if (a.json) {
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  static const char* names[] = {"", "position (3.1)", "position + velocity (3.2)",
                                "position + velocity + acceleration (3.3)"};
  std::printf("scheme %d: %s\n", a.scheme, names[a.scheme]);
  std::printf("  %-14s %14s  %s\n", "quantity", "value", "source");
  const auto row = [](const char* k, double v, const char* src) {
    std::printf("  %-14s %14.6g  %s\n", k, v, src);
  };
  row("I_T kg m^2", d.I_T_kg_m2, "I_m + b_avg/k_r^2");
  row("k_m", d.k_m, "G_v/k_v");
  row("T_m s", d.T_m_s, "R_a I_T/(k_v k_t)");
  if (s1) {
    row("K_P", d.K_P, "omega_n^2 T_m/(k_m k_TP T_P)");
    row("T_P s", d.T_P_s, "given, > T_m");
  } else if (a.scheme == 2) {
    row("K_V", d.K_V, "(15)");
    row("T_V s", d.T_V_s, "= T_m");
    row("K_P", d.K_P, "(16)");
  } else {
    row("K_P", d.K_P, "(24)");
    row("K_A", d.K_A, "(25)");
    row("K_V", d.K_V, "(26)");
    row("T_A s", d.T_A_s, has_ta ? "given" : "= T_m");
  }
  row("k_TP", d.k_TP, "transducer");
  if (a.scheme >= 2) row("k_TV", d.k_TV, "transducer");
  if (s3) row("k_TA", d.k_TA, "transducer");
  row("omega_n rad/s", d.omega_n_rad_s, s1 ? (has_wn ? "given" : "1/(2 zeta T_m)") : "given");
  row("zeta", d.zeta, s1 ? (has_zeta ? "given" : "1/(2 omega_n T_m)") : "given");
  row("X_R", d.X_R, s1 ? "(11)" : (a.scheme == 2 ? "(18)" : "(22), given"));
  row("T_R s", d.T_R_s, s1 ? "(12)" : (a.scheme == 2 ? "(19)" : "(23)"));
  return 0;
}

}  // namespace

Runner add_design_command(CLI::App& app) {
  auto a = std::make_shared<DesignArgs>();
  CLI::App* c = app.add_subcommand("design", "Gains of one joint from motor data and a spec (paper section 3)");
  c->add_option("--scheme", a->scheme, "1 position, 2 position+velocity, 3 position+velocity+acceleration")
      ->required()
      ->check(CLI::IsMember({1, 2, 3}));
  a->opts["--Ra"] = c->add_option("--Ra", a->Ra, "armature resistance R_a, ohm (> 0)");
  a->opts["--kt"] = c->add_option("--kt", a->kt, "torque constant k_t, N m/A (> 0)");
  a->opts["--kv"] = c->add_option("--kv", a->kv, "voltage constant k_v, V s/rad (> 0)");
  a->opts["--Im"] = c->add_option("--Im", a->Im, "rotor inertia I_m, kg m^2 (> 0)");
  a->opts["--kr"] = c->add_option("--kr", a->kr, "gear ratio k_r (!= 0)");
  a->opts["--b-avg"] = c->add_option("--b-avg", a->b_avg, "average link inertia b_ii at the joint, kg m^2 (>= 0)");
  a->opts["--Gv"] = c->add_option("--Gv", a->Gv, "amplifier voltage gain G_v (> 0; default 1)");
  a->opts["--wn"] = c->add_option("--wn", a->wn, "natural frequency omega_n, rad/s (> 0)");
  a->opts["--zeta"] = c->add_option("--zeta", a->zeta, "damping ratio zeta (> 0)");
  a->opts["--xr"] = c->add_option("--xr", a->xr, "disturbance rejection factor X_R (scheme 3, > omega_n^2/k_m)");
  a->opts["--tp"] = c->add_option("--tp", a->tp, "T_P, s (scheme 1, > T_m)");
  a->opts["--ta"] = c->add_option("--ta", a->ta, "T_A, s (scheme 3; default T_m)");
  a->opts["--kTP"] = c->add_option("--kTP", a->kTP, "position transducer constant k_TP (> 0; default 1)");
  a->opts["--kTV"] = c->add_option("--kTV", a->kTV, "velocity transducer constant k_TV (> 0; default 1)");
  a->opts["--kTA"] = c->add_option("--kTA", a->kTA, "acceleration transducer constant k_TA (> 0; default 1)");
  c->add_flag("--json", a->json, "print one JSON object instead of the table");
  return [a] { return run_design(*a); };
}

}  // namespace dservo::tools
