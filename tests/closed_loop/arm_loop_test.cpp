// sim tier: the decentralized servos closed around the coupled arm in one process (no bus):
// one control law per joint, each seeing only its own encoder (and tachometer), the coupling
// coming from the plant's rigid-body dynamics.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dservo/control/servo.hpp"
#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/plant.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace {

using namespace dservo;
using S = control::FloatScalars<double>;
constexpr double kPi = 3.141592653589793;
constexpr double kPeriod = 1e-3;

std::string model_path(const char* name) { return std::string(DSERVO_SOURCE_DIR) + "/host_sim/models/" + name; }

struct JointLaw {
  control::Design design;
  control::ServoConfig<S> cfg;
  control::ServoState<S> st;
  double k_r = 1, cpr = 1;
  double Rd = 0;  // R_a/(k_t G_v)
  double F_m = 0;
};

struct ArmRun {
  std::vector<double> t;
  std::vector<std::vector<double>> e_motor, q, d_true, v, w_motor;  // [joint][k]
  double max_abs_e(int j, double from = 0) const {
    double m = 0;
    for (size_t k = 0; k < t.size(); ++k) if (t[k] >= from) m = std::fmax(m, std::fabs(e_motor[static_cast<size_t>(j)][k]));
    return m;
  }
};

using RefFn = std::function<trajectory::Sample<double>(int joint, double t)>;

// Closes one control law per driven joint around the plant; joints not driven are held by a
// stiff law of their own (the same scheme), so the test needs no special plant mode.
ArmRun run_arm(const std::string& model_file, const std::vector<control::DesignSpec>& specs, bool ff,
            bool model_ff, const RefFn& ref, double t_end, const sim::JointVector& q0,
            double payload_at = -1, double payload_kg = 0) {
  const sim::ArmModel model = sim::load_model_file(model_file);
  sim::Plant plant(model);
  const int n = model.dof();
  const auto data = sim::drive_design_data(model);
  std::vector<JointLaw> laws(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const auto& dd = data[static_cast<size_t>(i)];
    JointLaw& L = laws[static_cast<size_t>(i)];
    const control::MotorData md{dd.R_a_ohm, dd.k_t_Nm_A, dd.k_v_V_s_rad, dd.I_m_kg_m2, dd.k_r, dd.b_bar_kg_m2, dd.G_v};
    const auto r = control::design_gains(md, specs[static_cast<size_t>(i)]);
    EXPECT_TRUE(r.ok()) << r.field << " " << r.why;
    L.design = r.design;
    control::ServoOptions o;
    o.period_s = kPeriod;
    o.v_max_V = model.joints[static_cast<size_t>(i)].drive.V_max_V / dd.G_v;
    o.feedforward = ff;
    o.svf = control::SvfDesign::from_bandwidth(200.0, 1.0);
    o.disturbance_V_per_Nm = model_ff ? dd.R_a_ohm / (dd.k_t_Nm_A * dd.G_v) : 0.0;
    const auto c = control::make_servo_config<S>(r.design, o);
    EXPECT_TRUE(c.ok()) << c.field;
    L.cfg = c.config;
    L.k_r = dd.k_r;
    L.cpr = static_cast<double>(model.joints[static_cast<size_t>(i)].drive.encoder_cpr);
    L.Rd = dd.R_a_ohm / (dd.k_t_Nm_A * dd.G_v);
    L.F_m = dd.F_m_Nm_s_rad;
  }
  plant.reset(q0, sim::JointVector::Zero(n));
  if (payload_at >= 0) {
    sim::Payload p;
    p.mass_kg = payload_kg;
    plant.schedule_payload_change(payload_at, p);
  }
  const sim::Dynamics dyn(model, sim::RotorTerms::kIncluded);
  const sim::JointVector b_bar = sim::average_inertia_kg_m2(model);
  for (int i = 0; i < n; ++i) {
    const double th = static_cast<double>(plant.measure().encoder_counts(i)) * 2 * kPi / laws[static_cast<size_t>(i)].cpr;
    control::servo_reset(laws[static_cast<size_t>(i)].cfg, laws[static_cast<size_t>(i)].st, th, 0.0);
  }
  ArmRun run;
  run.e_motor.resize(static_cast<size_t>(n));
  run.q.resize(static_cast<size_t>(n));
  run.d_true.resize(static_cast<size_t>(n));
  run.v.resize(static_cast<size_t>(n));
  run.w_motor.resize(static_cast<size_t>(n));
  sim::JointVector v(n), qd(n), qdd(n), qv(n), d(n);
  const auto steps = static_cast<long>(std::llround(t_end / kPeriod));
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * kPeriod;
    if (model_ff) {  // the planned d of (7) along the desired trajectory (what `dservo plan` writes)
      for (int i = 0; i < n; ++i) {
        const auto s = ref(i, t);
        qv(i) = s.q;
        qd(i) = s.qd;
        qdd(i) = s.qdd;
      }
      sim::coupling_torque_Nm(dyn, model, qv, qd, qdd, b_bar, d);
    }
    run.t.push_back(t);
    for (int i = 0; i < n; ++i) {
      JointLaw& L = laws[static_cast<size_t>(i)];
      const auto s = ref(i, t);
      control::ServoInput<S> in;
      in.ref.theta_d_rad = L.k_r * s.q;
      in.ref.theta_dot_d_rad_s = L.k_r * s.qd;
      in.ref.theta_ddot_d_rad_s2 = L.k_r * s.qdd;
      in.ref.theta_dddot_d_rad_s3 = L.k_r * s.qddd;
      in.theta_rad = static_cast<double>(plant.measure().encoder_counts(i)) * 2 * kPi / L.cpr;
      in.theta_dot_rad_s = plant.measure().motor_velocity_rad_s(i);
      // The joint's own viscous friction is part of the motor model it knows (F_m of (3)).
      in.d_hat_Nm = model_ff ? d(i) + L.F_m * L.k_r * s.qd : 0.0;
      const auto out = control::servo_apply(L.cfg, L.st, in);
      v(i) = out.v_c_V;
      run.e_motor[static_cast<size_t>(i)].push_back(plant.true_state().q_motor_rad(i) - L.k_r * s.q);
      run.q[static_cast<size_t>(i)].push_back(plant.true_state().q_rad(i));
      run.d_true[static_cast<size_t>(i)].push_back(plant.true_state().coupling_d_Nm(i));
      run.v[static_cast<size_t>(i)].push_back(v(i));
      run.w_motor[static_cast<size_t>(i)].push_back(plant.true_state().qd_motor_rad_s(i));
    }
    plant.set_command_voltages(v);
    plant.advance(kPeriod);
  }
  return run;
}

