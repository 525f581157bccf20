// `dservo design` as a user runs it: JSON keys and values against the paper's formulas
// computed here, and exit status 2 with a message naming the flag for bad input.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "run_command.hpp"

namespace {

using ToolRun = dservo::test::CommandResult;

ToolRun run(const std::string& args) {
  return dservo::test::run_command(std::string(DSERVO_TOOL) + " design " + args);
}

const std::string kDrive = "--Ra 10 --kt 2 --kv 2 --Im 0.01 --kr 100 --b-avg 50 ";

TEST(DesignTool, Scheme2JsonFollowsEquations15And16) {
  const ToolRun r = run("--scheme 2 " + kDrive + "--wn 10 --zeta 0.8 --kTV 2 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const double k_m = 0.5, T_m = 10 * (0.01 + 50 / 1e4) / 4, kTV = 2;
  const double K_V = 2 * 0.8 * 10 / (k_m * kTV), K_P = 100 / (k_m * 1 * K_V);
  EXPECT_EQ(j["scheme"], 2);
  EXPECT_DOUBLE_EQ(j["k_m"].get<double>(), k_m);
  EXPECT_DOUBLE_EQ(j["T_m_s"].get<double>(), T_m);
  EXPECT_DOUBLE_EQ(j["K_V"].get<double>(), K_V);
  EXPECT_DOUBLE_EQ(j["K_P"].get<double>(), K_P);
  EXPECT_DOUBLE_EQ(j["T_V_s"].get<double>(), T_m);
  EXPECT_DOUBLE_EQ(j["X_R"].get<double>(), K_P * K_V);
  EXPECT_DOUBLE_EQ(j["T_R_s"].get<double>(), 1 / 8.0);
  for (const char* k : {"scheme", "k_m", "T_m_s", "K_P", "K_V", "T_V_s", "k_TP", "k_TV",
                        "omega_n_rad_s", "zeta", "X_R", "T_R_s"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  EXPECT_FALSE(j.contains("K_A"));
  EXPECT_FALSE(j.contains("T_P_s"));
}

TEST(DesignTool, Scheme3JsonFollowsEquations24To26) {
  const ToolRun r = run("--scheme 3 " + kDrive + "--wn 10 --zeta 0.7 --xr 2000 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  const double k_m = 0.5, K_P = 10 / (2 * 0.7), K_A = (k_m * 2000 / 100 - 1) / k_m,
               K_V = 2000 / (K_P * K_A);
  EXPECT_DOUBLE_EQ(j["K_P"].get<double>(), K_P);
  EXPECT_DOUBLE_EQ(j["K_A"].get<double>(), K_A);
  EXPECT_NEAR(j["K_V"].get<double>(), K_V, 1e-12);
  EXPECT_DOUBLE_EQ(j["T_A_s"].get<double>(), j["T_m_s"].get<double>());
  EXPECT_TRUE(j.contains("k_TA"));
}

TEST(DesignTool, Scheme1WithTpBelowTmIsRefusedWithTheReason) {
  const ToolRun r = run("--scheme 1 " + kDrive + "--wn 10 --tp 0.02");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.out.find("--tp"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("T_m = 0.0375"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Fig. 4a"), std::string::npos) << r.out;
  EXPECT_EQ(run("--scheme 1 " + kDrive + "--wn 10 --tp 0.5 --json").status, 0);
}

TEST(DesignTool, BadOrMissingInputNamesTheFlagAndRangeWithStatus2) {
  struct Case {
    std::string args, flag, range;
  };
  const Case cases[] = {
      {"--scheme 2 --Ra 10 --kt 2 --kv 2 --Im 0.01 --kr 100 --wn 5 --zeta 0.5", "--b-avg", ">= 0"},
      {"--scheme 2 " + kDrive + "--wn 5", "--zeta", "> 0"},
      {"--scheme 2 --Ra -3 --kt 2 --kv 2 --Im 0.01 --kr 100 --b-avg 50 --wn 5 --zeta 0.5", "--Ra",
       "outside [1e-06, 1e+06]"},
      {"--scheme 3 " + kDrive + "--wn 10 --zeta 0.7 --xr 100", "--xr", "omega_n^2/k_m = 200"},
      {"--scheme 5 " + kDrive + "--wn 10 --zeta 0.7", "--scheme", "{1,2,3}"},
      {"--scheme 2 " + kDrive + "--wn abc --zeta 0.7", "--wn", ""},
  };
  for (const Case& c : cases) {
    const ToolRun r = run(c.args);
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.flag), std::string::npos) << r.out;
    EXPECT_NE(r.out.find(c.range), std::string::npos) << r.out;
  }
}

TEST(DesignTool, NonFiniteOrUnrealisableDesignIsAnError) {
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {"--scheme 2 " + kDrive + "--wn 1e300 --zeta 0.5",
       "--wn = 1e+300: outside [0, 10000], the range the firmware's configuration takes"},
      {"--scheme 2 --Ra 10 --kt 2 --kv 2 --Im 0.01 --kr 100 --b-avg 1e308 --wn 5 --zeta 0.5",
       "--b-avg = 1e+308: outside [0, 1e+06]"},
      {"--scheme 2 --Ra 10 --kt 2 --kv 2 --Im 0.01 --kr 1e308 --b-avg 50 --wn 5 --zeta 0.5",
       "--kr = 1e+308: outside |value| in [0.001, 10000]"},
      // Every input inside its range, and still T_m = R_a I_T/(k_v k_t) = 1e21 s.
      {"--scheme 2 --Ra 1e6 --kt 1e-6 --kv 1e-6 --Im 1e3 --kr 100 --b-avg 0 --wn 5 --zeta 0.5",
       "result T_m_s = 1e+21: the design is not realisable: the result is outside [1e-06, 100]"},
      // K_V = 2 zeta omega_n/k_m with k_m = G_v/k_v = 1e-10: 1e11, beyond 1e9.
      {"--scheme 2 --Ra 10 --kt 2 --kv 1e4 --Gv 1e-6 --Im 0.01 --kr 100 --b-avg 50 --wn 100 --zeta 0.5",
       "the design is not realisable"},
  };
  for (const Case& c : cases) {
    const ToolRun r = run(c.args);
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << "\n" << r.out;
    EXPECT_EQ(r.out.find("inf"), std::string::npos) << r.out;
  }
}

TEST(DesignTool, NanFlagsSayWhatIsWrongWithTheValue) {
  const std::pair<std::string, std::string> cases[] = {
      {"--scheme 2 --Ra nan --kt 2 --kv 2 --Im 0.01 --kr 100 --b-avg 50 --wn 5 --zeta 0.5",
       "--Ra = nan: must be a finite number (> 0 ohm)"},
      {"--scheme 3 " + kDrive + "--wn 10 --zeta 0.7 --xr nan", "--xr = nan: must be a finite number"},
      {"--scheme 1 " + kDrive + "--wn 10 --tp nan", "--tp = nan: must be a finite number"},
      {"--scheme 2 " + kDrive + "--wn inf --zeta 0.7", "--wn = inf: must be a finite number"},
  };
  for (const auto& [args, msg] : cases) {
    const ToolRun r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(msg), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("is required"), std::string::npos) << r.out;
  }
}

TEST(DesignTool, TablePrintsEquationNumbers) {
  const ToolRun r = run("--scheme 2 " + kDrive + "--wn 5 --zeta 0.5");
  ASSERT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("(15)"), std::string::npos);
  EXPECT_NE(r.out.find("(19)"), std::string::npos);
}

}  // namespace
