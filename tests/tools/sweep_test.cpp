// The parameter grid of `dservo sweep` (tools/dservo/sweep.hpp): --set parsing, the cartesian
// product's size and order, the seeded random sample, key paths into the scenario tree, and
// a run's scenario checked by the scenario reader (a misspelt key or a value out of range is
// refused, naming the key, the allowed values and the run's parameters).
#include <gtest/gtest.h>

#include <functional>
#include <set>
#include <string>

#include "scenario.hpp"
#include "sweep.hpp"

namespace {

using dservo::tools::SweepError;
using dservo::tools::SweepParam;
using dservo::tools::SweepPoint;

const std::string kBase = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/puma560-scheme3-ff.yaml";

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const SweepError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SweepParams, KeyAndValuesInOrder) {
  const SweepParam p = dservo::tools::parse_sweep_param("controller.X_R_ratio=2,4,8.5");
  EXPECT_EQ(p.key, "controller.X_R_ratio");
  EXPECT_EQ(p.values, (std::vector<std::string>{"2", "4", "8.5"}));
}

TEST(SweepParams, MalformedOnesAreRefusedNamingThem) {
  EXPECT_NE(error_of([] { dservo::tools::parse_sweep_param("controller.zeta"); }).find("--set controller.zeta: expected KEY=V1,V2"), std::string::npos);
  EXPECT_NE(error_of([] { dservo::tools::parse_sweep_param("controller.zeta=0.7,,0.9"); }).find("--set controller.zeta: an empty value"), std::string::npos);
  EXPECT_NE(error_of([] { dservo::tools::parse_sweep_param("controller..zeta=1"); }).find("an empty segment"), std::string::npos);
  EXPECT_NE(error_of([] { dservo::tools::parse_sweep_param("joints[x].joint=1"); }).find("NAME[INDEX]"), std::string::npos);
  const std::vector<SweepParam> earlier = {dservo::tools::parse_sweep_param("controller.zeta=0.7")};
  EXPECT_NE(error_of([&] { dservo::tools::parse_sweep_param("controller.zeta=0.9", earlier); }).find("given twice"), std::string::npos);
}

TEST(SweepGrid, CartesianProductCountAndOrder) {
  const std::vector<SweepParam> ps = {{"a", {"1", "2"}}, {"b", {"x", "y", "z"}}, {"c", {"p", "q"}}};
  const auto g = dservo::tools::grid_points(ps);
  ASSERT_EQ(g.size(), 12u);
  // The first key slowest, the last fastest.
  EXPECT_EQ(g[0], (SweepPoint{"1", "x", "p"}));
  EXPECT_EQ(g[1], (SweepPoint{"1", "x", "q"}));
  EXPECT_EQ(g[2], (SweepPoint{"1", "y", "p"}));
  EXPECT_EQ(g[6], (SweepPoint{"2", "x", "p"}));
  EXPECT_EQ(g[11], (SweepPoint{"2", "z", "q"}));
  EXPECT_EQ(std::set<SweepPoint>(g.begin(), g.end()).size(), 12u);
  EXPECT_EQ(dservo::tools::grid_points({}).size(), 1u);  // the base scenario alone
}

TEST(SweepRandom, SameSeedSameRunsOtherSeedOthers) {
  const std::vector<SweepParam> ps = {{"a", {"1", "2", "3", "4"}}, {"b", {"x", "y", "z"}}};
  const auto r1 = dservo::tools::random_points(ps, 50, 7);
  const auto r2 = dservo::tools::random_points(ps, 50, 7);
  const auto r3 = dservo::tools::random_points(ps, 50, 8);
  ASSERT_EQ(r1.size(), 50u);
  EXPECT_EQ(r1, r2);
  EXPECT_NE(r1, r3);
  // Every value of each list is drawn in 50 runs (a draw that ignored the list would not).
  std::set<std::string> a, b;
  for (const auto& p : r1) {
    a.insert(p[0]);
    b.insert(p[1]);
  }
  EXPECT_EQ(a.size(), 4u);
  EXPECT_EQ(b.size(), 3u);
  EXPECT_NE(error_of([&] { dservo::tools::random_points(ps, 0, 1); }).find("--random 0"), std::string::npos);
}

