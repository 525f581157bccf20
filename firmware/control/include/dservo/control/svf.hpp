// State variable filter of the paper's Fig. 7: reconstructs the acceleration (and a filtered
// position and velocity) from the position measurement.
//
//   theta_f'' = k1 (k2 (theta - theta_f) - theta_f')      =>  theta_f/theta = w^2/(s^2 + 2 z w s + w^2)
//   omega_nf = sqrt(k1 k2),  zeta_f = 1/2 sqrt(k1/k2)     (i.e. k1 = 2 z w, k2 = w/(2 z))
//
// Discretisation: exact for an input that is linear between samples (first-order hold,
// "ramp invariant"), from the matrix exponential of the filter augmented with the input and
// its slope, computed once at configuration time. The state at sample k is then the
// continuous filter's state at t_k, so theta_f'' evaluated from it and theta[k] carries no
// half-sample skew (a zero-order hold would put one there, and w^2 times that skew swamps the
// acceleration). Written in error form,
//   x[k] = x[k-1] + (Ad - I)(x[k-1] - [theta[k-1], 0]) + l (theta[k] - theta[k-1]),
// which keeps the increments small in fixed point and has unit DC gain by construction.
//
// Choose omega_nf a decade above the servo bandwidth (section 3.3); keep omega_nf * Ts below
// about 1 so the filter's phase at the servo bandwidth stays as designed.
#pragma once

#include "dservo/control/scalar.hpp"

namespace dservo::control {

struct SvfDesign {
  double k1 = 0;  // 1/s
  double k2 = 0;  // 1/s
  constexpr double omega_nf_rad_s() const { return sqrt_newton(k1 * k2); }
  constexpr double zeta_f() const { return 0.5 * sqrt_newton(k1 / k2); }
  static constexpr SvfDesign from_bandwidth(double omega_nf_rad_s, double zeta_f) {
    return SvfDesign{2.0 * zeta_f * omega_nf_rad_s, omega_nf_rad_s / (2.0 * zeta_f)};
  }
  // Freestanding square root for configuration-time use (no libm needed on a bare board).
  static constexpr double sqrt_newton(double x) {
    if (!(x > 0)) return 0;
    double r = x > 1 ? x : 1;
    for (int i = 0; i < 200; ++i) {
      const double n = 0.5 * (r + x / r);
      if (n == r) break;
      r = n;
    }
    return r;
  }
};

template <class S>
struct SvfConfig {
  typename S::gain m11{}, m12{}, m21{}, m22{};  // Ad - I
  typename S::gain l1{}, l2{};                  // response to the input's slope
  typename S::gain w2{};                        // k1*k2 = omega_nf^2
  typename S::gain two_zw{};                    // k1 = 2 zeta_f omega_nf
};

template <class S>
struct SvfState {
  typename S::angle_acc theta_f{};
  typename S::rate theta_dot_f{};
  typename S::angle theta_prev{};  // last input sample
};

template <class S>
struct SvfOutput {
  typename S::angle theta_rad{};
  typename S::rate theta_dot_rad_s{};
  typename S::accel theta_ddot_rad_s2{};
};

namespace detail {
// exp(F) for a 4x4 matrix by scaling and squaring with a Taylor series. Double precision,
// configuration time only. F = T [[A, B, 0], [0, 0, 1], [0, 0, 0]] with the filter's
// A = [[0, 1], [-w2, -k1]], B = [0, w2]: the augmented state [x, u, du/dt] of a ramp input.
// Returns (Ad - I) in m[0..3] (row major) and the slope response column in l[0..1], divided
// by T so that it multiplies (u[k] - u[k-1]).
// Returns false when the result is not a valid discretisation: the scaling did not bring the
// matrix into the series' range (w2 T or k1 T beyond about 1e17), a value is not finite, or
// the discrete filter Ad = I + m is not stable (|det Ad| < 1 and |tr Ad| < 1 + det Ad, which
// the exact exponential of a stable filter always satisfies).
constexpr bool svf_discretise(double w2, double k1, double T, double m[4], double l[2]) {
  double f[16] = {0, T, 0, 0, -w2 * T, -k1 * T, w2 * T, 0, 0, 0, 0, T, 0, 0, 0, 0};
  double norm = 0;
  for (double v : f) norm += v < 0 ? -v : v;
  int squarings = 0;
  while (norm > 0.25 && squarings < 60) {
    for (double& v : f) v *= 0.5;
    norm *= 0.5;
    ++squarings;
  }
  // E = exp(f) - I = sum_{n>=1} f^n/n!, kept without the identity for precision.
  double term[16] = {}, e[16] = {};
  for (int i = 0; i < 16; ++i) term[i] = e[i] = f[i];
  for (int n = 2; n < 30; ++n) {
    double next[16] = {};
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        double acc = 0;
        for (int k = 0; k < 4; ++k) acc += term[r * 4 + k] * f[k * 4 + c];
        next[r * 4 + c] = acc / n;
      }
    for (int i = 0; i < 16; ++i) {
      term[i] = next[i];
      e[i] += next[i];
    }
  }
  for (int q = 0; q < squarings; ++q) {  // (I + E)^2 - I = 2E + E^2
    double sq[16] = {};
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        double acc = 2 * e[r * 4 + c];
        for (int k = 0; k < 4; ++k) acc += e[r * 4 + k] * e[k * 4 + c];
        sq[r * 4 + c] = acc;
      }
    for (int i = 0; i < 16; ++i) e[i] = sq[i];
  }
  m[0] = e[0];
  m[1] = e[1];
  m[2] = e[4];
  m[3] = e[5];
  // Column 3 is the response to the slope r = du/dt; per unit of (u[k] - u[k-1]) = r T.
  l[0] = e[3] / T;
  l[1] = e[7] / T;
  if (norm > 0.25) return false;
  for (int i = 0; i < 4; ++i) {
    if (!is_finite(m[i])) return false;
  }
  if (!is_finite(l[0]) || !is_finite(l[1])) return false;
  const double a = 1 + m[0], b = m[1], c = m[2], d = 1 + m[3];
  const double det = a * d - b * c, tr = a + d;
  return (det < 0 ? -det : det) < 1 && (tr < 0 ? -tr : tr) < 1 + det;
}
}  // namespace detail

