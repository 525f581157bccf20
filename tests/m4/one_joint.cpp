// The control core of one joint as a Cortex-M4F image holds it, for its size: the scalar set
// DSERVO_M4_SET (0 float, 2 fixed), the tick (servo_reset, servo_apply) and, with
// DSERVO_M4_DESIGN, the start-up configuration (design_gains, make_servo_config). Built beside
// an image with an empty loop (DSERVO_M4_SET unset); the difference of the two is the core's.
// Inputs come from volatile memory in the set's own representation (raw Q words for fixed
// point, float), so nothing is folded away and no double conversion is counted that a board
// would not do per tick; never run, only measured.
#include <cstdint>

#include "dservo/control/servo.hpp"

#ifdef DSERVO_M4_SET
namespace c = dservo::control;
#if DSERVO_M4_SET == 2
using S = c::FixedScalars;
#else
using S = c::FloatScalars<float>;
#endif

volatile double g_in[7];  // configuration inputs (start-up only)
#if DSERVO_M4_SET == 2
volatile std::int32_t g_tick_in[7];
volatile std::int32_t g_out;
template <class T>
T in_at(int i) {
  return T::from_raw(g_tick_in[i]);
}
std::int32_t out_of(S::volt v) { return v.raw; }
#else
volatile float g_tick_in[7];
volatile float g_out;
template <class T>
T in_at(int i) {
  return g_tick_in[i];
}
float out_of(float v) { return v; }
#endif
c::ServoConfig<S> g_cfg;  // one joint's configuration and state: .bss, as on a board
c::ServoState<S> g_state;

int main() {
#ifdef DSERVO_M4_DESIGN
  const c::MotorData motor{g_in[0], g_in[1], g_in[2], g_in[3], g_in[4], g_in[5], 1.0};
  c::DesignSpec spec;
  spec.scheme = c::Scheme::kPositionVelocityAcceleration;
  spec.omega_n_rad_s = g_in[6];
  spec.zeta = 0.8;
  spec.X_R = 2000;
  const c::DesignResult d = c::design_gains(motor, spec);
  c::ServoOptions o;
  o.v_max_V = 500;
  o.svf = c::SvfDesign::from_bandwidth(300, 0.7);
  g_cfg = c::make_servo_config<S>(d.design, o).config;
#endif
  c::servo_reset(g_cfg, g_state, in_at<S::angle>(0), S::volt{});
  for (;;) {
    c::ServoInput<S> in;
    in.ref.theta_d_rad = in_at<S::angle>(0);
    in.ref.theta_dot_d_rad_s = in_at<S::rate>(1);
    in.ref.theta_ddot_d_rad_s2 = in_at<S::accel>(2);
    in.ref.theta_dddot_d_rad_s3 = in_at<S::jerk>(3);
    in.theta_rad = in_at<S::angle>(4);
    in.theta_dot_rad_s = in_at<S::rate>(5);
    in.d_hat_Nm = in_at<S::torque>(6);
    g_out = out_of(c::servo_apply(g_cfg, g_state, in).v_c_V);
  }
}
#else
volatile std::uint32_t g_tick;
int main() {
  for (;;) g_tick = g_tick + 1;
}
#endif
