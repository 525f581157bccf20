// The PUMA 560's dynamics, side by side in one run:
//
//   Terms/...: B(q), C(q,q̇)q̇ and g(q): dservo::sim::Dynamics::terms (one kinematics pass, B by
//              Newton-Euler columns) with rotors excluded and included, against KDL's
//              ChainDynParam JntToMass + JntToCoriolis + JntToGravity.
//   Fd/...:    the plant step's forward dynamics q̈(q, q̇, τ): the articulated-body algorithm
//              (Dynamics::forward_dynamics_aba, what the plant integrates) and B + LLT
//              (Dynamics::forward_dynamics), rotors included, against KDL's ChainFdSolver_RNE
//              (mass matrix + Newton-Euler bias + LDL solve) on the same chain with the
//              rotors as KDL can express them (joint inertia k_r² I_m on the diagonal).
//   Plant/...: Plant::advance of one 1 ms period on the default scenario's kind of motion
//              (tests/sim/reference_motion.hpp) for several RK4 sub-step counts, with the
//              integration error of that count against a fine-step reference (200 sub-steps,
//              5 µs) as counters: on that motion, on the plant test's six-joint sinusoids and
//              the worst of the hard six-joint sinusoids; and the simulated seconds per second.
//
// The last lines print the ratios and the sub-step table, all from this run.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <kdl/chainfdsolver_recursive_newton_euler.hpp>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/plant.hpp"
#include "kdl_reference.hpp"
#include "reference_motion.hpp"

