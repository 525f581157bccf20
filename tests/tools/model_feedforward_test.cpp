// The supervisor's online model-based feedforward (tools/supervisor model_feedforward.hpp).
//  - Against the full inverse dynamics (recursive Newton-Euler, rotors included): the torque
//    offset of a joint is tau_i - (k_r^2 I_m + b_ii) q''_i, the torque its own loop does not
//    supply, at 200 random states of the PUMA 560.
//  - Against the off-line plan: the offsets computed online from the knots of the default
//    scenario (every cycle: a knot every 1 ms) equal those `dservo plan --with-torque` writes,
//    within 1e-9 N m, and the firmware tables of `dservo plan` (k_r d, 9 digits).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "dservo/sim/design.hpp"
#include "dservo/supervisor/model_feedforward.hpp"
#include "dservo/supervisor/stream_file.hpp"
#include "run_command.hpp"

namespace {

namespace sim = dservo::sim;
namespace sup = dservo::supervisor;
const std::string kSource = DSERVO_SOURCE_DIR;

TEST(ModelFeedforward, OffsetIsTheInverseDynamicsLessWhatTheJointsOwnLoopSupplies) {
  const sim::ArmModel model = sim::load_model_file(kSource + "/host_sim/models/puma560.yaml");
  const sim::Dynamics dyn(model, sim::RotorTerms::kIncluded);
  const sim::JointVector b_bar = sim::average_inertia_kg_m2(model);
  const std::vector<double> arm_q = {0.1, -0.2, 0.3, 0.4, 0.5, -0.6};
  const sup::ModelFeedforward ff(model, {1, 2, 3}, arm_q);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst = 0, largest = 0;
  for (int k = 0; k < 200; ++k) {
    std::vector<sup::Knot> row(3);
    sim::JointVector q(6), qd = sim::JointVector::Zero(6), qdd = sim::JointVector::Zero(6), tau;
    for (int i = 0; i < 6; ++i) q(i) = arm_q[static_cast<std::size_t>(i)];
    for (int r = 0; r < 3; ++r) {
      row[static_cast<std::size_t>(r)] = {2.5 * u(rng), 2.0 * u(rng), 8.0 * u(rng), 99.0};
      q(r) = row[static_cast<std::size_t>(r)].q_rad;
      qd(r) = row[static_cast<std::size_t>(r)].qd_rad_s;
      qdd(r) = row[static_cast<std::size_t>(r)].qdd_rad_s2;
    }
    ff.fill(row);
    dyn.inverse_dynamics(q, qd, qdd, tau);
    for (int r = 0; r < 3; ++r) {
      const sim::Drive& d = model.joints[static_cast<std::size_t>(r)].drive;
      const double own = (d.gear_ratio * d.gear_ratio * d.rotor_inertia_kg_m2 + b_bar(r)) * qdd(r);
      worst = std::fmax(worst, std::fabs(row[static_cast<std::size_t>(r)].torque_Nm - (tau(r) - own)));
      largest = std::fmax(largest, std::fabs(tau(r) - own));
    }
  }
  std::printf("online offset against the inverse dynamics: worst %.3g N m (largest offset %.3g N m)\n", worst, largest);
  EXPECT_GT(largest, 10.0);  // gravity and coupling: the check is not about zeros
  EXPECT_LT(worst, 1e-9);
}

std::string slurp(const std::string& p) {
  std::ifstream f(p);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(ModelFeedforward, OnlineOffsetsEqualTheOfflinePlanAtEveryCycle) {
  const std::string out = (std::filesystem::temp_directory_path() / "dservo-online-ff-test").string();
  std::filesystem::remove_all(out);
  const std::string scenario = kSource + "/host_sim/scenarios/puma560-scheme3-ff.yaml";
  const std::string tool = DSERVO_TOOL;
  for (const std::string& args : {" --stream " + out + "/knots.csv --knot-period-ms 1",
                                   " --stream " + out + "/planned.csv --knot-period-ms 1 --with-torque",
                                   " --out " + out + "/tables"}) {
    const auto r = dservo::test::run_command_split(tool + " plan " + scenario + args);
    ASSERT_EQ(r.status, 0) << r.err;
  }
  const std::vector<int> joints = {1, 2, 3};
  sup::StreamPlan online, planned;
  const auto a = sup::parse_stream_file(slurp(out + "/knots.csv"), "knots.csv", joints, 1, 10000, online);
  ASSERT_TRUE(a.ok) << a.error;
  EXPECT_EQ(a.torque_column, "");
  const auto b = sup::parse_stream_file(slurp(out + "/planned.csv"), "planned.csv", joints, 1, 10000, planned);
  ASSERT_TRUE(b.ok) << b.error;
  ASSERT_EQ(online.knots.size(), planned.knots.size());
  ASSERT_EQ(online.knots.size(), 2001u);  // 0 .. 2 s, every cycle
  const sim::ArmModel model = sim::load_model_file(kSource + "/host_sim/models/puma560.yaml");
  // The wrist stands where the scenario starts it.
  const sup::ModelFeedforward ff(model, joints, {0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0});
  // The firmware tables: d (motor side) per cycle, 9 significant digits.
  std::vector<std::vector<double>> table(3);
  for (int j = 1; j <= 3; ++j) {
    std::istringstream in(slurp(out + "/tables/puma560-scheme3-ff-joint" + std::to_string(j) + "-coupling.csv"));
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#' || line[0] == 't') continue;
      table[static_cast<std::size_t>(j - 1)].push_back(std::stod(line.substr(line.find(',') + 1)));
    }
    ASSERT_EQ(table[static_cast<std::size_t>(j - 1)].size(), online.knots.size());
  }
  double worst_plan = 0, worst_table = 0, largest = 0;
  for (std::size_t i = 0; i < online.knots.size(); ++i) {
    ff.fill(online.knots[i]);
    for (std::size_t r = 0; r < 3; ++r) {
      const double tau = online.knots[i][r].torque_Nm;
      worst_plan = std::fmax(worst_plan, std::fabs(tau - planned.knots[i][r].torque_Nm));
      const double k_r = model.joints[r].drive.gear_ratio;
      const double d = table[r][i];
      worst_table = std::fmax(worst_table, std::fabs(tau / k_r - d) / (std::fabs(d) * 1e-8 + 1e-12));
      largest = std::fmax(largest, std::fabs(tau));
    }
  }
  std::printf("online against the plan: worst %.3g N m per cycle; against the 9-digit tables: %.3g of their "
              "resolution; largest offset %.3g N m\n", worst_plan, worst_table, largest);
  EXPECT_GT(largest, 10.0);
  EXPECT_LE(worst_plan, 1e-9);
  EXPECT_LE(worst_table, 1.0);
}

}  // namespace