// The textbook's tra_4 (trapezoidal velocity), joints 1 and 2.
RefFn tra4() {
  trajectory::Trapezoid<double> j1, j2;
  trajectory::Trapezoid<double>::make(0.0, kPi / 2, 0.0, 1.0, 3 * kPi / 4, j1);
  trajectory::Trapezoid<double>::make(kPi / 4, kPi / 2, 0.0, 1.0, kPi / 3, j2);
  return [j1, j2](int i, double t) { return i == 0 ? j1.at(t) : j2.at(t); };
}

control::DesignSpec scheme2(double wn, double zeta) {
  control::DesignSpec s;
  s.scheme = control::Scheme::kPositionVelocity;
  s.omega_n_rad_s = wn;
  s.zeta = zeta;
  return s;
}

// Section 2: each joint sees the coupling as the disturbance d of (7). With the linear
// feedforward (28) the reference part of the error vanishes, so the tracking error left on
// the coupled arm is the response of the disturbance transfer function (17) to d (the true d,
// recorded by the plant): predicted here by integrating (17) finely, and compared.
TEST(ArmLoop, TrackingErrorOnTheCoupledArmIsTheDisturbanceResponseOf17) {
  const sim::JointVector q0 = (sim::JointVector(2) << 0.0, kPi / 4).finished();
  const ArmRun r = run_arm(model_path("textbook-2link-payload.yaml"), {scheme2(10, 0.8), scheme2(10, 0.8)}, true,
                        false, tra4(), 2.5, q0);
  const sim::ArmModel model = sim::load_model_file(model_path("textbook-2link-payload.yaml"));
  const auto data = sim::drive_design_data(model);
  for (int i = 0; i < 2; ++i) {
    const auto& dd = data[static_cast<size_t>(i)];
    const control::MotorData md{dd.R_a_ohm, dd.k_t_Nm_A, dd.k_v_V_s_rad, dd.I_m_kg_m2, dd.k_r, dd.b_bar_kg_m2, dd.G_v};
    const control::Design d = control::design_gains(md, scheme2(10, 0.8)).design;
    // State space of theta_dev: T_m x''' ... from (1 + sT_m)(s^2 + a1 s + a0) theta = -k_m Rd s D,
    // written as: motor T_m w' + w = k_m (u - Rd (d + F_m w)), with the PI velocity law
    // u = K_V (T_V e_v + integral), e_v = K_P (-theta) - w: the linear loop of Fig. 3.
    const double Rd = dd.R_a_ohm / (dd.k_t_Nm_A * dd.G_v);
    double th = 0, w = 0, I = 0, worst = 0, peak = 0;
    const size_t N = r.t.size();
    for (size_t k = 0; k + 1 < N; ++k) {
      // The disturbance the motor sees: d of (7) plus its own viscous friction F_m w (3).
      const auto ii = static_cast<size_t>(i);
      const double dk = r.d_true[ii][k] + dd.F_m_Nm_s_rad * r.w_motor[ii][k];
      const double dk1 = r.d_true[ii][k + 1] + dd.F_m_Nm_s_rad * r.w_motor[ii][k + 1];
      const int sub = 20;
      for (int j = 0; j < sub; ++j) {
        const double a = (j + 0.5) / sub;
        const double dist = dk + a * (dk1 - dk);
        const double ev = d.K_P * (-th) - w;
        const double u = d.K_V * (d.T_V_s * ev + I);
        const double h = kPeriod / sub;
        I += h * ev;
        const double wdot = (d.k_m * (u - Rd * dist) - w) / d.T_m_s;
        th += h * w;
        w += h * wdot;
      }
      const double err = r.e_motor[static_cast<size_t>(i)][k + 1];
      worst = std::fmax(worst, std::fabs(err - th));
      peak = std::fmax(peak, std::fabs(err));
    }
    // Within 2.5% of the peak error (measured 1.70% and 2.11%, deterministic): the rest is
    // encoder quantization, the 1 ms sampling and the zero-order hold, which (17) does not
    // contain.
    EXPECT_LT(worst, 0.025 * peak) << "joint " << i + 1 << " worst " << worst << " peak " << peak;
    std::printf("joint %d: peak error %.4g rad (motor side), |simulated - (17)| <= %.2f%% of it\n", i + 1, peak,
                100 * worst / peak);
    EXPECT_GT(peak, 1e-3);
  }
}

