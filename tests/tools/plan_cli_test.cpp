// `dservo plan`: the table it writes holds d of (7) along the scenario. Checked against the
// motor's own equation: with the full inverse dynamics tau (rotors included, recursive
// Newton-Euler), a motor must supply k_r tau_m = tau and tau_m = I_T k_r q'' + d, so
// d = tau/k_r - I_T k_r q'' at every row.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dservo/sim/design.hpp"
#include "dservo/sim/dynamics.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/trajectory/trajectory.hpp"
#include "run_command.hpp"

namespace {

constexpr double kPi = 3.141592653589793;

int run(const std::string& args) {
  const std::string cmd = std::string(DSERVO_TOOL) + " " + args + " > /dev/null 2>&1";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::vector<std::pair<double, double>> read_table(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::pair<double, double>> rows;
  std::string line;
  bool header = false;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      EXPECT_EQ(line, "t_s,d_Nm");
      header = true;
      continue;
    }
    double t = 0, d = 0;
    char comma = 0;
    std::istringstream(line) >> t >> comma >> d;
    rows.emplace_back(t, d);
  }
  return rows;
}

TEST(PlanTool, TablesHoldTheCouplingTorqueOfEquation7AlongTheScenario) {
  const std::string src = DSERVO_SOURCE_DIR;
  const std::string out = (std::filesystem::temp_directory_path() / "dservo-plan-test").string();
  std::filesystem::remove_all(out);
  ASSERT_EQ(run("plan " + src + "/host_sim/scenarios/puma560-scheme3-ff.yaml --out " + out), 0);
  const auto model = dservo::sim::load_model_file(src + "/host_sim/models/puma560.yaml");
  const dservo::sim::Dynamics dyn(model, dservo::sim::RotorTerms::kIncluded);
  const auto data = dservo::sim::drive_design_data(model);
  using Q = dservo::trajectory::Quintic<double>;
  Q m[3];
  Q::make(0.0, 1.2, 0.2, 1.2, m[0]);
  Q::make(kPi / 4, kPi / 4 + 0.8, 0.2, 1.2, m[1]);
  Q::make(-kPi / 2, -kPi / 2 + 1.0, 0.2, 1.2, m[2]);
  const double hold[6] = {0.0, kPi / 4, -kPi / 2, 0.0, kPi / 4, 0.0};
  for (int j = 0; j < 3; ++j) {
    const auto rows = read_table(out + "/puma560-scheme3-ff-joint" + std::to_string(j + 1) + "-coupling.csv");
    ASSERT_EQ(rows.size(), 2001u);  // 0 .. 2.0 s at 1 ms
    double peak = 0;
    for (const auto& r : rows) peak = std::fmax(peak, std::fabs(r.second));
    ASSERT_GT(peak, 0.01);
    for (size_t k = 0; k < rows.size(); k += 37) {
      const double t = rows[k].first;
      EXPECT_NEAR(t, 1e-3 * static_cast<double>(k), 1e-9);
      dservo::sim::JointVector q(6), qd(6), qdd(6), tau(6);
      for (int i = 0; i < 6; ++i) {
        const auto s = i < 3 ? m[i].at(t) : dservo::trajectory::Sample<double>{hold[i], 0, 0, 0};
        q(i) = s.q;
        qd(i) = s.qd;
        qdd(i) = s.qdd;
      }
      dyn.inverse_dynamics(q, qd, qdd, tau);
      const auto& dd = data[static_cast<size_t>(j)];
      const double expected = tau(j) / dd.k_r - dd.I_T_kg_m2 * dd.k_r * qdd(j);
      EXPECT_NEAR(rows[k].second, expected, 1e-6 * peak + 1e-9) << "joint " << j + 1 << " t " << t;
    }
  }
}

TEST(PlanTool, BadScenarioNamesFileLineAndField) {
  const std::string dir = (std::filesystem::temp_directory_path() / "dservo-plan-bad").string();
  std::filesystem::create_directories(dir);
  const std::string f = dir + "/bad.yaml";
  std::ofstream(f) << "name: bad\nmodel: " << DSERVO_SOURCE_DIR << "/host_sim/models/puma560.yaml\n"
                   << "duration_s: 1.0\njoints:\n  - joint: 1\n    trajectory: {q0_rad: 0, q1_rad: 1, duration_s: -2}\n"
                   << "controller: {scheme: 2, omega_n_rad_s: 10, zeta: 0.7}\n";
  const dservo::test::CommandResult r = dservo::test::run_command(std::string(DSERVO_TOOL) + " plan " + f + " --out " + dir);
  const std::string& msg = r.out;
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(msg.find("bad.yaml:6"), std::string::npos) << msg;
  EXPECT_NE(msg.find("joints[0].trajectory.duration_s"), std::string::npos) << msg;
  EXPECT_NE(msg.find("allowed [0.001, 3600] (the firmware configuration's range)"), std::string::npos) << msg;
}

}  // namespace
