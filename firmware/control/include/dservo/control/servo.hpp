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
// A gain must be finite and, in fixed point, representable (QGain keeps 31 significant bits
// for any magnitude; only NaN/inf and exponents beyond +-200 are refused).
constexpr bool gain_ok(double g) { return is_finite(g) && (g == 0 || (g > -1e30 && g < 1e30)); }
}  // namespace detail

template <class S>
ServoConfigResult<S> make_servo_config(const Design& d, const ServoOptions& o) {
  using G = typename S::gain;
  ServoConfigResult<S> r;
  auto bad = [&r](ServoConfigStatus s, const char* f) {
    r.status = s;
    r.field = f;
    return r;
  };
  if (!is_finite(o.period_s) || !(o.period_s > 0) || o.period_s > 1.0) {
    return bad(ServoConfigStatus::kBadPeriod, "period_s");
  }
  if (!is_finite(o.v_max_V) || !(o.v_max_V > 0)) return bad(ServoConfigStatus::kBadLimit, "v_max_V");
  if constexpr (S::kFixed) {
    if (o.v_max_V >= S::volt::max_value() / 2) {  // headroom for p + I + bias
      return bad(ServoConfigStatus::kBadLimit, "v_max_V");
    }
  }
  const double gains[] = {d.K_P, d.T_P_s, d.K_V, d.T_V_s, d.K_A, d.T_A_s, d.k_TP, d.k_TV, d.k_TA,
                          o.disturbance_V_per_Nm};
  for (double g : gains) {
    if (!detail::gain_ok(g)) return bad(ServoConfigStatus::kBadGain, "gain");
  }
  ServoConfig<S>& c = r.config;
  c.scheme = d.scheme;
  const double T = o.period_s;
  switch (d.scheme) {
    case Scheme::kPosition:
      c.s1.k_TP = from_real<G>(d.k_TP);
      c.s1.pi = make_pi_config<S>(d.K_P, d.T_P_s, T, -o.v_max_V, o.v_max_V);
      break;
    case Scheme::kPositionVelocity:
      c.s2.k_TP = from_real<G>(d.k_TP);
      c.s2.k_TV = from_real<G>(d.k_TV);
      c.s2.K_P = from_real<G>(d.K_P);
      c.s2.pi = make_pi_config<S>(d.K_V, d.T_V_s, T, -o.v_max_V, o.v_max_V);
      break;
    case Scheme::kPositionVelocityAcceleration:
      c.s3.k_TP = from_real<G>(d.k_TP);
      c.s3.k_TV = from_real<G>(d.k_TV);
      c.s3.k_TA = from_real<G>(d.k_TA);
      c.s3.K_P = from_real<G>(d.K_P);
      c.s3.K_V = from_real<G>(d.K_V);
      c.s3.pi = make_pi_config<S>(d.K_A, d.T_A_s, T, -o.v_max_V, o.v_max_V);
      break;
  }
  const bool svf_given = o.svf.k1 > 0 && o.svf.k2 > 0;
  if ((o.svf.k1 != 0 || o.svf.k2 != 0) && !svf_given) return bad(ServoConfigStatus::kBadSvf, "svf");
  if (!svf_given && (d.scheme == Scheme::kPositionVelocityAcceleration ||
                     o.velocity == VelocitySource::kFilter)) {
    return bad(ServoConfigStatus::kSvfMissing, "svf");
  }
  if (svf_given) {
    c.svf = make_svf_config<S>(o.svf, T);
    c.svf_on = true;
  }
  c.velocity_from_svf = o.velocity == VelocitySource::kFilter;

  const FeedforwardDesign f = feedforward_design(d);
  c.ff.c0 = from_real<G>(f.c0);
  c.ff_on = o.feedforward;
  if (o.feedforward) {
    c.ff.c1 = from_real<G>(f.c1);
    c.ff.c2 = from_real<G>(f.c2);
    c.ff.c3 = from_real<G>(f.c3);
    if (f.lag_T_s > 0) {
      c.ff.lag = true;
      // 1 - exp(-T/T_P) by its series; T/T_P < 1 here (T_P > T_m >> period in practice).
      const double x = T / f.lag_T_s;
      double term = x, sum = 0;
      for (int n = 1; n < 30; ++n) {
        sum += term;
        term *= -x / (n + 1);
      }
      c.ff.lag_alpha = from_real<G>(sum);
    }
  }
  c.d_on = o.disturbance_V_per_Nm != 0;
  c.d_gain = from_real<G>(o.disturbance_V_per_Nm);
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
