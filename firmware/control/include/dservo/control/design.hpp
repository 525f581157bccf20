// Gain design of section 3, from motor data and a specification, with the predicted
// disturbance rejection factor X_R and recovery time T_R.
//
// Motor (section 3, Fig. 2): I_T = I_m + b_avg / k_r^2, k_m = G_v / k_v (the paper takes G_v
// inside the controller gain, i.e. G_v = 1 gives k_m = 1/k_v), T_m = R_a I_T / (k_v k_t).
//
//   scheme 1: T_P given (> T_m, else Fig. 4a: unstable) and one of omega_n or zeta. For
//             T_P >> T_m the zero at -1/T_P nearly cancels the slow real pole and the
//             dominant pair obeys T_m s^2 + s + k_m K_P k_TP T_P = 0, so
//             omega_n^2 = k_m K_P k_TP T_P / T_m and zeta omega_n = 1/(2 T_m).
//             X_R = K_P k_TP (11), T_R = T_P (12).
//   scheme 2: T_V = T_m; K_V k_TV = 2 zeta omega_n / k_m (15); K_P k_TP K_V = omega_n^2 / k_m (16);
//             X_R = K_P k_TP K_V (18), T_R = max(T_m, 1/(zeta omega_n)) (19).
//   scheme 3: 2 K_P k_TP / k_TV = omega_n / zeta (24); 1 + k_m K_A k_TA = k_m X_R / omega_n^2 (25);
//             K_P k_TP K_V K_A = X_R (26); T_A = T_m by default (exact cancellation), or a
//             smaller T_A when k_m K_A k_TA T_A >> T_m and k_m K_A k_TA >> 1;
//             T_R = max(T_A, 1/(zeta omega_n)) (23).
//
// Configuration-time code in double precision; returns a status, never throws.
#pragma once

#include "dservo/control/schemes.hpp"

namespace dservo::control {

struct MotorData {
  double R_a_ohm = 0;         // armature resistance
  double k_t_Nm_A = 0;        // torque constant
  double k_v_V_s_rad = 0;     // voltage (back-EMF) constant
  double I_m_kg_m2 = 0;       // rotor inertia
  double k_r = 0;             // gear ratio (|k_r| > 0; the sign of a reversing gear is the drive's)
  double b_avg_kg_m2 = 0;     // average link inertia b_ii seen at the joint
  double G_v = 1;             // amplifier voltage gain
};

// Section 3: the motor as the loops see it. I_T = I_m + b_avg / k_r^2 (the average link
// inertia seen through the gear; k_r squared, so its sign does not matter), k_m = G_v / k_v,
// T_m = R_a I_T / (k_v k_t). No checks: design_gains checks the data first.
struct MotorConstants {
  double I_T_kg_m2 = 0, k_m = 0, T_m_s = 0;
};
constexpr MotorConstants motor_constants(const MotorData& m) {
  const double I_T = m.I_m_kg_m2 + m.b_avg_kg_m2 / (m.k_r * m.k_r);
  return MotorConstants{I_T, m.G_v / m.k_v_V_s_rad, m.R_a_ohm * I_T / (m.k_v_V_s_rad * m.k_t_Nm_A)};
}

struct DesignSpec {
  Scheme scheme = Scheme::kPositionVelocity;
  double omega_n_rad_s = 0;  // 0 = not given (scheme 1 may give zeta instead)
  double zeta = 0;           // 0 = not given (scheme 1 may give omega_n instead)
  double X_R = 0;            // scheme 3
  double T_P_s = 0;          // scheme 1
  double T_A_s = 0;          // scheme 3; 0 = T_m
  double k_TP = 1, k_TV = 1, k_TA = 1;
};

struct Design {
  Scheme scheme = Scheme::kPositionVelocity;
  double I_T_kg_m2 = 0, k_m = 0, T_m_s = 0;
  double K_P = 0, T_P_s = 0;  // scheme 1: PI K_P (1 + s T_P)/s; schemes 2, 3: proportional K_P
  double K_V = 0, T_V_s = 0;  // scheme 2: PI; scheme 3: proportional K_V
  double K_A = 0, T_A_s = 0;  // scheme 3: PI
  double k_TP = 1, k_TV = 0, k_TA = 0;
  double omega_n_rad_s = 0, zeta = 0;
  double X_R = 0, T_R_s = 0;
  // Scheme 3 with T_A != T_m: k_m K_A k_TA T_A / T_m, which must be >> 1 for (20) to hold.
  double high_gain_ratio = 0;
  bool tf_exact = true;  // (9)/(13)/(20) hold exactly (scheme 1: approximation, T_P >> T_m)
};

// What the firmware can realise: every gain K_P, K_V, K_A and every time constant (T_m and the
// PI zeros T_P, T_V, T_A) of a design lies in these closed ranges. design_gains refuses a
// result outside them (kNotRealisable), the firmware configuration refuses given gains
// outside them, and make_servo_config converts only what they admit.
struct Interval {
  double lo;
  double hi;
  constexpr bool contains(double x) const { return x == x && x >= lo && x <= hi; }
};
inline constexpr Interval kRealisableGain{1e-9, 1e9};
inline constexpr Interval kRealisableTime_s{1e-6, 100.0};

enum class DesignStatus : uint8_t {
  kOk,
  kBadValue,       // a field is NaN, infinite, or outside (lower, upper)
  kUnstableTp,     // scheme 1 with T_P <= T_m (Fig. 4a)
  kXrTooSmall,     // scheme 3: X_R <= omega_n^2 / k_m would need K_A k_TA <= 0 (25)
  kOverdetermined, // scheme 1 given both omega_n and zeta
  kUnderdetermined,
  kNotRealisable,  // a result (field) is not finite or outside kRealisableGain / kRealisableTime_s
};

// What went wrong, for a message a person can act on: field, the value, the allowed range.
struct DesignResult {
  DesignStatus status = DesignStatus::kOk;
  const char* field = "";  // e.g. "R_a_ohm", "T_P_s"
  double value = 0;
  double lower = 0;        // allowed open range (lower, upper); upper = 0 means unbounded
  double upper = 0;
  const char* why = "";
  Design design{};
  constexpr bool ok() const { return status == DesignStatus::kOk; }
};

DesignResult design_gains(const MotorData& motor, const DesignSpec& spec);

// Feedforward coefficients of (27)-(29) for a design (c0 = k_TP, c1, c2, c3 and the lag T_P).
struct FeedforwardDesign {
  double c0 = 0, c1 = 0, c2 = 0, c3 = 0;
  double lag_T_s = 0;  // 0: no lag
};
FeedforwardDesign feedforward_design(const Design& d);

}  // namespace dservo::control