TEST(SweepOverride, KeysAreSetInTheTree) {
  const YAML::Node base = YAML::LoadFile(kBase);
  const std::vector<SweepParam> ps = {{"controller.X_R_ratio", {"16"}}, {"payload_change.mass_kg", {"2.5"}},
                                      {"payload_change.time_s", {"0"}}, {"joints[1].controller.zeta", {"0.9"}}};
  const YAML::Node n = dservo::tools::apply_point(base, ps, {"16", "2.5", "0", "0.9"});
  EXPECT_EQ(n["controller"]["X_R_ratio"].as<double>(), 16.0);
  EXPECT_EQ(n["payload_change"]["mass_kg"].as<double>(), 2.5);
  EXPECT_EQ(n["joints"][1]["controller"]["zeta"].as<double>(), 0.9);
  EXPECT_EQ(base["controller"]["X_R_ratio"].as<double>(), 4.0);  // the base is not changed
  EXPECT_FALSE(base["payload_change"]);
  // Through the scenario reader: the run's scenario has the values.
  dservo::tools::Scenario s;
  dservo::tools::sweep_scenario_text(base, kBase, ps, {"16", "2.5", "0", "0.9"}, "0007", "/tmp/dservo-sweep-unit/scenario.yaml", &s);
  EXPECT_EQ(s.joints[0].controller.X_R_ratio, 16.0);
  EXPECT_EQ(s.joints[0].controller.zeta, 0.8);
  EXPECT_EQ(s.joints[1].controller.zeta, 0.9);
  EXPECT_TRUE(s.has_payload_change);
  EXPECT_EQ(s.payload_change_mass_kg, 2.5);
  EXPECT_EQ(s.name, "puma560-scheme3-ff-0007");
  const dservo::tools::Scenario b = dservo::tools::load_scenario(kBase);
  EXPECT_EQ(s.model, b.model);  // resolved as the base's, though the file is elsewhere
}

TEST(SweepOverride, UnknownKeyIsRefusedNamingItAndTheAllowedOnes) {
  const YAML::Node base = YAML::LoadFile(kBase);
  const std::vector<SweepParam> ps = {{"controller.X_R_ratoi", {"4"}}};
  const std::string e = error_of([&] { dservo::tools::sweep_scenario_text(base, kBase, ps, {"4"}, "0000", "/tmp/x/scenario.yaml"); });
  EXPECT_NE(e.find("run 0000 (controller.X_R_ratoi=4)"), std::string::npos) << e;
  EXPECT_NE(e.find("controller.X_R_ratoi: unknown key (allowed: "), std::string::npos) << e;
  EXPECT_NE(e.find("X_R_ratio"), std::string::npos) << e;
  // A top-level key the reader does not have, and a path through a value.
  const std::string e2 = error_of([&] { dservo::tools::sweep_scenario_text(base, kBase, {{"payload.mass_kg", {"1"}}}, {"1"}, "0001", "/tmp/x/s.yaml"); });
  EXPECT_NE(e2.find("payload: unknown key"), std::string::npos) << e2;
  const std::string e3 = error_of([&] { dservo::tools::apply_point(base, {{"controller.zeta.x", {"1"}}}, {"1"}); });
  EXPECT_NE(e3.find("--set controller.zeta.x: controller.zeta is a value, not a map"), std::string::npos) << e3;
  const std::string e4 = error_of([&] { dservo::tools::apply_point(base, {{"joints[3].controller.zeta", {"1"}}}, {"1"}); });
  EXPECT_NE(e4.find("joints[3]: the base scenario's list has 3 entries (allowed index: 0..2)"), std::string::npos) << e4;
}

TEST(SweepOverride, ValueOutOfRangeIsRefusedWithTheRunsParameters) {
  const YAML::Node base = YAML::LoadFile(kBase);
  const std::vector<SweepParam> ps = {{"controller.scheme", {"2", "4"}}, {"controller.zeta", {"0.8"}}};
  const std::string e = error_of([&] { dservo::tools::sweep_scenario_text(base, kBase, ps, {"4", "0.8"}, "0002", "/tmp/x/scenario.yaml"); });
  EXPECT_NE(e.find("run 0002 (controller.scheme=4, controller.zeta=0.8)"), std::string::npos) << e;
  EXPECT_NE(e.find("controller.scheme"), std::string::npos) << e;
  EXPECT_NE(e.find("allowed"), std::string::npos) << e;
  const std::string e2 = error_of([&] { dservo::tools::sweep_scenario_text(base, kBase, {{"controller.feedforward", {"maybe"}}}, {"maybe"}, "0003", "/tmp/x/s.yaml"); });
  EXPECT_NE(e2.find("controller.feedforward"), std::string::npos) << e2;
}

}  // namespace