namespace {

using dservo::sim::ForwardDynamics;
using dservo::sim::JointMatrix;
using dservo::sim::JointVector;
using dservo::sim::RotorTerms;

const dservo::sim::ArmModel& puma() {
  static const dservo::sim::ArmModel m =
      dservo::sim::load_model_file(dservo::sim::test::model_path("puma560.yaml"));
  return m;
}

// 64 random states and torques, cycled, so that no evaluation can be folded away.
struct States {
  States() {
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> u(-1.5, 1.5);
    for (int k = 0; k < 64; ++k) {
      JointVector a(6), b(6), t(6);
      for (int i = 0; i < 6; ++i) {
        a[i] = u(rng);
        b[i] = u(rng);
        t[i] = 40.0 * u(rng);
      }
      q.push_back(a);
      qd.push_back(b);
      tau.push_back(t);
    }
  }
  std::vector<JointVector> q, qd, tau;
};

std::vector<KDL::JntArray> to_kdl(const std::vector<JointVector>& v) {
  std::vector<KDL::JntArray> out;
  for (const JointVector& x : v) out.push_back(dservo::sim::test::to_kdl(x));
  return out;
}

void TermsOurs(benchmark::State& state, RotorTerms rotors) {
  const dservo::sim::Dynamics dyn(puma(), rotors);
  const States s;
  JointMatrix B;
  JointVector c(6), g(6);
  std::size_t k = 0;
  for (auto _ : state) {
    dyn.terms(s.q[k], s.qd[k], B, c, g);
    benchmark::DoNotOptimize(B.data());
    benchmark::DoNotOptimize(c.data());
    benchmark::DoNotOptimize(g.data());
    k = (k + 1) & 63u;
  }
}

void TermsKdl(benchmark::State& state) {
  const KDL::Chain chain = dservo::sim::test::kdl_chain(puma(), true);
  KDL::ChainDynParam dyn(chain, KDL::Vector(0, 0, -9.81));
  const States s;
  const std::vector<KDL::JntArray> q = to_kdl(s.q), qd = to_kdl(s.qd);
  KDL::JntSpaceInertiaMatrix M(6);
  KDL::JntArray c(6), g(6);
  std::size_t k = 0;
  for (auto _ : state) {
    dyn.JntToMass(q[k], M);
    dyn.JntToCoriolis(q[k], qd[k], c);
    dyn.JntToGravity(q[k], g);
    benchmark::DoNotOptimize(M.data.data());
    benchmark::DoNotOptimize(c.data.data());
    benchmark::DoNotOptimize(g.data.data());
    k = (k + 1) & 63u;
  }
}

void FdOurs(benchmark::State& state, ForwardDynamics method, RotorTerms rotors) {
  const dservo::sim::Dynamics dyn(puma(), rotors);
  const States s;
  JointVector qdd(6);
  std::size_t k = 0;
  for (auto _ : state) {
    dyn.forward_dynamics(method, s.q[k], s.qd[k], s.tau[k], 0u, qdd);
    benchmark::DoNotOptimize(qdd.data());
    k = (k + 1) & 63u;
  }
}

void FdKdl(benchmark::State& state) {
  const KDL::Chain chain = dservo::sim::test::kdl_chain(puma(), true);
  KDL::ChainFdSolver_RNE fd(chain, KDL::Vector(0, 0, -9.81));
  const States s;
  const std::vector<KDL::JntArray> q = to_kdl(s.q), qd = to_kdl(s.qd), tau = to_kdl(s.tau);
  const KDL::Wrenches no_wrench(chain.getNrOfSegments(), KDL::Wrench::Zero());
  KDL::JntArray qdd(6);
  std::size_t k = 0;
  for (auto _ : state) {
    fd.CartToJnt(q[k], qd[k], tau[k], no_wrench, qdd);
    benchmark::DoNotOptimize(qdd.data.data());
    k = (k + 1) & 63u;
  }
}

// Integration error of `substeps` against the fine-step reference, on the default scenario's
// kind of motion, the six-joint sinusoids of the plant test, and the worst of the hard
// six-joint sinusoids (computed once per sub-step count; deterministic).
struct Accuracy {
  dservo::sim::test::Deviation scenario, sinusoid, hard;
};
constexpr int kReferenceSubsteps = 200;

dservo::sim::PlantConfig config_with(int substeps, ForwardDynamics method) {
  dservo::sim::PlantConfig c;
  c.substeps = substeps;
  c.forward_dynamics = method;
  return c;
}

struct References {
  References() {
    using namespace dservo::sim::test;
    const auto cfg = config_with(kReferenceSubsteps, ForwardDynamics::kArticulatedBody);
    scenario = scenario_motion(puma(), cfg);
    sinusoid = sinusoid_motion(puma(), cfg);
    for (const Sinusoids& s : hard_sinusoids())
      hard.push_back(sinusoid_motion(puma(), cfg, 1.0, s));
  }
  dservo::sim::test::MotionRecord scenario, sinusoid;
  std::vector<dservo::sim::test::MotionRecord> hard;
};

const References& references() {
  static const References r;
  return r;
}

const Accuracy& accuracy(int substeps) {
  static std::map<int, Accuracy> cache;
  auto it = cache.find(substeps);
  if (it != cache.end()) return it->second;
  using namespace dservo::sim::test;
  const References& ref = references();
  const auto cfg = config_with(substeps, ForwardDynamics::kArticulatedBody);
  Accuracy a;
  a.scenario = deviation(puma(), scenario_motion(puma(), cfg), ref.scenario);
  a.sinusoid = deviation(puma(), sinusoid_motion(puma(), cfg), ref.sinusoid);
  const std::vector<Sinusoids> hard = hard_sinusoids();
  for (std::size_t k = 0; k < hard.size(); ++k) {
    const Deviation d = deviation(puma(), sinusoid_motion(puma(), cfg, 1.0, hard[k]), ref.hard[k]);
    a.hard.q_rad = std::max(a.hard.q_rad, d.q_rad);
    a.hard.qd_rad_s = std::max(a.hard.qd_rad_s, d.qd_rad_s);
    a.hard.motor_counts = std::max(a.hard.motor_counts, d.motor_counts);
  }
  return cache.emplace(substeps, a).first->second;
}

void PlantAdvance(benchmark::State& state, ForwardDynamics method) {
  const int substeps = static_cast<int>(state.range(0));
  const Accuracy& acc = accuracy(substeps);
  // The reference run's voltages, replayed: the plant moves as in the scenario.
  const auto& volts = references().scenario.v_c_V;
  dservo::sim::Plant plant(puma(), config_with(substeps, method));
  plant.set_locked_joints(0b111000u);
  JointVector q0(6);
  q0 << 0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0;
  plant.reset(q0, JointVector::Zero(6));
  std::size_t k = 0;
  for (auto _ : state) {
    plant.set_command_voltages(volts[k]);
    plant.advance(1e-3);
    benchmark::DoNotOptimize(plant.true_state().q_rad.data());
    if (++k == volts.size()) {
      k = 0;
      plant.reset(q0, JointVector::Zero(6));
    }
  }
  state.counters["err_q_rad"] = acc.scenario.q_rad;
  state.counters["err_counts"] = acc.scenario.motor_counts;
  state.counters["err_qd_rad_s"] = acc.scenario.qd_rad_s;
  state.counters["sin_err_counts"] = acc.sinusoid.motor_counts;
  state.counters["hard_err_counts"] = acc.hard.motor_counts;
}

// Console output as usual, plus what the summary needs.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    // One figure per benchmark: the median when repeated (--benchmark_repetitions), else the run.
    for (const Run& r : runs) {
      const bool median = r.run_type == Run::RT_Aggregate && r.aggregate_name == "median";
      const std::string name = r.run_name.str();
      if ((r.run_type == Run::RT_Iteration && r.iterations > 0 && medians.count(name) == 0) ||
          median) {
        ns[name] = r.GetAdjustedRealTime();
        cpu_ns[name] = r.GetAdjustedCPUTime();
        counters[name] = r.counters;
        if (median) medians.insert(name);
      }
    }
  }
  double get(const std::string& name) const {
    const auto it = ns.find(name);
    return it == ns.end() ? 0.0 : it->second;
  }
  double cpu(const std::string& name) const {
    const auto it = cpu_ns.find(name);
    return it == cpu_ns.end() ? 0.0 : it->second;
  }
  std::map<std::string, double> ns, cpu_ns;
  std::set<std::string> medians;
  std::map<std::string, benchmark::UserCounters> counters;
};

