// Classical fourth-order Runge-Kutta step for a fixed-size state (no allocation).
#pragma once

namespace dservo::sim {

/// x ← x + h/6 (k1 + 2k2 + 2k3 + k4), with deriv(x, dxdt) writing dx/dt. The input held over
/// the step is the caller's business (the plant holds v_c constant: zero-order hold).
template <typename State, typename Deriv>
void rk4_step(State& x, double h_s, Deriv&& deriv) {
  State k1, k2, k3, k4, tmp;
  deriv(x, k1);
  tmp = x + (0.5 * h_s) * k1;
  deriv(tmp, k2);
  tmp = x + (0.5 * h_s) * k2;
  deriv(tmp, k3);
  tmp = x + h_s * k3;
  deriv(tmp, k4);
  x += (h_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace dservo::sim
