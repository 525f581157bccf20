// Writes the conformance vectors of the control core (conformance.hpp) from the host build's
// servo_apply: for each scheme and scalar set, the loop closed around a motor
// G(s) = k_m/(s(1 + s T_m)) (fine Euler sub-steps, a load-torque step) along a smooth reference,
// then a stretch of wild inputs (large errors, saturation, reversals). The inputs are stored in
// the scalar set's own representation, so the target replays exactly what the host computed.
// Usage: conformance_gen OUT.bin [STEPS]
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "conformance.hpp"

namespace {

using namespace dservo;
using namespace dservo::control;
using namespace dservo::conformance;

struct Case {
  const char* name;
  Scheme scheme;
  bool feedforward;
  double svf_omega_nf;  // 0: no filter
  bool velocity_from_filter;
  double d_gain;  // V per N m; 0: d_hat ignored
  double v_max_V;
};

class Writer {
 public:
  void put(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    bytes.insert(bytes.end(), b, b + n);
  }
  template <class T>
  void put(const T& v) {
    put(&v, sizeof v);
  }
  std::vector<std::uint8_t> bytes;
};

// A small deterministic generator (the vectors must not depend on the host's libc).
struct Lcg {
  std::uint64_t s = 0x2545F4914F6CDD1Dull;
  double uniform(double lo, double hi) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    const double u = static_cast<double>(s >> 11) * (1.0 / 9007199254740992.0);
    return lo + (hi - lo) * u;
  }
};

