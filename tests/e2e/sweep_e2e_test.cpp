// integration tier: `dservo sweep` as a user runs it, against `dservo run` of each run's own
// scenario file (the independent truth: the single run). Short runs (0.8 s of the default
// PUMA scenario), two at a time.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "csv.hpp"
#include "run_command.hpp"

namespace {

namespace fs = std::filesystem;
using Result = dservo::test::CommandResult;
using Row = std::map<std::string, std::string>;

const std::string kScenarios = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/";
const std::string kFaultScenarios = std::string(DSERVO_SOURCE_DIR) + "/tests/faults/scenarios/";

Result dservo(const std::string& args) { return dservo::test::run_command(std::string(DSERVO_TOOL) + " " + args); }

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("dservo-sweep-e2e-" + name);
  fs::remove_all(d);
  return d;
}

// The rows of DIR/sweep.csv, each field under its column's name.
std::vector<Row> sweep_rows(const fs::path& dir) { return dservo::test::read_csv(dir / "sweep.csv").named_rows(); }

// The single run of a sweep run's scenario file, as `dservo run --json` reports it.
nlohmann::json single_run(const fs::path& scenario, const fs::path& out, int* status) {
  // stdout only: the outcome lines go to stderr.
  const dservo::test::SplitCommandResult r = dservo::test::run_command_split(
      std::string(DSERVO_TOOL) + " run '" + scenario.string() + "' --engine inproc --json --no-plot --quiet --out '" + out.string() + "'");
  *status = r.status;
  return nlohmann::json::parse(r.out);
}

// Every number of the row is the single run's, exactly (the CSV holds 17 digits).
void expect_row_is_the_single_run(const Row& row, const fs::path& sweep_dir, const fs::path& single_dir) {
  int status = -1;
  const nlohmann::json j = single_run(sweep_dir / "runs" / row.at("run") / "scenario.yaml", single_dir / row.at("run"), &status);
  EXPECT_EQ(row.at("exit_status"), std::to_string(status));
  std::string faults;
  for (const auto& x : j.at("joints")) {
    const std::string p = "J" + std::to_string(x.at("joint").get<int>()) + "_";
    EXPECT_EQ(std::stod(row.at(p + "max_abs_error_rad")), x.at("max_abs_error_rad").get<double>()) << p;
    EXPECT_EQ(std::stod(row.at(p + "rms_error_rad")), x.at("rms_error_rad").get<double>()) << p;
    EXPECT_EQ(std::stod(row.at(p + "final_error_rad")), x.at("final_error_rad").get<double>()) << p;
    EXPECT_EQ(std::stod(row.at(p + "peak_voltage_V")), x.at("peak_voltage_V").get<double>()) << p;
    for (const auto& f : x.at("faults")) {
      if (f.at("after_run").get<bool>()) continue;
      faults += (faults.empty() ? "" : " ") + p.substr(0, p.size() - 1) + ":" + f.at("kind").get<std::string>() + "@" +
                std::to_string(f.at("first_cycle").get<long>());
    }
  }
  EXPECT_EQ(row.at("faults"), faults);
}

TEST(SweepEndToEnd, RowsAreTheSingleRunsAndTheOverrideChangesThem) {
  const fs::path d = fresh("xr");
  const Result r = dservo("sweep '" + kScenarios + "puma560-scheme3-ff.yaml' --set duration_s=0.8 --set controller.X_R_ratio=2,16 --jobs 2 --out '" +
                          d.string() + "'");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("2 runs (2 clean, 0 with a joint fault, 0 crashed, 0 stopped or not run), 2 jobs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1.6 scenario-seconds in"), std::string::npos) << r.out;
  const auto rows = sweep_rows(d);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].at("run"), "0000");
  EXPECT_EQ(rows[0].at("controller.X_R_ratio"), "2");
  EXPECT_EQ(rows[1].at("controller.X_R_ratio"), "16");
  for (const Row& row : rows) expect_row_is_the_single_run(row, d, fresh("xr-single"));
  // The override reached the firmware: X_R 8 times larger, and a different tracking error on
  // every joint (an ignored override would give the same run twice). Not smaller: at 16 the
  // gains drive the amplifier into its limit on this move (peak voltage 10 V).
  for (const char* j : {"J1", "J2", "J3"}) {
    const std::string p = std::string(j) + "_";
    EXPECT_NEAR(std::stod(rows[1].at(p + "X_R")) / std::stod(rows[0].at(p + "X_R")), 8.0, 1e-9) << j;
    EXPECT_NE(rows[0].at(p + "max_abs_error_rad"), rows[1].at(p + "max_abs_error_rad")) << j;
  }
}

TEST(SweepEndToEnd, AFaultingRunIsARowWithItsFaultNotAFailure) {
  const fs::path d = fresh("stall");
  const Result r = dservo("sweep '" + kFaultScenarios + "stall.yaml' --set duration_s=0.8 --set faults.stall.cycle=300,500 --jobs 2 --out '" +
                          d.string() + "'");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = sweep_rows(d);
  ASSERT_EQ(rows.size(), 2u);
  for (const Row& row : rows) {
    EXPECT_NE(row.at("faults").find("J2:"), std::string::npos) << row.at("faults");
    expect_row_is_the_single_run(row, d, fresh("stall-single"));
  }
  EXPECT_NE(rows[0].at("faults"), rows[1].at("faults"));
}

