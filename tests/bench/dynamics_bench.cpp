// ns per evaluation of B(q), C(q,q̇)q̇ and g(q) for the six-joint PUMA 560:
//   Ours/...: dservo::sim::Dynamics::terms (one kinematics pass, B by Newton-Euler columns,
//             C q̇ and g by Newton-Euler), rotors excluded and included;
//   Kdl:      KDL::ChainDynParam JntToMass + JntToCoriolis + JntToGravity (joint inertia
//             k_r² I_m on the diagonal).
// The last line prints the ratio KDL / ours (links only), measured in the same run.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <kdl/chain.hpp>
#include <kdl/chaindynparam.hpp>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"

namespace {

using dservo::sim::JointMatrix;
using dservo::sim::JointVector;

const dservo::sim::ArmModel& puma() {
  static const dservo::sim::ArmModel m =
      dservo::sim::load_model_file(std::string(DSERVO_SIM_MODELS_DIR) + "/puma560.yaml");
  return m;
}

// 64 random states, cycled, so that no evaluation can be folded away.
struct States {
  States() {
    std::mt19937 rng(2024);
    std::uniform_real_distribution<double> u(-1.5, 1.5);
    for (int k = 0; k < 64; ++k) {
      JointVector a(6), b(6);
      for (int i = 0; i < 6; ++i) {
        a[i] = u(rng);
        b[i] = u(rng);
      }
      q.push_back(a);
      qd.push_back(b);
    }
  }
  std::vector<JointVector> q, qd;
};

void Ours(benchmark::State& state, dservo::sim::RotorTerms rotors) {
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

void Kdl(benchmark::State& state) {
  KDL::Chain chain;
  for (const auto& j : puma().joints) {
    const auto& I = j.link.inertia_kg_m2;
    const double kr = j.drive.gear_ratio;
    chain.addSegment(KDL::Segment(
        KDL::Joint(KDL::Joint::RotZ, 1.0, 0.0, kr * kr * j.drive.rotor_inertia_kg_m2),
        KDL::Frame::DH(j.dh.a_m, j.dh.alpha_rad, j.dh.d_m, j.dh.theta_offset_rad),
        KDL::RigidBodyInertia(j.link.mass_kg,
                              KDL::Vector(j.link.com_m.x(), j.link.com_m.y(), j.link.com_m.z()),
                              KDL::RotationalInertia(I(0, 0), I(1, 1), I(2, 2), 0, 0, 0))));
  }
  KDL::ChainDynParam dyn(chain, KDL::Vector(0, 0, -9.81));
  const States s;
  std::vector<KDL::JntArray> q, qd;
  for (int k = 0; k < 64; ++k) {
    KDL::JntArray a(6), b(6);
    for (unsigned i = 0; i < 6; ++i) {
      a(i) = s.q[static_cast<std::size_t>(k)][i];
      b(i) = s.qd[static_cast<std::size_t>(k)][i];
    }
    q.push_back(a);
    qd.push_back(b);
  }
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

// Console output as usual, plus the per-benchmark ns per iteration for the final ratio.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      if (r.run_type == Run::RT_Iteration && r.iterations > 0) {
        ns[r.benchmark_name()] = r.GetAdjustedRealTime();
      }
    }
  }
  std::map<std::string, double> ns;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::RegisterBenchmark("Ours/links", Ours, dservo::sim::RotorTerms::kExcluded);
  benchmark::RegisterBenchmark("Ours/links+rotors", Ours, dservo::sim::RotorTerms::kIncluded);
  benchmark::RegisterBenchmark("Kdl/ChainDynParam", Kdl);
  benchmark::Initialize(&argc, argv);
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const auto ours = reporter.ns.find("Ours/links");
  const auto ours_r = reporter.ns.find("Ours/links+rotors");
  const auto kdl = reporter.ns.find("Kdl/ChainDynParam");
  if (ours != reporter.ns.end() && kdl != reporter.ns.end() && ours_r != reporter.ns.end()) {
    std::printf(
        "PUMA 560 B + C(q,qd)qd + g: ours %.0f ns (with rotors %.0f ns), KDL %.0f ns; "
        "KDL/ours = %.2f (with rotors %.2f)\n",
        ours->second, ours_r->second, kdl->second, kdl->second / ours->second,
        kdl->second / ours_r->second);
  }
  benchmark::Shutdown();
  return 0;
}