TEST(ArmLoop, LinearFeedforwardCutsTheTextbookTrackingErrorInCasesAAndB) {
  const sim::JointVector q0 = (sim::JointVector(2) << 0.0, kPi / 4).finished();
  for (auto [wn, z] : {std::pair{5.0, 0.5}, std::pair{10.0, 0.8}}) {
    const ArmRun noff = run_arm(model_path("textbook-2link-payload.yaml"), {scheme2(wn, z), scheme2(wn, z)}, false,
                             false, tra4(), 2.5, q0);
    const ArmRun ff = run_arm(model_path("textbook-2link-payload.yaml"), {scheme2(wn, z), scheme2(wn, z)}, true,
                           false, tra4(), 2.5, q0);
    for (int i = 0; i < 2; ++i) {
      EXPECT_LT(ff.max_abs_e(i), 0.5 * noff.max_abs_e(i)) << "omega_n " << wn << " joint " << i + 1;
      std::printf("case omega_n=%g: joint %d max |e| (joint side) %.4g rad without, %.4g rad with (28)\n", wn,
                  i + 1, noff.max_abs_e(i) / 100, ff.max_abs_e(i) / 100);
    }
  }
}

// The paper's last remark: the centralized model-based feedforward of d (7) removes most of
// what the decentralized loops had to reject.
TEST(ArmLoop, ModelBasedFeedforwardCutsTheCouplingErrorFurther) {
  const sim::JointVector q0 = (sim::JointVector(2) << 0.0, kPi / 4).finished();
  const ArmRun lin = run_arm(model_path("textbook-2link-payload.yaml"), {scheme2(10, 0.8), scheme2(10, 0.8)}, true,
                          false, tra4(), 2.5, q0);
  const ArmRun mb = run_arm(model_path("textbook-2link-payload.yaml"), {scheme2(10, 0.8), scheme2(10, 0.8)}, true,
                         true, tra4(), 2.5, q0);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(mb.max_abs_e(i), 0.2 * lin.max_abs_e(i)) << "joint " << i + 1;
    std::printf("joint %d max |e| %.4g rad with (28), %.4g rad with (28) + planned d\n", i + 1,
                lin.max_abs_e(i) / 100, mb.max_abs_e(i) / 100);
  }
}