const int kSubsteps[] = {1, 2, 3, 4, 5, 6, 8, 10, 20};

// --ir-loop=KIND:COUNT runs one thing COUNT times inside an ir_loop_* function and exits,
// for counting instructions (valgrind --tool=callgrind, then the inclusive Ir of that
// function / COUNT; set-up is outside it): fd-aba, fd-llt, fd-kdl (one forward dynamics of
// the PUMA with rotors), advance-N / advance-llt-N (one 1 ms Plant::advance with N sub-steps,
// ABA / B + LLT, on the default scenario's kind of motion).
[[gnu::noinline]] double ir_loop_fd(const dservo::sim::Dynamics& dyn, ForwardDynamics method,
                                    const States& s, int count) {
  JointVector qdd(6);
  double sink = 0.0;
  for (int k = 0; k < count; ++k) {
    const auto i = static_cast<std::size_t>(k & 63);
    dyn.forward_dynamics(method, s.q[i], s.qd[i], s.tau[i], 0u, qdd);
    sink += qdd[0];
  }
  return sink;
}

[[gnu::noinline]] double ir_loop_kdl(KDL::ChainFdSolver_RNE& fd,
                                     const std::vector<KDL::JntArray>& q,
                                     const std::vector<KDL::JntArray>& qd,
                                     const std::vector<KDL::JntArray>& tau,
                                     const KDL::Wrenches& f_ext, int count) {
  KDL::JntArray out(6);
  double sink = 0.0;
  for (int k = 0; k < count; ++k) {
    const auto i = static_cast<std::size_t>(k & 63);
    fd.CartToJnt(q[i], qd[i], tau[i], f_ext, out);
    sink += out(0);
  }
  return sink;
}

[[gnu::noinline]] double ir_loop_advance(dservo::sim::Plant& plant,
                                         const std::vector<JointVector>& volts, int count) {
  double sink = 0.0;
  for (int k = 0; k < count; ++k) {
    plant.set_command_voltages(volts[static_cast<std::size_t>(k) % volts.size()]);
    plant.advance(1e-3);
    sink += plant.true_state().q_rad[0];
  }
  return sink;
}