// Preconditions: k1 > 0, k2 > 0, period_s > 0.
template <class S>
constexpr SvfConfig<S> make_svf_config(const SvfDesign& d, double period_s) {
  double m[4] = {0, 0, 0, 0}, l[2] = {0, 0};
  const double w2 = d.k1 * d.k2;
  (void)detail::svf_discretise(w2, d.k1, period_s, m, l);  // make_servo_config checks it
  SvfConfig<S> c;
  using G = typename S::gain;
  c.m11 = from_real<G>(m[0]);
  c.m12 = from_real<G>(m[1]);
  c.m21 = from_real<G>(m[2]);
  c.m22 = from_real<G>(m[3]);
  c.l1 = from_real<G>(l[0]);
  c.l2 = from_real<G>(l[1]);
  c.w2 = from_real<G>(w2);
  c.two_zw = from_real<G>(d.k1);
  return c;
}

template <class S>
constexpr void svf_reset(SvfState<S>& st, typename S::angle theta_rad) {
  st.theta_f = convert<typename S::angle_acc>(theta_rad);
  st.theta_dot_f = typename S::rate{};
  st.theta_prev = theta_rad;
}

template <class S>
constexpr SvfOutput<S> svf_apply(const SvfConfig<S>& c, SvfState<S>& st,
                                 typename S::angle theta_rad) {
  using Ang = typename S::angle;
  using Wide = typename S::angle_acc;
  using Fine = typename S::angle_fine;
  using Rate = typename S::rate;
  using Acc = typename S::accel;
  // Differences in the fine format: the filter's lag is small, and w^2 amplifies its LSB.
  const Fine dev = convert<Fine>(st.theta_f - convert<Wide>(st.theta_prev));  // x1 - u[k-1]
  const Fine du = convert<Fine>(convert<Wide>(theta_rad) - convert<Wide>(st.theta_prev));
  const Rate v = st.theta_dot_f;
  st.theta_f = st.theta_f + mul<Wide>(c.m11, dev) + mul<Wide>(c.m12, v) + mul<Wide>(c.l1, du);
  st.theta_dot_f =
      st.theta_dot_f + mul<Rate>(c.m21, dev) + mul<Rate>(c.m22, v) + mul<Rate>(c.l2, du);
  st.theta_prev = theta_rad;
  const Fine lag = convert<Fine>(convert<Wide>(theta_rad) - st.theta_f);
  SvfOutput<S> out;
  out.theta_rad = convert<Ang>(st.theta_f);
  out.theta_dot_rad_s = st.theta_dot_f;
  out.theta_ddot_rad_s2 = mul<Acc>(c.w2, lag) - mul<Acc>(c.two_zw, st.theta_dot_f);
  return out;
}

}  // namespace dservo::control
