// Linear feedforward of section 4, eqs. (27)-(29): the reference input theta_i of Fig. 3 is
// computed from the desired motor-side trajectory theta_d and its analytic derivatives so that
// the closed loops (9), (13), (20) track theta_d exactly within the linear model:
//
//   (27) theta_i = k_TP theta_d + s^2 (1 + s T_m) / (k_m K_P (1 + s T_P)) theta_d
//   (28) theta_i = k_TP theta_d + s k_TV / K_P theta_d + s^2 / (k_m K_P K_V) theta_d
//   (29) theta_i = k_TP theta_d + s k_TV / K_P theta_d + (1 + k_m K_A k_TA) s^2 / (k_m K_P K_V K_A) theta_d
//
// In (27) the improper s^2 (1 + s T_m) is taken from the analytic acceleration and jerk,
// c2 theta_d'' + c3 theta_d''' with c2 = 1/(k_m K_P), c3 = T_m/(k_m K_P), and the remaining
// 1/(1 + s T_P) is a proper first-order lag, discretised exactly for an input held over the
// sample (pole exp(-Ts/T_P)). Without feedforward theta_i = k_TP theta_d.
#pragma once

#include "dservo/control/scalar.hpp"

namespace dservo::control {

// 1 - exp(-x) for x >= 0, the feedforward lag's coefficient at x = period/T_P, without libm and
// for every x: a series where x is small (no cancellation), else exp(-x) from exp(-x/2^k)
// squared k times. Always in [0, 1): no value of the period or T_P can make it blow up.
constexpr double one_minus_exp_neg(double x) {
  if (!(x > 0)) return 0;
  if (x < 0.5) {
    double term = x, sum = 0;
    for (int n = 1; n < 30; ++n) {
      sum += term;
      term *= -x / (n + 1);
    }
    return sum;
  }
  int k = 0;
  double y = x;
  while (y > 0.5 && k < 2000) {
    y *= 0.5;
    ++k;
  }
  double e = 1, term = 1;  // exp(-y), y <= 0.5
  for (int n = 1; n < 30; ++n) {
    term *= -y / n;
    e += term;
  }
  for (int i = 0; i < k; ++i) e *= e;
  return 1 - e;
}

template <class S>
struct Reference {
  typename S::angle theta_d_rad{};
  typename S::rate theta_dot_d_rad_s{};
  typename S::accel theta_ddot_d_rad_s2{};
  typename S::jerk theta_dddot_d_rad_s3{};
};

template <class S>
struct FeedforwardConfig {
  typename S::gain c0{};  // k_TP
  typename S::gain c1{};  // s term
  typename S::gain c2{};  // s^2 term
  typename S::gain c3{};  // s^3 term (scheme 1 only)
  bool lag = false;       // scheme 1: the 1/(1 + s T_P) lag on the c2, c3 part
  typename S::gain lag_alpha{};  // 1 - exp(-Ts/T_P)
};

template <class S>
struct FeedforwardState {
  typename S::angle lag_out{};
};

template <class S>
constexpr typename S::angle feedforward_apply(const FeedforwardConfig<S>& c,
                                              FeedforwardState<S>& st, const Reference<S>& r) {
  using Ang = typename S::angle;
  const Ang base = mul<Ang>(c.c0, r.theta_d_rad);
  Ang dyn = mul<Ang>(c.c1, r.theta_dot_d_rad_s) + mul<Ang>(c.c2, r.theta_ddot_d_rad_s2) +
            mul<Ang>(c.c3, r.theta_dddot_d_rad_s3);
  if (c.lag) {
    st.lag_out = st.lag_out + mul<Ang>(c.lag_alpha, dyn - st.lag_out);
    dyn = st.lag_out;
  }
  return base + dyn;
}

}  // namespace dservo::control