template <class S>
void write_case(Writer& w, const Case& c, ScalarSet set, std::uint32_t steps) {
  const MotorData motor{10.0, 2.0, 2.0, 0.01, 100.0, 50.0, 1.0};
  DesignSpec spec;
  spec.scheme = c.scheme;
  spec.omega_n_rad_s = 10.0;
  spec.zeta = c.scheme == Scheme::kPosition ? 0.0 : 0.8;  // scheme 1: zeta follows from T_m
  if (c.scheme == Scheme::kPosition) spec.T_P_s = 0.5;
  if (c.scheme == Scheme::kPositionVelocityAcceleration) spec.X_R = 2000.0;
  const DesignResult d = design_gains(motor, spec);
  if (!d.ok()) {
    std::fprintf(stderr, "conformance_gen: %s: design refused %s: %s\n", c.name, d.field, d.why);
    std::exit(2);
  }
  ServoOptions o;
  o.period_s = 1e-3;
  o.v_max_V = c.v_max_V;
  o.feedforward = c.feedforward;
  if (c.svf_omega_nf > 0) o.svf = SvfDesign::from_bandwidth(c.svf_omega_nf, 0.7);
  o.velocity = c.velocity_from_filter ? VelocitySource::kFilter : VelocitySource::kMeasured;
  o.disturbance_V_per_Nm = c.d_gain;
  const ServoConfigResult<S> r = make_servo_config<S>(d.design, o);
  if (!r.ok()) {
    std::fprintf(stderr, "conformance_gen: %s: make_servo_config refused %s\n", c.name, r.field);
    std::exit(2);
  }
  const ServoConfig<S> cfg = r.config;

  CaseHeader h{};
  static const char* const kSet[] = {"float", "double", "fixed"};
  std::snprintf(h.name, sizeof h.name, "%s/%s", c.name, kSet[static_cast<int>(set)]);
  h.scalar = static_cast<std::uint8_t>(set);
  h.scheme = static_cast<std::uint8_t>(static_cast<int>(c.scheme) + 1);
  h.steps = steps;
  h.config_size = Sizes<S>::config;
  h.input_size = Sizes<S>::input;
  h.volt_size = Sizes<S>::volt;
  h.angle_size = Sizes<S>::angle;
  w.put(h);
  w.put(cfg);

  const double theta0 = 0.3;
  const auto th0 = from_real<typename S::angle>(theta0);
  const auto v0 = from_real<typename S::volt>(0.0);
  w.put(th0);
  w.put(v0);
  ServoState<S> st;
  servo_reset(cfg, st, th0, v0);

  // The motor (motor side, k_m = G_v/k_v, T_m from the design), a load torque of 20 N m from
  // 40 % of the closed-loop stretch.
  const double k_m = d.design.k_m, T_m = d.design.T_m_s;
  const double load_V_per_Nm = motor.R_a_ohm / (motor.k_t_Nm_A * motor.G_v);
  double th = theta0, w_rad_s = 0, v = 0;
  Lcg rnd;
  const std::uint32_t closed = steps * 2 / 3;
  for (std::uint32_t k = 0; k < steps; ++k) {
    const double t = k * 1e-3;
    ServoInput<S> in;
    double qd = 0, qd1 = 0, qd2 = 0, qd3 = 0, meas = 0, meas_dot = 0, dhat = 0;
    if (k < closed) {
      // theta_d = theta0 + A (1 - cos(w t)) and its derivatives: smooth, every term used.
      const double A = 20.0, om = 3.0;
      qd = theta0 + A * (1 - std::cos(om * t));
      qd1 = A * om * std::sin(om * t);
      qd2 = A * om * om * std::cos(om * t);
      qd3 = -A * om * om * om * std::sin(om * t);
      const double load = k > closed * 2 / 5 ? 20.0 : 0.0;
      dhat = load;
      meas = th;
      meas_dot = w_rad_s;
      // Advance the motor over the period with v (the previous output), 20 sub-steps.
      for (int i = 0; i < 20; ++i) {
        const double dt = 1e-3 / 20;
        const double acc = (k_m * (v - load_V_per_Nm * load) - w_rad_s) / T_m;
        th += dt * w_rad_s;
        w_rad_s += dt * acc;
      }
    } else {
      qd = rnd.uniform(-3000, 3000);
      qd1 = rnd.uniform(-1e4, 1e4);
      qd2 = rnd.uniform(-4e5, 4e5);
      qd3 = rnd.uniform(-8e6, 8e6);
      meas = rnd.uniform(-3000, 3000);
      meas_dot = rnd.uniform(-1e4, 1e4);
      dhat = rnd.uniform(-2000, 2000);
    }
    in.ref.theta_d_rad = from_real<typename S::angle>(qd);
    in.ref.theta_dot_d_rad_s = from_real<typename S::rate>(qd1);
    in.ref.theta_ddot_d_rad_s2 = from_real<typename S::accel>(qd2);
    in.ref.theta_dddot_d_rad_s3 = from_real<typename S::jerk>(qd3);
    in.theta_rad = from_real<typename S::angle>(meas);
    in.theta_dot_rad_s = from_real<typename S::rate>(meas_dot);
    in.d_hat_Nm = from_real<typename S::torque>(dhat);
    const ServoOutput<S> out = servo_apply(cfg, st, in);
    v = to_real(out.v_c_V);
    const std::uint8_t flags =
        static_cast<std::uint8_t>((out.saturated ? 1u : 0u) | (out.valid ? 2u : 0u));
    w.put(in);
    w.put(out.v_c_V);
    w.put(out.theta_i_rad);
    w.put(flags);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: conformance_gen OUT.bin [STEPS]\n");
    return 2;
  }
  const std::uint32_t steps =
      argc > 2 ? static_cast<std::uint32_t>(std::strtoul(argv[2], nullptr, 10)) : 3000u;
  const Case cases[] = {
      {"scheme1-ff", Scheme::kPosition, true, 0, false, 0, 500},
      {"scheme2-ff-dhat", Scheme::kPositionVelocity, true, 0, false, 5.0, 500},
      {"scheme2-noff-sat", Scheme::kPositionVelocity, false, 0, false, 0, 20},
      {"scheme3-ff-svf", Scheme::kPositionVelocityAcceleration, true, 300, true, 5.0, 500},
  };
  Writer w;
  FileHeader fh{kMagic, kVersion, 0, 0};
  w.put(fh);
  std::uint32_t n = 0;
  for (const Case& c : cases) {
    write_case<FloatScalars<float>>(w, c, ScalarSet::kFloat, steps);
    write_case<FloatScalars<double>>(w, c, ScalarSet::kDouble, steps);
    write_case<FixedScalars>(w, c, ScalarSet::kFixed, steps);
    n += 3;
  }
  std::memcpy(w.bytes.data() + offsetof(FileHeader, cases), &n, sizeof n);
  std::FILE* f = std::fopen(argv[1], "wb");
  if (!f || std::fwrite(w.bytes.data(), 1, w.bytes.size(), f) != w.bytes.size() ||
      std::fclose(f) != 0) {
    std::fprintf(stderr, "conformance_gen: cannot write %s\n", argv[1]);
    return 2;
  }
  std::printf("conformance_gen: %u cases x %u steps, %zu bytes -> %s\n", n, steps, w.bytes.size(),
              argv[1]);
  return 0;
}
