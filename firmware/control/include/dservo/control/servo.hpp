// One joint's complete control law: the configured scheme, the linear feedforward (27)-(29),
// the state variable filter (Fig. 7) and the model-based disturbance feedforward, composed.
// Config / State / apply (README.md, "Architecture"): the caller owns the state; nothing here
// allocates, throws or keeps globals.
//
// Per sample:
//   theta_i = feedforward(theta_d and derivatives)            (27)-(29), or k_TP theta_d
//   [theta_f, theta_f', theta_f''] = svf(theta)               scheme 3 (or when configured)
//   bias = (R_a / (k_t G_v)) d_hat                            where d enters in Fig. 3
//   v_c = scheme(theta_i, measurement, bias), saturated to +-v_max
#pragma once

#include "dservo/control/design.hpp"
#include "dservo/control/feedforward.hpp"
#include "dservo/control/schemes.hpp"
#include "dservo/control/svf.hpp"

namespace dservo::control {

enum class VelocitySource : uint8_t { kMeasured, kFilter };

struct ServoOptions {
  double period_s = 0.001;      // the loop period; 1 kHz is the default, never assumed
  double v_max_V = 0;           // output saturation, +-v_max_V (> 0)
  bool feedforward = true;      // (27)-(29); false: theta_i = k_TP theta_d
  SvfDesign svf{};              // k1, k2; required for scheme 3 (acceleration is reconstructed)
  VelocitySource velocity = VelocitySource::kMeasured;  // kFilter needs svf
  double disturbance_V_per_Nm = 0;  // R_a/(k_t G_v) to use d_hat; 0 ignores d_hat
};

template <class S>
struct ServoConfig {
  Scheme scheme = Scheme::kPositionVelocity;
  Scheme1Config<S> s1{};
  Scheme2Config<S> s2{};
  Scheme3Config<S> s3{};
  FeedforwardConfig<S> ff{};
  bool ff_on = false;
  SvfConfig<S> svf{};
  bool svf_on = false;
  bool velocity_from_svf = false;
  typename S::gain d_gain{};
  bool d_on = false;
};

template <class S>
struct ServoState {
  Scheme1State<S> s1{};
  Scheme2State<S> s2{};
  Scheme3State<S> s3{};
  FeedforwardState<S> ff{};
  SvfState<S> svf{};
};

template <class S>
struct ServoInput {
  Reference<S> ref{};
  typename S::angle theta_rad{};       // measured motor position
  typename S::rate theta_dot_rad_s{};  // measured motor velocity (ignored when from the filter)
  typename S::torque d_hat_Nm{};       // coupling-torque estimate (7), motor side
};

template <class S>
struct ServoOutput {
  typename S::volt v_c_V{};
  typename S::angle theta_i_rad{};
  LoopSignals<S> loops{};
  SvfOutput<S> filter{};
  bool saturated = false;
  bool valid = true;  // false: an input was NaN/inf; state untouched, v_c = 0
};

enum class ServoConfigStatus : uint8_t { kOk, kBadPeriod, kBadLimit, kBadGain, kSvfMissing, kBadSvf };

template <class S>
struct ServoConfigResult {
  ServoConfigStatus status = ServoConfigStatus::kOk;
  const char* field = "";
  ServoConfig<S> config{};
  constexpr bool ok() const { return status == ServoConfigStatus::kOk; }
};

namespace detail {
// What the scalar set's gain type represents with its meaning intact: finite, and in fixed
// point within QGain's exponent range, in float within float's normal range. Every value
// make_servo_config converts into S::gain passes this first (one validator per set, on the
// values the set actually converts).
template <class S>
constexpr bool gain_representable(double g) {
  if (!is_finite(g)) return false;
  const double a = g < 0 ? -g : g;
  if (a == 0) return true;
  if constexpr (S::kFixed) {
    return a >= QGain::min_normal() && a <= QGain::max_value();
  } else if constexpr (sizeof(typename S::real) < sizeof(double)) {
    return a >= 1e-30 && a <= 1e30;  // float: a margin of 1e8 to its range for the products
  } else {
    return a >= 1e-290 && a <= 1e290;
  }
}
}  // namespace detail

// Preconditions checked here, one by one (the first failure names its field): period in
// (0, 1] s; v_max_V > 0 and, with headroom for p + I + bias, within the set's voltage range
// (fixed point: below half of it; float: 1e30); the scheme's gains in kRealisableGain and time constants in kRealisableTime_s, the
// transducer constants in kRealisableGain, the disturbance gain finite and representable;
// the filter's k1, k2 > 0 and finite; and every derived coefficient (PI products, filter
// matrix, feedforward c0..c3 and lag) representable in S::gain.
template <class S>
ServoConfigResult<S> make_servo_config(const Design& d, const ServoOptions& o) {
  using G = typename S::gain;
  ServoConfigResult<S> r;
  auto bad = [&r](ServoConfigStatus s, const char* f) {
    r.status = s;
    r.field = f;
    return r;
  };
  bool gains_ok = true;
  const char* bad_gain = "";
  // Converts one value, remembering the first that the set cannot represent.
  auto to_gain = [&gains_ok, &bad_gain](double v, const char* name) {
    if (gains_ok && !detail::gain_representable<S>(v)) {
      gains_ok = false;
      bad_gain = name;
    }
    return from_real<G>(v);
  };
  if (!is_finite(o.period_s) || !(o.period_s > 0) || o.period_s > 1.0) {
    return bad(ServoConfigStatus::kBadPeriod, "period_s");
  }
  if (!is_finite(o.v_max_V) || !(o.v_max_V > 0)) return bad(ServoConfigStatus::kBadLimit, "v_max_V");
  if constexpr (S::kFixed) {
    if (o.v_max_V >= S::volt::max_value() / 2) {  // headroom for p + I + bias
      return bad(ServoConfigStatus::kBadLimit, "v_max_V");
    }
  } else if (!detail::gain_representable<S>(o.v_max_V)) {  // float: 1e30, with room for p + I + bias
    return bad(ServoConfigStatus::kBadLimit, "v_max_V");
  }
  struct Named {
    const char* name;
    double v;
    Interval range;
  };
  const bool s1 = d.scheme == Scheme::kPosition, s2 = d.scheme == Scheme::kPositionVelocity,
             s3 = d.scheme == Scheme::kPositionVelocityAcceleration;
  if (!s1 && !s2 && !s3) return bad(ServoConfigStatus::kBadGain, "scheme");
  const Named used[] = {
      {"K_P", d.K_P, kRealisableGain},
      {"k_TP", d.k_TP, kRealisableGain},
      {s1 ? "T_P_s" : "K_V", s1 ? d.T_P_s : d.K_V, s1 ? kRealisableTime_s : kRealisableGain},
      {s1 ? "k_TP" : "k_TV", s1 ? d.k_TP : d.k_TV, kRealisableGain},
      {s2 ? "T_V_s" : (s3 ? "K_A" : "K_P"), s2 ? d.T_V_s : (s3 ? d.K_A : d.K_P),
       s2 ? kRealisableTime_s : kRealisableGain},
      {s3 ? "T_A_s" : "K_P", s3 ? d.T_A_s : d.K_P, s3 ? kRealisableTime_s : kRealisableGain},
      {s3 ? "k_TA" : "K_P", s3 ? d.k_TA : d.K_P, kRealisableGain},
  };
  for (const Named& n : used) {
    if (!n.range.contains(n.v)) return bad(ServoConfigStatus::kBadGain, n.name);
  }
  if (o.feedforward) {
    // The feedforward also converts the motor's k_m (and scheme 1's T_m).
    if (!is_finite(d.k_m) || !(d.k_m > 0)) return bad(ServoConfigStatus::kBadGain, "k_m");
    if (s1 && !kRealisableTime_s.contains(d.T_m_s)) return bad(ServoConfigStatus::kBadGain, "T_m_s");
  }
  if (!detail::gain_representable<S>(o.disturbance_V_per_Nm)) {
    return bad(ServoConfigStatus::kBadGain, "disturbance_V_per_Nm");
  }
  ServoConfig<S>& c = r.config;
  c.scheme = d.scheme;
  const double T = o.period_s;
  const auto pi = [&](double K, double T_s, const char* kp_name, const char* ki_name) {
    PiConfig<S> p = make_pi_config<S>(K, T_s, T, -o.v_max_V, o.v_max_V);
    to_gain(K * T_s, kp_name);
    to_gain(K * T, ki_name);
    return p;
  };
  switch (d.scheme) {
    case Scheme::kPosition:
      c.s1.k_TP = to_gain(d.k_TP, "k_TP");
      c.s1.pi = pi(d.K_P, d.T_P_s, "K_P T_P", "K_P period");
      break;
    case Scheme::kPositionVelocity:
      c.s2.k_TP = to_gain(d.k_TP, "k_TP");
      c.s2.k_TV = to_gain(d.k_TV, "k_TV");
      c.s2.K_P = to_gain(d.K_P, "K_P");
      c.s2.pi = pi(d.K_V, d.T_V_s, "K_V T_V", "K_V period");
      break;
    case Scheme::kPositionVelocityAcceleration:
      c.s3.k_TP = to_gain(d.k_TP, "k_TP");
      c.s3.k_TV = to_gain(d.k_TV, "k_TV");
      c.s3.k_TA = to_gain(d.k_TA, "k_TA");
      c.s3.K_P = to_gain(d.K_P, "K_P");
      c.s3.K_V = to_gain(d.K_V, "K_V");
      c.s3.pi = pi(d.K_A, d.T_A_s, "K_A T_A", "K_A period");
      break;
  }
  const bool svf_given = o.svf.k1 > 0 && o.svf.k2 > 0 && is_finite(o.svf.k1) && is_finite(o.svf.k2);
  if ((o.svf.k1 != 0 || o.svf.k2 != 0) && !svf_given) return bad(ServoConfigStatus::kBadSvf, "svf");
  if (!svf_given && (d.scheme == Scheme::kPositionVelocityAcceleration ||
                     o.velocity == VelocitySource::kFilter)) {
    return bad(ServoConfigStatus::kSvfMissing, "svf");
  }
  if (svf_given) {
    double m[4] = {0, 0, 0, 0}, l[2] = {0, 0};
    if (!detail::svf_discretise(o.svf.k1 * o.svf.k2, o.svf.k1, T, m, l)) {
      return bad(ServoConfigStatus::kBadSvf, "svf discretisation");
    }
    const char* names[] = {"svf m11", "svf m12", "svf m21", "svf m22", "svf l1", "svf l2"};
    for (int i = 0; i < 4; ++i) to_gain(m[i], names[i]);
    for (int i = 0; i < 2; ++i) to_gain(l[i], names[4 + i]);
    to_gain(o.svf.k1 * o.svf.k2, "svf omega_nf^2");
    to_gain(o.svf.k1, "svf k1");
    if (!gains_ok) return bad(ServoConfigStatus::kBadSvf, bad_gain);
    c.svf = make_svf_config<S>(o.svf, T);
    c.svf_on = true;
  }
  c.velocity_from_svf = o.velocity == VelocitySource::kFilter;

  const FeedforwardDesign f = feedforward_design(d);
  c.ff.c0 = to_gain(f.c0, "k_TP");
  c.ff_on = o.feedforward;
  if (o.feedforward) {
    c.ff.c1 = to_gain(f.c1, "feedforward c1");
    c.ff.c2 = to_gain(f.c2, "feedforward c2");
    c.ff.c3 = to_gain(f.c3, "feedforward c3");
    if (f.lag_T_s > 0) {
      c.ff.lag = true;
      c.ff.lag_alpha = to_gain(one_minus_exp_neg(T / f.lag_T_s), "feedforward lag");
    }
  }
  c.d_on = o.disturbance_V_per_Nm != 0;
  c.d_gain = to_gain(o.disturbance_V_per_Nm, "disturbance_V_per_Nm");
  if (!gains_ok) return bad(ServoConfigStatus::kBadGain, bad_gain);
  return r;
}

// Bumpless start: the filter starts at the measured position at rest, the integrator holds
// v_c_V (e.g. the voltage applied before the loop closed), the feedforward lag is settled.
template <class S>
void servo_reset(const ServoConfig<S>& c, ServoState<S>& st, typename S::angle theta_rad,
                           typename S::volt v_c_V) {
  st = ServoState<S>{};
  svf_reset(st.svf, theta_rad);
  switch (c.scheme) {
    case Scheme::kPosition: pi_set_integral(st.s1.pi, v_c_V); break;
    case Scheme::kPositionVelocity: pi_set_integral(st.s2.pi, v_c_V); break;
    case Scheme::kPositionVelocityAcceleration: pi_set_integral(st.s3.pi, v_c_V); break;
  }
}

template <class S>
ServoOutput<S> servo_apply(const ServoConfig<S>& c, ServoState<S>& st,
                                     const ServoInput<S>& in) {
  using V = typename S::volt;
  ServoOutput<S> out;
  if constexpr (!S::kFixed) {
    // Reject non-finite inputs before they reach the state (fixed-point inputs are finite by
    // construction; the conversion at the boundary rejects NaN there).
    // In the set's own type: on a single-precision FPU a detour through double would be
    // software arithmetic on every tick.
    using R = typename S::real;
    const R xs[] = {in.ref.theta_d_rad, in.ref.theta_dot_d_rad_s, in.ref.theta_ddot_d_rad_s2,
                    in.ref.theta_dddot_d_rad_s3, in.theta_rad, in.theta_dot_rad_s, in.d_hat_Nm};
    for (R x : xs) {
      if (!(x == x && x - x == R(0))) {
        out.valid = false;
        return out;
      }
    }
  }
  if (c.ff_on) {
    out.theta_i_rad = feedforward_apply(c.ff, st.ff, in.ref);
  } else {
    out.theta_i_rad = mul<typename S::angle>(c.ff.c0, in.ref.theta_d_rad);
  }
  Measurement<S> m;
  m.theta_rad = in.theta_rad;
  m.theta_dot_rad_s = in.theta_dot_rad_s;
  if (c.svf_on) {
    out.filter = svf_apply(c.svf, st.svf, in.theta_rad);
    m.theta_ddot_rad_s2 = out.filter.theta_ddot_rad_s2;
    if (c.velocity_from_svf) m.theta_dot_rad_s = out.filter.theta_dot_rad_s;
  }
  const V bias = c.d_on ? mul<V>(c.d_gain, in.d_hat_Nm) : V{};
  switch (c.scheme) {
    case Scheme::kPosition:
      out.loops = scheme1_apply(c.s1, st.s1, out.theta_i_rad, m, bias);
      out.saturated = st.s1.pi.saturated;
      break;
    case Scheme::kPositionVelocity:
      out.loops = scheme2_apply(c.s2, st.s2, out.theta_i_rad, m, bias);
      out.saturated = st.s2.pi.saturated;
      break;
    case Scheme::kPositionVelocityAcceleration:
      out.loops = scheme3_apply(c.s3, st.s3, out.theta_i_rad, m, bias);
      out.saturated = st.s3.pi.saturated;
      break;
  }
  out.v_c_V = out.loops.v_c_V;
  return out;
}

// The three scalar sets are compiled once, in the library (src/instances.cpp): callers link
// that copy, so its size is the real cost on a board and a profiler sees one function.
#define DSERVO_SERVO_EXTERN(SET)                                                                  \
  extern template ServoConfigResult<SET> make_servo_config<SET>(const Design&, const ServoOptions&); \
  extern template void servo_reset<SET>(const ServoConfig<SET>&, ServoState<SET>&, SET::angle,     \
                                        SET::volt);                                                \
  extern template ServoOutput<SET> servo_apply<SET>(const ServoConfig<SET>&, ServoState<SET>&,     \
                                                    const ServoInput<SET>&);
DSERVO_SERVO_EXTERN(FloatScalars<float>)
DSERVO_SERVO_EXTERN(FloatScalars<double>)
DSERVO_SERVO_EXTERN(FixedScalars)
#undef DSERVO_SERVO_EXTERN

}  // namespace dservo::control
