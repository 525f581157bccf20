// dservo-sim dynamics, run as a process: its JSON output against KDL, and its refusals of bad
// input (exit status 2, message naming the flag or the file and the allowed range).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "dservo/sim/model.hpp"
#include "kdl_reference.hpp"
#include "run_command.hpp"

namespace dservo::sim {
namespace {

using Result = dservo::test::CommandResult;

// `dservo-sim ARGS`: its stdout and stderr together, with its exit status.
Result run(const std::string& args) { return dservo::test::run_command(std::string(DSERVO_SIM_CLI) + " " + args); }

TEST(Cli, DynamicsJsonMatchesKdlOnPuma560) {
  const std::string model = test::model_path("puma560.yaml");
  const Result r = run("dynamics --model " + model +
                       " --q 0.1,-0.7,0.4,1.1,-0.5,0.3 --qd 0.5 -0.2 0.3 1.0 -1.0 0.7"
                       " --qdd 0,0,0,0,0,0 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["rotor_inertia_included"].get<bool>());
  const ArmModel m = load_model_file(model);
  const KDL::Chain chain = test::kdl_chain(m, false);
  KDL::ChainDynParam kdl(chain, KDL::Vector(0, 0, -9.81));
  JointVector q(6), qd(6);
  q << 0.1, -0.7, 0.4, 1.1, -0.5, 0.3;
  qd << 0.5, -0.2, 0.3, 1.0, -1.0, 0.7;
  KDL::JntSpaceInertiaMatrix M(6);
  KDL::JntArray c(6), g(6);
  kdl.JntToMass(test::to_kdl(q), M);
  kdl.JntToCoriolis(test::to_kdl(q), test::to_kdl(qd), c);
  kdl.JntToGravity(test::to_kdl(q), g);
  for (unsigned i = 0; i < 6; ++i) {
    for (unsigned k = 0; k < 6; ++k) {
      EXPECT_NEAR(j["B"][i][k].get<double>(), M(i, k), 1e-9 * (1 + std::abs(M(i, k))));
    }
    EXPECT_NEAR(j["C_qd"][i].get<double>(), c(i), 1e-9);
    EXPECT_NEAR(j["g"][i].get<double>(), g(i), 1e-9 * (1 + std::abs(g(i))));
    EXPECT_NEAR(j["tau"][i].get<double>(), c(i) + g(i), 1e-9 * (1 + std::abs(g(i))));
  }
}

TEST(Cli, RotorsFlagAddsTheGearedRotorInertia) {
  const std::string model = test::model_path("textbook-2link.yaml");
  const Result a = run("dynamics --model " + model + " --q 0.3,-0.5 --qd 0,0 --qdd 0,0 --json");
  const Result b =
      run("dynamics --model " + model + " --q 0.3,-0.5 --qd 0,0 --qdd 0,0 --json --rotors");
  ASSERT_EQ(a.status, 0) << a.out;
  ASSERT_EQ(b.status, 0) << b.out;
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_TRUE(jb["rotor_inertia_included"].get<bool>());
  // k_r1² I_m1 + I_m2 (motor 2 turns with link 1), k_r2 I_m2, k_r2² I_m2
  EXPECT_NEAR(jb["B"][0][0].get<double>() - ja["B"][0][0].get<double>(), 100.01, 1e-9);
  EXPECT_NEAR(jb["B"][0][1].get<double>() - ja["B"][0][1].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(jb["B"][1][1].get<double>() - ja["B"][1][1].get<double>(), 100.0, 1e-9);
}

TEST(Cli, WrongNumberOfValuesExitsWithStatusTwoNamingTheFlag) {
  const Result r = run("dynamics --model " + test::model_path("textbook-2link.yaml") +
                       " --q 1,2,3 --qd 0,0 --qdd 0,0");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("--q: expected 2 values (one per joint of 'textbook-2link'), got 3"),
            std::string::npos)
      << r.out;
}

TEST(Cli, OutOfRangeValueExitsWithStatusTwoNamingFlagAndRange) {
  const Result r = run("dynamics --model " + test::model_path("textbook-2link.yaml") +
                       " --q 0,0 --qd 0,1e9 --qdd 0,0");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("--qd: value 2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[-10000, 10000] rad/s"), std::string::npos) << r.out;
}

TEST(Cli, BadModelFileExitsWithStatusTwoNamingTheFile) {
  const Result r = run("dynamics --model /nonexistent.yaml --q 0 --qd 0 --qdd 0");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("/nonexistent.yaml: cannot open the model file"), std::string::npos)
      << r.out;
}

TEST(Cli, UnknownOptionExitsWithStatusTwo) {
  EXPECT_EQ(run("dynamics --modle x").status, 2);
  EXPECT_EQ(run("").status, 2);
}

}  // namespace
}  // namespace dservo::sim