// Inertia and load variations: a payload gripped in mid-move is rejected by the integral
// action; the error returns to its small unloaded level after the move.
TEST(ArmLoop, PayloadChangeInMidMoveIsRejected) {
  const sim::JointVector q0 = (sim::JointVector(2) << 0.0, kPi / 4).finished();
  control::DesignSpec s3;
  s3.scheme = control::Scheme::kPositionVelocityAcceleration;
  s3.omega_n_rad_s = 10;
  s3.zeta = 0.8;
  s3.X_R = 4 * 100 / 0.5;
  const ArmRun r = run_arm(model_path("textbook-2link.yaml"), {s3, s3}, true, false, tra4(), 3.0, q0, 0.5, 10.0);
  for (int i = 0; i < 2; ++i) {
    const double during = r.max_abs_e(i);
    const double after = r.max_abs_e(i, 2.5);
    EXPECT_LT(after, 0.05 * during) << "joint " << i + 1;
    EXPECT_LT(during / 100, 0.05) << "joint " << i + 1;  // stays within 0.05 rad at the joint
  }
}

// The PUMA 560's first three joints on the default scenario's quintic moves (wrist held by
// its own loops), each scheme: the linear feedforward cuts the error of every joint; the
// planned coupling torque (7) cuts the total further and never costs a joint more than 5%
// (where the error is down to the encoder and the Coulomb friction, which (7) does not hold).
TEST(ArmLoop, Puma560EverySchemeTracksBetterWithEachFeedforward) {
  const sim::JointVector q0 = (sim::JointVector(6) << 0.0, kPi / 4, -kPi / 2, 0.0, kPi / 4, 0.0).finished();
  trajectory::Quintic<double> m1, m2, m3;
  trajectory::Quintic<double>::make(0.0, 1.2, 0.2, 1.2, m1);
  trajectory::Quintic<double>::make(kPi / 4, kPi / 4 + 0.8, 0.2, 1.2, m2);
  trajectory::Quintic<double>::make(-kPi / 2, -kPi / 2 + 1.0, 0.2, 1.2, m3);
  const RefFn ref = [=](int i, double t) {
    if (i == 0) return m1.at(t);
    if (i == 1) return m2.at(t);
    if (i == 2) return m3.at(t);
    trajectory::Sample<double> s;
    s.q = q0(i);
    return s;
  };
  for (int scheme = 1; scheme <= 3; ++scheme) {
    double sum_b = 0, sum_c = 0;
    std::vector<control::DesignSpec> specs(6, scheme2(20, 0.8));
    for (int i = 0; i < 3; ++i) {
      control::DesignSpec& s = specs[static_cast<size_t>(i)];
      s.scheme = static_cast<control::Scheme>(scheme);
      if (scheme == 1) {
        s.omega_n_rad_s = 0;
        s.zeta = 0.7;
        s.T_P_s = 0.25;
      }
      if (scheme == 3) s.X_R = 4 * 20 * 20 / (4.0 / 0.23);
    }
    const ArmRun a = run_arm(model_path("puma560.yaml"), specs, false, false, ref, 2.0, q0);
    const ArmRun b = run_arm(model_path("puma560.yaml"), specs, true, false, ref, 2.0, q0);
    const ArmRun c = run_arm(model_path("puma560.yaml"), specs, true, true, ref, 2.0, q0);
    for (int i = 0; i < 3; ++i) {
      const double kr = std::fabs(sim::load_model_file(model_path("puma560.yaml")).joints[static_cast<size_t>(i)].drive.gear_ratio);
      std::printf("scheme %d joint %d max |e| (joint side, rad): none %.4g, linear %.4g, linear + planned d %.4g\n",
                  scheme, i + 1, a.max_abs_e(i) / kr, b.max_abs_e(i) / kr, c.max_abs_e(i) / kr);
      EXPECT_LT(b.max_abs_e(i), a.max_abs_e(i)) << "scheme " << scheme << " joint " << i + 1;
      EXPECT_LT(c.max_abs_e(i), 1.05 * b.max_abs_e(i)) << "scheme " << scheme << " joint " << i + 1;
      sum_b += b.max_abs_e(i) / kr;
      sum_c += c.max_abs_e(i) / kr;
    }
    EXPECT_LT(sum_c, 0.95 * sum_b) << "scheme " << scheme;
  }
}

}  // namespace
