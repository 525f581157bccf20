// `dservo plot RUN_DIR` as a user runs it: a run folder gets its plot (a PNG), a folder without
// a run, a missing folder and a malformed telemetry file get one clear line and status 2,
// never a Python traceback or a hint to install matplotlib.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "run_command.hpp"

namespace {

namespace fs = std::filesystem;

dservo::test::CommandResult plot(const std::string& dir) {
  return dservo::test::run_command(std::string(DSERVO_TOOL) + " plot '" + dir + "'");
}

std::string fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dservo-plot-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d.string();
}

TEST(PlotTool, RunFolderGetsItsPlot) {
  const std::string d = fresh_dir("good");
  std::ofstream f(d + "/telemetry.csv");
  f << "cycle,t_s,joint,q_d_rad,q_rad,e_rad,v_c_V,v_a_V,current_A,d_Nm\n";
  for (int k = 0; k < 50; ++k) {
    for (int j = 1; j <= 2; ++j) {
      const double t = 1e-3 * k;
      f << k << "," << t << "," << j << "," << t << "," << 0.9 * t << "," << 0.1 * t << ",0,0,0,0\n";
    }
  }
  f.close();
  const auto r = plot(d);
  ASSERT_EQ(r.status, 0) << r.out;
  std::ifstream png(d + "/tracking.png", std::ios::binary);
  ASSERT_TRUE(png.good());
  char magic[8] = {};
  png.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  EXPECT_GT(fs::file_size(d + "/tracking.png"), 5000u);
}

TEST(PlotTool, FolderWithoutARunIsNamedWithoutTraceback) {
  const std::string d = fresh_dir("empty");
  const auto r = plot(d);
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find(d + " has no telemetry.csv: not the folder of a run"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("Traceback"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("matplotlib"), std::string::npos) << r.out;
}

TEST(PlotTool, MissingFolderAndMalformedTelemetryAreNamed) {
  const auto none = plot("/nonexistent/dservo-run");
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.out.find("/nonexistent/dservo-run: no such folder"), std::string::npos) << none.out;
  const std::string d = fresh_dir("bad");
  std::ofstream(d + "/telemetry.csv") << "cycle,t_s,joint,q_d_rad,q_rad,e_rad\n0,0,1,0,abc,0\n";
  const auto bad = plot(d);
  EXPECT_EQ(bad.status, 2) << bad.out;
  EXPECT_NE(bad.out.find("telemetry.csv:2: row: not a telemetry row"), std::string::npos) << bad.out;
  EXPECT_EQ(bad.out.find("Traceback"), std::string::npos) << bad.out;
  std::ofstream(d + "/telemetry.csv") << "cycle,t_s,joint\n";
  const auto cols = plot(d);
  EXPECT_EQ(cols.status, 2) << cols.out;
  EXPECT_NE(cols.out.find("telemetry.csv:1: header: missing column(s) q_d_rad, q_rad, e_rad"), std::string::npos) << cols.out;
  std::ofstream(d + "/telemetry.csv", std::ios::binary) << std::string("\xff\xfe\x00\x01garbage", 11);
  const auto bin = plot(d);
  EXPECT_EQ(bin.status, 2) << bin.out;
  EXPECT_EQ(bin.out.find("Traceback"), std::string::npos) << bin.out;
}

}  // namespace
