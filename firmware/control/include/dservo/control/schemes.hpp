// The three decentralized schemes of section 3, each closed around the motor
// G(s) = k_m / (s (1 + s T_m)) of eq. (8) (theta is the motor-side position), Fig. 3:
//
//   scheme 1 (3.1): C_P = K_P (1 + s T_P)/s,  C_V = 1,                 C_A = 1,     k_TV = k_TA = 0
//   scheme 2 (3.2): C_P = K_P,                C_V = K_V (1 + s T_V)/s, C_A = 1,     k_TA = 0
//   scheme 3 (3.3): C_P = K_P,                C_V = K_V,               C_A = K_A (1 + s T_A)/s
//
// Each takes theta_i, the reference input of Fig. 3 (k_TP * theta_d without feedforward, or
// the feedforward-modified input of (27)-(29), see feedforward.hpp), the measurements, and a
// bias voltage added where the disturbance enters (the model-based disturbance feedforward,
// (R_a/k_t) d_hat). The output is the amplifier input voltage v_c, saturated; the amplifier
// gain G_v is embedded in the inmost controller's gain, as in the paper.
#pragma once

#include "dservo/control/pi.hpp"
#include "dservo/control/scalar.hpp"

namespace dservo::control {

enum class Scheme : uint8_t { kPosition = 1, kPositionVelocity = 2, kPositionVelocityAcceleration = 3 };

template <class S>
struct Measurement {
  typename S::angle theta_rad{};          // k_TP multiplies this
  typename S::rate theta_dot_rad_s{};     // k_TV multiplies this (schemes 2, 3)
  typename S::accel theta_ddot_rad_s2{};  // k_TA multiplies this (scheme 3)
};

// Signals inside the loops, for telemetry and tests.
template <class S>
struct LoopSignals {
  typename S::angle e_position{};  // theta_i - k_TP theta
  typename S::rate u_position{};   // C_P output (schemes 2, 3): velocity reference
  typename S::accel u_velocity{};  // C_V output (scheme 3): acceleration reference
  typename S::volt v_c_V{};        // output
};

// --- Scheme 1: position feedback, PI on the position loop -----------------------------------
template <class S>
struct Scheme1Config {
  typename S::gain k_TP{};
  PiConfig<S> pi{};  // K_P, T_P
};
template <class S>
struct Scheme1State {
  PiState<S> pi{};
};
template <class S>
constexpr LoopSignals<S> scheme1_apply(const Scheme1Config<S>& c, Scheme1State<S>& st,
                                       typename S::angle theta_i, const Measurement<S>& m,
                                       typename S::volt bias_V) {
  LoopSignals<S> s;
  s.e_position = theta_i - mul<typename S::angle>(c.k_TP, m.theta_rad);
  s.v_c_V = pi_apply(c.pi, st.pi, s.e_position, bias_V);
  return s;
}

// --- Scheme 2: position + velocity feedback, PI on the velocity loop ------------------------
template <class S>
struct Scheme2Config {
  typename S::gain k_TP{}, k_TV{};
  typename S::gain K_P{};
  PiConfig<S> pi{};  // K_V, T_V (= T_m: the zero cancels the motor pole, Fig. 5)
};
template <class S>
struct Scheme2State {
  PiState<S> pi{};
};
template <class S>
constexpr LoopSignals<S> scheme2_apply(const Scheme2Config<S>& c, Scheme2State<S>& st,
                                       typename S::angle theta_i, const Measurement<S>& m,
                                       typename S::volt bias_V) {
  using Rate = typename S::rate;
  LoopSignals<S> s;
  s.e_position = theta_i - mul<typename S::angle>(c.k_TP, m.theta_rad);
  s.u_position = mul<Rate>(c.K_P, s.e_position);
  const Rate e_v = s.u_position - mul<Rate>(c.k_TV, m.theta_dot_rad_s);
  s.v_c_V = pi_apply(c.pi, st.pi, e_v, bias_V);
  return s;
}

// --- Scheme 3: position + velocity + acceleration feedback, PI on the acceleration loop -----
template <class S>
struct Scheme3Config {
  typename S::gain k_TP{}, k_TV{}, k_TA{};
  typename S::gain K_P{}, K_V{};
  PiConfig<S> pi{};  // K_A, T_A
};
template <class S>
struct Scheme3State {
  PiState<S> pi{};
};
template <class S>
constexpr LoopSignals<S> scheme3_apply(const Scheme3Config<S>& c, Scheme3State<S>& st,
                                       typename S::angle theta_i, const Measurement<S>& m,
                                       typename S::volt bias_V) {
  using Rate = typename S::rate;
  using Acc = typename S::accel;
  LoopSignals<S> s;
  s.e_position = theta_i - mul<typename S::angle>(c.k_TP, m.theta_rad);
  s.u_position = mul<Rate>(c.K_P, s.e_position);
  s.u_velocity = mul<Acc>(c.K_V, s.u_position - mul<Rate>(c.k_TV, m.theta_dot_rad_s));
  const Acc e_a = s.u_velocity - mul<Acc>(c.k_TA, m.theta_ddot_rad_s2);
  s.v_c_V = pi_apply(c.pi, st.pi, e_a, bias_V);
  return s;
}

}  // namespace dservo::control
