// ns per joint per tick of the control law, each scheme, float / double / fixed point.
#include <benchmark/benchmark.h>

#include "dservo/control/servo.hpp"

namespace {

using namespace dservo::control;

template <class S>
void BM_Tick(benchmark::State& state) {
  const auto scheme = static_cast<Scheme>(state.range(0));
  const MotorData m{10.0, 2.0, 2.0, 0.01, 100.0, 100.0, 1.0};
  DesignSpec sp;
  sp.scheme = scheme;
  sp.omega_n_rad_s = 10;
  sp.zeta = scheme == Scheme::kPosition ? 0.0 : 0.8;
  sp.T_P_s = 0.5;
  sp.X_R = 800;
  const Design d = design_gains(m, sp).design;
  ServoOptions o;
  o.v_max_V = 100;
  o.svf = SvfDesign::from_bandwidth(200.0, 1.0);
  o.disturbance_V_per_Nm = 5.0;
  const ServoConfig<S> c = make_servo_config<S>(d, o).config;
  ServoState<S> st;
  servo_reset(c, st, typename S::angle{}, typename S::volt{});
  ServoInput<S> in;
  double t = 0;
  for (auto _ : state) {
    t += 1e-3;
    in.ref.theta_d_rad = from_real<typename S::angle>(t);
    in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(1.0);
    in.theta_rad = from_real<typename S::angle>(t * 0.999);
    ServoOutput<S> out = servo_apply(c, st, in);
    benchmark::DoNotOptimize(out);
    if (t > 100) t = 0;
  }
}

BENCHMARK_TEMPLATE(BM_Tick, FloatScalars<float>)->DenseRange(1, 3)->ArgName("scheme");
BENCHMARK_TEMPLATE(BM_Tick, FloatScalars<double>)->DenseRange(1, 3)->ArgName("scheme");
BENCHMARK_TEMPLATE(BM_Tick, FixedScalars)->DenseRange(1, 3)->ArgName("scheme");

}  // namespace

BENCHMARK_MAIN();
