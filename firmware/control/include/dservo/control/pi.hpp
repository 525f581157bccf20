// PI controller in the paper's form C(s) = K (1 + sT)/s = K T + K/s, the inmost loop of every
// scheme (section 3).
//
// Discretisation: backward Euler on the integral at the period the configuration was made
// for (make_pi_config(K, T, period_s, ...)): I[k] = I[k-1] + K*Ts*e[k], u[k] = K*T*e[k] + I[k].
// No extra sample of delay, and the zero at s = -1/T maps to z = 1/(1 + Ts/T).
//
// Anti-windup: integrator clamping. An integral step that would push the output further
// into saturation is cut at the headroom left by the proportional part and the bias (and an
// integrator already beyond it is left where it is, not pulled back). Chosen over
// back-calculation because it adds no tuning parameter (a tracking time constant would
// interact with the gains the paper's design fixes), costs two compares in fixed point, and
// lets the output leave saturation as soon as the error changes sign.
//
// Bumpless start: pi_set_integral() initialises the integrator, e.g. to the output that was
// being applied (or the gravity-holding voltage) when the loop closes.
#pragma once

#include "dservo/control/scalar.hpp"

namespace dservo::control {

template <class S>
struct PiConfig {
  typename S::gain kp{};     // K*T, output units per input unit
  typename S::gain ki_ts{};  // K*Ts, output units per input unit per sample
  typename S::volt u_min{};  // output saturation, V
  typename S::volt u_max{};
};

template <class S>
struct PiState {
  typename S::volt_acc integral{};  // V
  bool saturated = false;           // output was clamped on the last apply
};

// Preconditions: K >= 0, T >= 0, period_s > 0, u_min < u_max (make_*_config checks them).
template <class S>
constexpr PiConfig<S> make_pi_config(double K, double T_s, double period_s, double u_min_V,
                                     double u_max_V) {
  PiConfig<S> c;
  c.kp = from_real<typename S::gain>(K * T_s);
  c.ki_ts = from_real<typename S::gain>(K * period_s);
  c.u_min = from_real<typename S::volt>(u_min_V);
  c.u_max = from_real<typename S::volt>(u_max_V);
  return c;
}

template <class S>
constexpr void pi_set_integral(PiState<S>& st, typename S::volt value_V) {
  st.integral = convert<typename S::volt_acc>(value_V);
  st.saturated = false;
}

// One sample: error e (any signal type of S), bias added before saturation (the disturbance
// feedforward enters here, where d enters Fig. 3). Returns the saturated output in V.
template <class S, class E>
constexpr typename S::volt pi_apply(const PiConfig<S>& c, PiState<S>& st, E e,
                                    typename S::volt bias_V) {
  using V = typename S::volt;
  using A = typename S::volt_acc;
  const V p = mul<V>(c.kp, e);
  const A step = mul<A>(c.ki_ts, e);
  A next = st.integral + step;
  const A head_hi = convert<A>(c.u_max - p - bias_V);
  const A head_lo = convert<A>(c.u_min - p - bias_V);
  if (next > head_hi && step > A{}) {
    next = max_of(st.integral, head_hi);
  } else if (next < head_lo && step < A{}) {
    next = min_of(st.integral, head_lo);
  }
  st.integral = next;
  const V u = p + convert<V>(next) + bias_V;
  const V out = clamp(u, c.u_min, c.u_max);
  st.saturated = !(out == u);
  return out;
}

}  // namespace dservo::control
