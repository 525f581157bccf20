// integration tier: every shipped scenario run in lockstep (`dservo run`, one dservo-fw per
// joint) trips no supervision: zero faults, zero stops, every joint still running at the end,
// while the supervision was judging all along (its peaks are non-zero and below the
// thresholds it fires at). The scenarios are listed from the folder, so a new one is covered.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "process.hpp"
#include "run_command.hpp"

namespace {

namespace fs = std::filesystem;

TEST(NoFalseTrip, EveryShippedScenarioRunsWithoutAFault) {
  const fs::path scenarios = fs::path(DSERVO_SOURCE_DIR) / "host_sim" / "scenarios";
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(scenarios)) {
    if (e.path().extension() == ".yaml") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 13u);
  const fs::path root = fs::temp_directory_path() / ("dservo-nofalse-" + std::to_string(getpid()));
  for (const fs::path& f : files) {
    const fs::path out = root / f.stem();
    fs::remove_all(out);
    const auto r = dservo::test::run_command(std::string(DSERVO_TOOL) + " run " + f.string() +
                                             " --json --no-plot --quiet --out " + out.string());
    EXPECT_EQ(r.status, 0) << f << ": " << r.out;
    int joints = 0;
    for (const auto& e : fs::directory_iterator(out)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("fw", 0) != 0 || name.find("-summary.json") == std::string::npos) continue;
      ++joints;
      const nlohmann::json j = nlohmann::json::parse(dservo::test::slurp(e.path().string()));
      const std::string where = f.stem().string() + " " + name;
      EXPECT_EQ(j["faults"], 0) << where << ": " << j["faults_by_kind"].dump();
      EXPECT_TRUE(j["faults_by_kind"].empty()) << where;
      EXPECT_EQ(j["ss1_stops"], 0) << where;
      EXPECT_EQ(j["sto_stops"], 0) << where;
      EXPECT_EQ(j["final_reaction"], "running") << where;
      const nlohmann::json& p = j["supervision_peaks"];
      const double fe = p["following_error_rad"], window = p["following_error_window_rad"];
      const double step = p["position_step_ratio"];
      EXPECT_GT(fe, 0.0) << where;  // judged in every cycle of the run
      EXPECT_LT(fe, window) << where;
      EXPECT_GT(step, 0.0) << where;
      EXPECT_LT(step, 1.0) << where;
      EXPECT_LT(p["saturated_cycles"].get<double>(), p["saturation_cycles"].get<double>())
          << where;
      EXPECT_LT(p["frozen_reference_counts"].get<double>(),
                p["frozen_reference_limit_counts"].get<double>())
          << where;
      EXPECT_LT(p["frozen_velocity_counts"].get<double>(),
                p["frozen_velocity_limit_counts"].get<double>())
          << where;
      EXPECT_LE(p["feedback_window_bad"].get<double>(), p["feedback_window_bad_max"].get<double>())
          << where;
      std::printf("%-28s %s following error %.4f / %.2f rad, step ratio %.3f, frozen run %d\n",
                  f.stem().string().c_str(), name.c_str(), fe, window, step,
                  p["frozen_cycles"].get<int>());
    }
    EXPECT_GE(joints, 2) << f;
  }
  fs::remove_all(root);
}

}  // namespace
