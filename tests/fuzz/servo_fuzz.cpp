// servo_apply with random configurations and inputs, in fixed point and in float and double.
// A configuration is whatever make_servo_config accepts (gains, time constants, period, limit,
// filter and feedforward drawn over and beyond their designed ranges, from design_gains or
// given directly); the inputs lie within the ranges of the fixed-point formats (scalar.hpp),
// plus NaN and infinities for the float sets. Invariants: no undefined behaviour (UBSan: no
// signed overflow, no shift out of range, no float-to-int overflow), every output finite and
// within +-v_max, a non-finite float input rejected without touching the output.
#include <cmath>
#include <limits>

#include "dservo/control/servo.hpp"
#include "fuzz_support.hpp"

namespace ctl = dservo::control;
using dservo::fuzz::Bytes;

namespace {

double signal(Bytes& in, double range) {
  return range * static_cast<double>(static_cast<int16_t>(in.u16())) / 32767.0;
}

struct Case {
  ctl::Design design;
  ctl::ServoOptions options;
};

Case make_case(Bytes& in) {
  Case c;
  const auto scheme = static_cast<ctl::Scheme>(1 + in.u8() % 3);
  if (in.u8() & 1) {
    ctl::MotorData m{in.magnitude(0.1, 100), in.magnitude(0.01, 10), in.magnitude(0.01, 10),
                     in.magnitude(1e-5, 1), in.magnitude(1, 500), std::fabs(in.magnitude(1e-3, 1e3)),
                     in.magnitude(0.1, 100)};
    ctl::DesignSpec sp;
    sp.scheme = scheme;
    sp.omega_n_rad_s = in.magnitude(0.1, 1e3);
    sp.zeta = in.magnitude(0.1, 5);
    sp.X_R = in.magnitude(1, 1e8);
    sp.T_P_s = in.magnitude(1e-3, 10);
    if (scheme == ctl::Scheme::kPosition && (in.u8() & 1)) sp.zeta = 0;
    else if (scheme == ctl::Scheme::kPosition) sp.omega_n_rad_s = 0;
    const ctl::DesignResult r = ctl::design_gains(m, sp);
    if (r.ok()) {
      c.design = r.design;
    } else {
      c.design.scheme = scheme;
    }
  } else {
    ctl::Design& d = c.design;
    d.scheme = scheme;
    d.k_m = in.magnitude(1e-6, 1e6);
    d.T_m_s = in.magnitude(1e-6, 100);
    d.K_P = in.magnitude(1e-9, 1e9);
    d.T_P_s = in.magnitude(1e-6, 100);
    d.K_V = in.magnitude(1e-9, 1e9);
    d.T_V_s = in.magnitude(1e-6, 100);
    d.K_A = in.magnitude(1e-9, 1e9);
    d.T_A_s = in.magnitude(1e-6, 100);
    d.k_TP = (in.u8() & 1) ? 1.0 : in.magnitude(1e-3, 1e3);
    d.k_TV = (in.u8() & 1) ? 1.0 : in.magnitude(1e-3, 1e3);
    d.k_TA = (in.u8() & 1) ? 1.0 : in.magnitude(1e-3, 1e3);
  }
  ctl::ServoOptions& o = c.options;
  o.period_s = in.magnitude(1e-5, 1);
  o.v_max_V = in.magnitude(1e-3, 2000);
  o.feedforward = in.u8() & 1;
  if (in.u8() & 1) {
    o.svf.k1 = in.magnitude(1, 1e5);
    o.svf.k2 = in.magnitude(1, 1e5);
  }
  o.velocity = (in.u8() & 1) ? ctl::VelocitySource::kFilter : ctl::VelocitySource::kMeasured;
  o.disturbance_V_per_Nm = (in.u8() & 1) ? in.magnitude(1e-3, 1e3) : 0.0;
  return c;
}

template <class S>
void run(const Case& c, Bytes in, const char* set) {
  const ctl::ServoConfigResult<S> r = ctl::make_servo_config<S>(c.design, c.options);
  if (!r.ok()) return;
  using ctl::from_real;
  ctl::ServoState<S> st;
  ctl::servo_reset(r.config, st, from_real<typename S::angle>(signal(in, 4000)),
                   from_real<typename S::volt>(signal(in, c.options.v_max_V)));
  // The limit as the set holds it (fixed point rounds v_max to its LSB).
  const double v_max = ctl::to_real(from_real<typename S::volt>(c.options.v_max_V));
  for (int k = 0; k < 64 && !in.empty(); ++k) {
    ctl::ServoInput<S> x;
    const uint8_t how = in.u8();
    double v[7] = {signal(in, 4000), signal(in, 16000), signal(in, 5e5), signal(in, 8e6),
                   signal(in, 4000), signal(in, 16000), signal(in, 2000)};
    const bool poison = !S::kFixed && (how & 0x0F) == 0x0F;
    if (poison) {
      v[(how >> 5) % 7] = (how & 0x10) ? std::numeric_limits<double>::quiet_NaN()
                                       : std::numeric_limits<double>::infinity();
    }
    x.ref.theta_d_rad = from_real<typename S::angle>(v[0]);
    x.ref.theta_dot_d_rad_s = from_real<typename S::rate>(v[1]);
    x.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(v[2]);
    x.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(v[3]);
    x.theta_rad = from_real<typename S::angle>(v[4]);
    x.theta_dot_rad_s = from_real<typename S::rate>(v[5]);
    x.d_hat_Nm = from_real<typename S::torque>(v[6]);
    const ctl::ServoOutput<S> out = ctl::servo_apply(r.config, st, x);
    const double u = ctl::to_real(out.v_c_V);
    FUZZ_CHECK(std::isfinite(u), "v_c not finite (%s, scheme %d, step %d; K_P %g K_V %g T_V %g K_A %g T_A %g k_m %g T_m %g; period %g v_max %g ff %d svf %g %g d %g)",
               set, int(c.design.scheme), k, c.design.K_P, c.design.K_V, c.design.T_V_s, c.design.K_A,
               c.design.T_A_s, c.design.k_m, c.design.T_m_s, c.options.period_s, c.options.v_max_V,
               int(c.options.feedforward), c.options.svf.k1, c.options.svf.k2, c.options.disturbance_V_per_Nm);
    FUZZ_CHECK(std::fabs(u) <= v_max, "|v_c| = %g beyond v_max %g (%s)", u, v_max, set);
    if (poison) FUZZ_CHECK(!out.valid && u == 0, "a non-finite input was not rejected");
    if (!poison) FUZZ_CHECK(out.valid, "a finite input was rejected");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  const Case c = make_case(in);
  run<ctl::FixedScalars>(c, in, "fixed");
  run<ctl::FloatScalars<float>>(c, in, "float");
  run<ctl::FloatScalars<double>>(c, in, "double");
  return 0;
}