TEST(SweepEndToEnd, CtrlCStopsTheRunsWritesEveryRowAndExits1) {
  const fs::path d = fresh("interrupt");
  // 12 runs of 2 s one at a time: several seconds; SIGINT after the first has started.
  const std::string cmd = std::string(DSERVO_TOOL) + " sweep '" + kScenarios +
                          "puma560-scheme3-ff.yaml' --set controller.X_R_ratio=2,3,4,5,6,7,8,9,10,11,12,13 --jobs 1 --quiet --out '" +
                          d.string() + "' > '" + d.string() + ".out' 2>&1 & pid=$!; sleep 0.6; kill -INT $pid; wait $pid";
  fs::create_directories(d.parent_path());
  const Result r = dservo::test::run_command(cmd);  // popen's shell
  EXPECT_EQ(r.status, 1) << r.out;
  const auto rows = sweep_rows(d);
  ASSERT_EQ(rows.size(), 12u);
  EXPECT_EQ(rows.back().at("faults"), "not run (interrupted)");
  EXPECT_EQ(rows.back().at("exit_status"), "");
  // No run of this sweep is left running.
  // [d]: the pattern does not match the shell that runs pgrep (its command line holds "[d]").
  const Result ps = dservo::test::run_command("pgrep -f -- '[d]servo run .*" + d.string() + "/runs/'");
  EXPECT_NE(ps.status, 0) << ps.out;
}

TEST(SweepEndToEnd, BadKeyOrValueIsExit2NamingItBeforeAnyRun) {
  const fs::path d = fresh("bad");
  const Result k = dservo("sweep '" + kScenarios + "puma560-scheme3-ff.yaml' --set controller.X_R_ratoi=2,4 --out '" + d.string() + "'");
  EXPECT_EQ(k.status, 2) << k.out;
  EXPECT_NE(k.out.find("controller.X_R_ratoi: unknown key (allowed: "), std::string::npos) << k.out;
  // --set before the base file: one value per --set, the base is not taken for one.
  const Result v = dservo("sweep --set controller.X_R_ratio=4,0.5 '" + kScenarios + "puma560-scheme3-ff.yaml' --out '" + d.string() + "'");
  EXPECT_EQ(v.status, 2) << v.out;
  EXPECT_NE(v.out.find("run 0001 (controller.X_R_ratio=0.5)"), std::string::npos) << v.out;
  EXPECT_NE(v.out.find("X_R_ratio: allowed: > 1"), std::string::npos) << v.out;
  // What the in-process engine refuses is refused at set-up too.
  const Result m = dservo("sweep '" + kScenarios + "puma560-scheme3-ff.yaml' --set mode=lockstep,realtime --out '" + d.string() + "'");
  EXPECT_EQ(m.status, 2) << m.out;
  EXPECT_NE(m.out.find("run 0001 (mode=realtime): "), std::string::npos) << m.out;
  EXPECT_NE(m.out.find("(--engine inproc)"), std::string::npos) << m.out;
  EXPECT_FALSE(fs::exists(d / "sweep.csv"));
}

TEST(SweepEndToEnd, ARunThatCrashesIsItsRowAndExit1) {
  const fs::path d = fresh("crash");
  // Run 0001 lasts 60 s of scenario time (seconds of wall time): long enough to be found and
  // killed (SIGKILL, as a crash) by its pid while it runs.
  const std::string cmd = std::string(DSERVO_TOOL) + " sweep '" + kScenarios + "puma560-scheme3-ff.yaml' --set duration_s=0.5,60 --jobs 1 --quiet --out '" +
                          d.string() + "' > '" + d.string() + ".out' 2>&1 & sweep=$!; " +
                          "for i in $(seq 1 500); do p=$(pgrep -f -- '[d]servo run .*" + d.string() + "/runs/0001/'); " +
                          "if [ -n \"$p\" ]; then kill -KILL $p; break; fi; sleep 0.01; done; wait $sweep; s=$?; cat '" + d.string() + ".out'; exit $s";
  fs::create_directories(d.parent_path());
  const Result r = dservo::test::run_command(cmd);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("2 runs (1 clean, 0 with a joint fault, 1 crashed"), std::string::npos) << r.out;
  const auto rows = sweep_rows(d);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].at("exit_status"), "0");
  EXPECT_EQ(rows[0].at("faults"), "");
  EXPECT_NE(rows[0].at("J1_max_abs_error_rad"), "");
  EXPECT_EQ(rows[1].at("exit_status"), "137");  // 128 + SIGKILL
  EXPECT_EQ(rows[1].at("faults").rfind("crashed: dservo run exit 137", 0), 0u) << rows[1].at("faults");
  EXPECT_EQ(rows[1].at("J1_max_abs_error_rad"), "");
}

}  // namespace
