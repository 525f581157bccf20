// Test support: the motor of eq. (8) simulated finely, closed around the control core.
//
// The plant is integrated with classical RK4 at period/substeps (default 1/100 of the
// control period): that is the reference, not the controller's own discretisation. The
// voltage is held over each control period (zero-order hold), the disturbance torque d(t) is
// evaluated inside the period, and the measurements are taken at the sample instants.
//
//   T_m theta'' + theta' = k_m (v - Rd d),   Rd = R_a/(k_t G_v)  (Fig. 2/3, theta motor side)
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include "dservo/control/servo.hpp"

namespace dservo::test {

struct Motor {
  double k_m = 0.5;  // rad/(V s)
  double T_m_s = 0.05;
  double Rd_V_per_Nm = 5.0;  // R_a/k_t
};

struct Trace {
  std::vector<double> t_s, theta_rad, theta_d_rad, v_V, theta_ddot_f;
  double max_abs_error() const {
    double m = 0;
    for (size_t i = 0; i < t_s.size(); ++i)
      m = std::fmax(m, std::fabs(theta_d_rad[i] - theta_rad[i]));
    return m;
  }
};

struct RefSample {
  double q = 0, qd = 0, qdd = 0, qddd = 0;
};

using RefFn = std::function<RefSample(double)>;
using DistFn = std::function<double(double)>;

template <class S>
control::ServoInput<S> make_input(const RefSample& r, double theta, double omega, double d_hat) {
  using namespace control;
  ServoInput<S> in;
  in.ref.theta_d_rad = from_real<typename S::angle>(r.q);
  in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(r.qd);
  in.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(r.qdd);
  in.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(r.qddd);
  in.theta_rad = from_real<typename S::angle>(theta);
  in.theta_dot_rad_s = from_real<typename S::rate>(omega);
  in.d_hat_Nm = from_real<typename S::torque>(d_hat);
  return in;
}

// Runs the servo for t_end seconds from rest at theta0 = ref(0).q. d_hat(t) is what the
// model-based feedforward would supply (nullptr: none).
template <class S>
Trace run_servo(const control::ServoConfig<S>& cfg, const Motor& m, double period_s, double t_end_s,
                const RefFn& ref, const DistFn& dist, const DistFn& d_hat = nullptr,
                int substeps = 100) {
  using namespace control;
  ServoState<S> st;
  double th = ref(0).q, om = 0;
  servo_reset(cfg, st, from_real<typename S::angle>(th), typename S::volt{});
  Trace tr;
  const auto n = static_cast<long>(std::llround(t_end_s / period_s));
  const double h = period_s / substeps;
  for (long k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) * period_s;
    const RefSample r = ref(t);
    const ServoOutput<S> out =
        servo_apply(cfg, st, make_input<S>(r, th, om, d_hat ? d_hat(t) : 0.0));
    const double v = to_real(out.v_c_V);
    tr.t_s.push_back(t);
    tr.theta_rad.push_back(th);
    tr.theta_d_rad.push_back(r.q);
    tr.v_V.push_back(v);
    tr.theta_ddot_f.push_back(to_real(out.filter.theta_ddot_rad_s2));
    for (int j = 0; j < substeps; ++j) {
      const double ts = t + j * h;
      auto f = [&](double tt, double w) {
        return (m.k_m * (v - m.Rd_V_per_Nm * dist(tt)) - w) / m.T_m_s;
      };
      const double k1t = om, k1w = f(ts, om);
      const double k2t = om + 0.5 * h * k1w, k2w = f(ts + 0.5 * h, om + 0.5 * h * k1w);
      const double k3t = om + 0.5 * h * k2w, k3w = f(ts + 0.5 * h, om + 0.5 * h * k2w);
      const double k4t = om + h * k3w, k4w = f(ts + h, om + h * k3w);
      th += h / 6 * (k1t + 2 * k2t + 2 * k3t + k4t);
      om += h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w);
    }
  }
  return tr;
}

// Exact step response of N(s)/D(s) (coefficients, highest power first, deg N < deg D) at t,
// through the controllable canonical form and the matrix exponential:
// y(t) = C A^-1 (e^{At} - I) B.
inline double step_response(const std::vector<double>& num, const std::vector<double>& den,
                            double t) {
  const int n = static_cast<int>(den.size()) - 1;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd B = Eigen::VectorXd::Zero(n);
  Eigen::RowVectorXd C = Eigen::RowVectorXd::Zero(n);
  const double a0 = den[0];
  for (int i = 0; i + 1 < n; ++i) A(i, i + 1) = 1.0;
  for (int j = 0; j < n; ++j) A(n - 1, j) = -den[static_cast<size_t>(n - j)] / a0;
  B(n - 1) = 1.0;
  // num padded to degree n-1: y = sum b_j x_{j+1}
  const int m = static_cast<int>(num.size());
  for (int j = 0; j < m; ++j) C(j) = num[static_cast<size_t>(m - 1 - j)] / a0;
  const Eigen::MatrixXd E = (A * t).exp();
  return (C * A.inverse() * (E - Eigen::MatrixXd::Identity(n, n)) * B)(0);
}

// Tail time constant of a decaying response: least-squares slope of log of the running
// maximum of |x| from the end (an envelope that also covers oscillatory tails), over the
// part where the envelope lies between hi and lo times its peak.
inline double tail_time_constant(const std::vector<double>& t, const std::vector<double>& x,
                                 double hi = 0.2, double lo = 0.005) {
  std::vector<double> env(x.size());
  double run = 0, peak = 0;
  for (size_t i = x.size(); i-- > 0;) {
    run = std::fmax(run, std::fabs(x[i]));
    env[i] = run;
    peak = std::fmax(peak, std::fabs(x[i]));
  }
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (env[i] <= hi * peak && env[i] >= lo * peak) {
      const double y = std::log(env[i]);
      sx += t[i];
      sy += y;
      sxx += t[i] * t[i];
      sxy += t[i] * y;
      ++n;
    }
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  return -1.0 / slope;
}

}  // namespace dservo::test

namespace dservo::test {

// The reference design of the control tests: the textbook drive (R_a 10, k_t 2, k_v 2,
// I_m 0.01, k_r 100, b_avg 100: T_m = 0.05 s, k_m = 0.5); scheme 1 with T_P = 0.5 s and
// omega_n = 20 rad/s, schemes 2 and 3 with omega_n = 10 rad/s, zeta = 0.8 (scheme 3: X_R = 800).
inline control::Design reference_design(control::Scheme s) {
  const control::MotorData m{10.0, 2.0, 2.0, 0.01, 100.0, 100.0, 1.0};
  control::DesignSpec sp;
  sp.scheme = s;
  sp.omega_n_rad_s = s == control::Scheme::kPosition ? 20.0 : 10.0;
  sp.zeta = s == control::Scheme::kPosition ? 0.0 : 0.8;
  sp.T_P_s = 0.5;
  sp.X_R = 800.0;
  return control::design_gains(m, sp).design;
}

}  // namespace dservo::test
