#include "dservo/control/design.hpp"

namespace dservo::control {
namespace {

DesignResult fail(DesignStatus s, const char* field, double value, double lower, double upper,
                  const char* why) {
  DesignResult r;
  r.status = s;
  r.field = field;
  r.value = value;
  r.lower = lower;
  r.upper = upper;
  r.why = why;
  return r;
}

bool positive(double x) { return is_finite(x) && x > 0; }

// Every result the firmware converts must be finite and within the ranges it realises; a
// design that is not is refused here, not discovered as inf or a saturated gain on the bus.
DesignResult realisable(const DesignResult& r) {
  const Design& d = r.design;
  struct Field {
    const char* name;
    double v;
    Interval range;
  };
  const bool s1 = d.scheme == Scheme::kPosition, s3 = d.scheme == Scheme::kPositionVelocityAcceleration;
  const Field fields[] = {
      {"T_m_s", d.T_m_s, kRealisableTime_s},
      {"K_P", d.K_P, kRealisableGain},
      {s1 ? "T_P_s" : "K_V", s1 ? d.T_P_s : d.K_V, s1 ? kRealisableTime_s : kRealisableGain},
      {d.scheme == Scheme::kPositionVelocity ? "T_V_s" : "T_m_s",
       d.scheme == Scheme::kPositionVelocity ? d.T_V_s : d.T_m_s, kRealisableTime_s},
      {s3 ? "K_A" : "K_P", s3 ? d.K_A : d.K_P, kRealisableGain},
      {s3 ? "T_A_s" : "T_m_s", s3 ? d.T_A_s : d.T_m_s, kRealisableTime_s},
  };
  for (const Field& f : fields) {
    if (!f.range.contains(f.v)) {
      return fail(DesignStatus::kNotRealisable, f.name, f.v, f.range.lo, f.range.hi,
                  "the design is not realisable: outside (lower, upper), the range the firmware "
                  "takes (kRealisableGain, kRealisableTime_s)");
    }
  }
  const double rest[] = {d.I_T_kg_m2, d.k_m, d.X_R, d.T_R_s, d.omega_n_rad_s, d.zeta};
  const char* rest_names[] = {"I_T_kg_m2", "k_m", "X_R", "T_R_s", "omega_n_rad_s", "zeta"};
  for (int i = 0; i < 6; ++i) {
    if (!positive(rest[i])) {
      return fail(DesignStatus::kNotRealisable, rest_names[i], rest[i], 0, 0,
                  "the design is not realisable: the result is not a finite positive number");
    }
  }
  return r;
}

}  // namespace

DesignResult design_gains(const MotorData& m, const DesignSpec& sp) {
  struct Field {
    const char* name;
    double v;
  };
  const Field must_be_positive[] = {
      {"R_a_ohm", m.R_a_ohm},   {"k_t_Nm_A", m.k_t_Nm_A}, {"k_v_V_s_rad", m.k_v_V_s_rad},
      {"I_m_kg_m2", m.I_m_kg_m2}, {"G_v", m.G_v},         {"k_TP", sp.k_TP},
  };
  for (const Field& f : must_be_positive) {
    if (!positive(f.v)) return fail(DesignStatus::kBadValue, f.name, f.v, 0, 0, "must be > 0");
  }
  const double k_r = m.k_r < 0 ? -m.k_r : m.k_r;
  if (!positive(k_r)) return fail(DesignStatus::kBadValue, "k_r", m.k_r, 0, 0, "must be != 0");
  if (!is_finite(m.b_avg_kg_m2) || m.b_avg_kg_m2 < 0) {
    return fail(DesignStatus::kBadValue, "b_avg_kg_m2", m.b_avg_kg_m2, -1e-300, 0,
                "must be >= 0");
  }

  DesignResult r;
  Design& d = r.design;
  d.scheme = sp.scheme;
  const MotorConstants mc = motor_constants(m);
  d.I_T_kg_m2 = mc.I_T_kg_m2;
  d.k_m = mc.k_m;
  d.T_m_s = mc.T_m_s;
  d.k_TP = sp.k_TP;

  const bool has_wn = sp.omega_n_rad_s != 0;
  const bool has_zeta = sp.zeta != 0;
  if (has_wn && !positive(sp.omega_n_rad_s)) {
    return fail(DesignStatus::kBadValue, "omega_n_rad_s", sp.omega_n_rad_s, 0, 0, "must be > 0");
  }
  if (has_zeta && !positive(sp.zeta)) {
    return fail(DesignStatus::kBadValue, "zeta", sp.zeta, 0, 0, "must be > 0");
  }

  switch (sp.scheme) {
    case Scheme::kPosition: {
      if (!positive(sp.T_P_s)) {
        return fail(DesignStatus::kBadValue, "T_P_s", sp.T_P_s, 0, 0, "must be > 0");
      }
      if (!(sp.T_P_s > d.T_m_s)) {
        return fail(DesignStatus::kUnstableTp, "T_P_s", sp.T_P_s, d.T_m_s, 0,
                    "must exceed T_m: with T_P <= T_m the position loop has a pair of closed-loop"
                    " poles in the right half plane for every gain (Fig. 4a)");
      }
      if (has_wn == has_zeta) {
        return fail(has_wn ? DesignStatus::kOverdetermined : DesignStatus::kUnderdetermined,
                    "omega_n_rad_s", sp.omega_n_rad_s, 0, 0,
                    "scheme 1 fixes zeta*omega_n = 1/(2 T_m): give omega_n or zeta, not both");
      }
      const double kk = d.k_m * sp.k_TP;
      d.T_P_s = sp.T_P_s;
      if (has_wn) {
        d.omega_n_rad_s = sp.omega_n_rad_s;
        d.zeta = 1.0 / (2.0 * d.omega_n_rad_s * d.T_m_s);
      } else {
        d.zeta = sp.zeta;
        d.omega_n_rad_s = 1.0 / (2.0 * d.zeta * d.T_m_s);
      }
      d.K_P = d.omega_n_rad_s * d.omega_n_rad_s * d.T_m_s / (kk * d.T_P_s);
      d.X_R = d.K_P * sp.k_TP;  // (11)
      d.T_R_s = d.T_P_s;        // (12)
      d.tf_exact = true;        // (9) itself is exact; the omega_n/zeta mapping is approximate
      return realisable(r);
    }
    case Scheme::kPositionVelocity: {
      if (!has_wn || !has_zeta) {
        return fail(DesignStatus::kUnderdetermined, has_wn ? "zeta" : "omega_n_rad_s", 0, 0, 0,
                    "scheme 2 needs omega_n and zeta");
      }
      if (!positive(sp.k_TV)) {
        return fail(DesignStatus::kBadValue, "k_TV", sp.k_TV, 0, 0, "must be > 0");
      }
      d.omega_n_rad_s = sp.omega_n_rad_s;
      d.zeta = sp.zeta;
      d.k_TV = sp.k_TV;
      d.T_V_s = d.T_m_s;
      d.K_V = 2.0 * d.zeta * d.omega_n_rad_s / (d.k_m * d.k_TV);                 // (15)
      d.K_P = d.omega_n_rad_s * d.omega_n_rad_s / (d.k_m * d.k_TP * d.K_V);        // (16)
      d.X_R = d.K_P * d.k_TP * d.K_V;                                              // (18)
      const double t_pair = 1.0 / (d.zeta * d.omega_n_rad_s);
      d.T_R_s = d.T_m_s > t_pair ? d.T_m_s : t_pair;                               // (19)
      return realisable(r);
    }
    case Scheme::kPositionVelocityAcceleration: {
      if (!has_wn || !has_zeta) {
        return fail(DesignStatus::kUnderdetermined, has_wn ? "zeta" : "omega_n_rad_s", 0, 0, 0,
                    "scheme 3 needs omega_n and zeta");
      }
      if (!positive(sp.k_TV)) {
        return fail(DesignStatus::kBadValue, "k_TV", sp.k_TV, 0, 0, "must be > 0");
      }
      if (!positive(sp.k_TA)) {
        return fail(DesignStatus::kBadValue, "k_TA", sp.k_TA, 0, 0, "must be > 0");
      }
      if (!is_finite(sp.T_A_s) || sp.T_A_s < 0) {
        return fail(DesignStatus::kBadValue, "T_A_s", sp.T_A_s, -1e-300, 0,
                    "must be >= 0 (0 selects T_A = T_m)");
      }
      d.omega_n_rad_s = sp.omega_n_rad_s;
      d.zeta = sp.zeta;
      d.k_TV = sp.k_TV;
      d.k_TA = sp.k_TA;
      const double xr_min = d.omega_n_rad_s * d.omega_n_rad_s / d.k_m;
      if (!positive(sp.X_R) || !(sp.X_R > xr_min)) {
        return fail(DesignStatus::kXrTooSmall, "X_R", sp.X_R, xr_min, 0,
                    "must exceed omega_n^2/k_m, or (25) gives K_A k_TA <= 0");
      }
      d.X_R = sp.X_R;
      d.K_P = d.omega_n_rad_s * d.k_TV / (2.0 * d.zeta * d.k_TP);                   // (24)
      d.K_A = (d.k_m * d.X_R / (d.omega_n_rad_s * d.omega_n_rad_s) - 1.0) /
              (d.k_m * d.k_TA);                                                    // (25)
      d.K_V = d.X_R / (d.K_P * d.k_TP * d.K_A);                                     // (26)
      d.T_A_s = sp.T_A_s > 0 ? sp.T_A_s : d.T_m_s;
      d.high_gain_ratio = d.k_m * d.K_A * d.k_TA * d.T_A_s / d.T_m_s;
      d.tf_exact = !(sp.T_A_s > 0) || sp.T_A_s == d.T_m_s;
      const double t_pair = 1.0 / (d.zeta * d.omega_n_rad_s);
      d.T_R_s = d.T_A_s > t_pair ? d.T_A_s : t_pair;                               // (23)
      return realisable(r);
    }
  }
  return fail(DesignStatus::kBadValue, "scheme", static_cast<double>(sp.scheme), 0, 4,
              "must be 1, 2 or 3");
}

FeedforwardDesign feedforward_design(const Design& d) {
  FeedforwardDesign f;
  f.c0 = d.k_TP;
  switch (d.scheme) {
    case Scheme::kPosition:  // (27)
      f.c2 = 1.0 / (d.k_m * d.K_P);
      f.c3 = d.T_m_s / (d.k_m * d.K_P);
      f.lag_T_s = d.T_P_s;
      break;
    case Scheme::kPositionVelocity:  // (28)
      f.c1 = d.k_TV / d.K_P;
      f.c2 = 1.0 / (d.k_m * d.K_P * d.K_V);
      break;
    case Scheme::kPositionVelocityAcceleration:  // (29)
      f.c1 = d.k_TV / d.K_P;
      f.c2 = (1.0 + d.k_m * d.K_A * d.k_TA) / (d.k_m * d.K_P * d.K_V * d.K_A);
      break;
  }
  return f;
}

}  // namespace dservo::control