double ir_loop(const std::string& kind, int count) {
  const States s;
  if (kind == "fd-aba" || kind == "fd-llt") {
    const dservo::sim::Dynamics dyn(puma(), RotorTerms::kIncluded);
    return ir_loop_fd(
        dyn, kind == "fd-aba" ? ForwardDynamics::kArticulatedBody : ForwardDynamics::kMassMatrix, s,
        count);
  }
  if (kind == "fd-kdl") {
    const KDL::Chain chain = dservo::sim::test::kdl_chain(puma(), true);
    KDL::ChainFdSolver_RNE fd(chain, KDL::Vector(0, 0, -9.81));
    const KDL::Wrenches no_wrench(chain.getNrOfSegments(), KDL::Wrench::Zero());
    return ir_loop_kdl(fd, to_kdl(s.q), to_kdl(s.qd), to_kdl(s.tau), no_wrench, count);
  }
  if (kind.rfind("advance-", 0) == 0) {
    // advance-N (ABA) or advance-llt-N (B + LLT)
    const bool llt = kind.rfind("advance-llt-", 0) == 0;
    const auto cfg =
        config_with(std::stoi(kind.substr(llt ? 12 : 8)),
                    llt ? ForwardDynamics::kMassMatrix : ForwardDynamics::kArticulatedBody);
    const auto volts = dservo::sim::test::scenario_motion(puma(), cfg).v_c_V;
    dservo::sim::Plant plant(puma(), cfg);
    plant.set_locked_joints(0b111000u);
    JointVector q0(6);
    q0 << 0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0;
    plant.reset(q0, JointVector::Zero(6));
    return ir_loop_advance(plant, volts, count);
  }
  std::fprintf(stderr, "--ir-loop: unknown kind '%s'\n", kind.c_str());
  return 0.0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::string(argv[1]).rfind("--ir-loop=", 0) == 0) {
    const std::string arg = std::string(argv[1]).substr(10);
    const auto colon = arg.find(':');
    const std::string kind = arg.substr(0, colon);
    const int count = colon == std::string::npos ? 10000 : std::stoi(arg.substr(colon + 1));
    const double sink = ir_loop(kind, count);
    std::printf("ir_loop %s x %d (checksum %g): Ir per call = inclusive Ir of ir_loop_* / %d\n",
                kind.c_str(), count, sink, count);
    return 0;
  }
  benchmark::RegisterBenchmark("Terms/ours/links", TermsOurs, RotorTerms::kExcluded);
  benchmark::RegisterBenchmark("Terms/ours/links+rotors", TermsOurs, RotorTerms::kIncluded);
  benchmark::RegisterBenchmark("Terms/kdl/ChainDynParam", TermsKdl);
  benchmark::RegisterBenchmark("Fd/aba/rotors", FdOurs, ForwardDynamics::kArticulatedBody,
                               RotorTerms::kIncluded);
  benchmark::RegisterBenchmark("Fd/llt/rotors", FdOurs, ForwardDynamics::kMassMatrix,
                               RotorTerms::kIncluded);
  benchmark::RegisterBenchmark("Fd/aba/links", FdOurs, ForwardDynamics::kArticulatedBody,
                               RotorTerms::kExcluded);
  benchmark::RegisterBenchmark("Fd/kdl/ChainFdSolver_RNE", FdKdl);
  auto* sweep = benchmark::RegisterBenchmark("Plant/advance/aba", PlantAdvance,
                                             ForwardDynamics::kArticulatedBody);
  for (const int n : kSubsteps) sweep->Arg(n);
  benchmark::RegisterBenchmark("Plant/advance/llt", PlantAdvance, ForwardDynamics::kMassMatrix)
      ->Arg(dservo::sim::PlantConfig{}.substeps)
      ->Arg(10);  // the plant's step before the ABA
  benchmark::Initialize(&argc, argv);
  SummaryReporter rep;
  benchmark::RunSpecifiedBenchmarks(&rep);

  const double t_ours = rep.get("Terms/ours/links"), t_ours_r = rep.get("Terms/ours/links+rotors");
  const double t_kdl = rep.get("Terms/kdl/ChainDynParam");
  if (t_ours > 0 && t_ours_r > 0 && t_kdl > 0) {
    std::printf(
        "PUMA 560 B + C(q,qd)qd + g: ours %.0f ns (with rotors %.0f ns), KDL %.0f ns; "
        "KDL/ours = %.2f (with rotors %.2f)\n",
        t_ours, t_ours_r, t_kdl, t_kdl / t_ours, t_kdl / t_ours_r);
  }
  const double aba = rep.get("Fd/aba/rotors"), llt = rep.get("Fd/llt/rotors");
  const double aba_l = rep.get("Fd/aba/links"), kdl = rep.get("Fd/kdl/ChainFdSolver_RNE");
  if (aba > 0 && llt > 0 && kdl > 0) {
    const double aba_c = rep.cpu("Fd/aba/rotors"), kdl_c = rep.cpu("Fd/kdl/ChainFdSolver_RNE");
    std::printf(
        "PUMA 560 forward dynamics, rotors (wall time): ABA %.0f ns, B + LLT %.0f ns, KDL "
        "ChainFdSolver_RNE %.0f ns (ABA links only %.0f ns); KDL/ABA = %.2f, (B + LLT)/ABA = "
        "%.2f; CPU time: ABA %.0f ns, KDL %.0f ns, KDL/ABA = %.2f\n",
        aba, llt, kdl, aba_l, kdl / aba, llt / aba, aba_c, kdl_c, kdl_c / aba_c);
  }
  bool header = false;
  for (const int n : kSubsteps) {
    const std::string name = "Plant/advance/aba/" + std::to_string(n);
    const auto it = rep.counters.find(name);
    if (it == rep.counters.end()) continue;
    if (!header) {
      std::printf(
          "RK4 sub-steps per 1 ms period, PUMA 560 with rotors, ABA; error against %d sub-steps "
          "(counts: motor encoder counts), cost per simulated second (CPU time):\n"
          "%8s %7s | %-34s | %-20s | %12s %14s\n"
          "%8s %7s | %11s %8s %13s | %9s %10s | %12s %14s\n",
          kReferenceSubsteps, "", "", "default scenario kind, 2 s", "six joints", "", "",
          "substeps", "h_us", "max|dq|_rad", "counts", "max|dqd|_rad_s", "0.3s_cnt", "hard_cnt",
          "us_per_sim_s", "sim_s_per_cpu_s");
      header = true;
    }
    const auto& c = it->second;
    const double cpu_ns_per_period = rep.cpu(name);
    std::printf("%8d %7.1f | %11.2e %8.2e %13.2e | %9.2e %10.2e | %12.1f %14.1f\n", n, 1000.0 / n,
                c.at("err_q_rad").value, c.at("err_counts").value, c.at("err_qd_rad_s").value,
                c.at("sin_err_counts").value, c.at("hard_err_counts").value, cpu_ns_per_period,
                1e6 / cpu_ns_per_period);
  }
  const int def = dservo::sim::PlantConfig{}.substeps;
  const double adv_aba = rep.cpu("Plant/advance/aba/" + std::to_string(def));
  const double adv_llt = rep.cpu("Plant/advance/llt/" + std::to_string(def));
  const double adv_llt10 = rep.cpu("Plant/advance/llt/10");
  if (adv_aba > 0 && adv_llt > 0 && adv_llt10 > 0) {
    std::printf(
        "Plant::advance per 1 ms period (CPU time): ABA at the default %d sub-steps %.0f ns, "
        "B + LLT at %d %.0f ns, B + LLT at 10 (the step before) %.0f ns; %.2fx and %.2fx "
        "the ABA's\n",
        def, adv_aba, def, adv_llt, adv_llt10, adv_llt / adv_aba, adv_llt10 / adv_aba);
  }
  if (rep.counters.count("Plant/advance/aba/" + std::to_string(def)) != 0) {
    // The reference itself: 200 against 1000 sub-steps on the six-joint sinusoids.
    using namespace dservo::sim::test;
    const auto fine = sinusoid_motion(puma(), config_with(1000, ForwardDynamics::kArticulatedBody));
    const Deviation d = deviation(puma(), references().sinusoid, fine);
    std::printf(
        "reference check: %d against 1000 sub-steps, six-joint sinusoids: max|dq| = %.2e rad "
        "(%.2e counts)\n",
        kReferenceSubsteps, d.q_rad, d.motor_counts);
  }
  benchmark::Shutdown();
  return 0;
}
