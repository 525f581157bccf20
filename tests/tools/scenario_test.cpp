// The scenario reader: every value is checked where it is read, against the ranges of what
// consumes it downstream (the model's joint limits, the firmware configuration's ranges, the
// simulator), and every refusal is a ScenarioError naming the scenario file, line and field.
// No foreign exception (yaml-cpp, std::filesystem) escapes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "config.hpp"
#include "scenario.hpp"

namespace dservo::tools {
namespace {

// A scenario beside the shipped ones, so that `model: ../models/...` resolves.
const std::string kFile = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/test.yaml";

const char* kGood = R"(name: t
model: ../models/puma560.yaml
period_s: 0.001
duration_s: 1.0
mode: lockstep
controller: {scheme: 2, omega_n_rad_s: 10, zeta: 0.8}
joints:
  - joint: 1
    trajectory: {q0_rad: 0, q1_rad: 1, duration_s: 1}
)";

std::string error_of(const std::string& text) {
  try {
    (void)parse_scenario(text, kFile);
  } catch (const ScenarioError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("foreign exception: ") + e.what();
  }
  return "(accepted)";
}

std::string with(const std::string& from, const std::string& to) {
  std::string t = kGood;
  const auto at = t.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return t.replace(at, from.size(), to);
}

TEST(ScenarioReader, GoodScenarioIsAccepted) {
  const Scenario s = parse_scenario(kGood, kFile);
  EXPECT_EQ(s.model_dof, 6);
  ASSERT_EQ(s.joints.size(), 1u);
  EXPECT_EQ(s.joint_lines[0], 8);
}

TEST(ScenarioReader, WrongTypesNameFileLineAndField) {
  EXPECT_EQ(error_of(with("mode: lockstep", "mode: [lockstep]")).rfind(kFile + ":5: mode = [...]: allowed lockstep | realtime", 0), 0u)
      << error_of(with("mode: lockstep", "mode: [lockstep]"));
  EXPECT_EQ(error_of(with("name: t", "name: [t]")).rfind(kFile + ":1: name = [...]: must be a text", 0), 0u)
      << error_of(with("name: t", "name: [t]"));
  EXPECT_EQ(error_of(with("period_s: 0.001", "period_s: {a: 1}")).rfind(kFile + ":3: period_s: {...} must be a number", 0), 0u)
      << error_of(with("period_s: 0.001", "period_s: {a: 1}"));
  EXPECT_NE(error_of(std::string(kGood) + "controller2: {scalar: [fixed]}\n").find("unknown key"), std::string::npos);
  EXPECT_NE(error_of(with("scheme: 2,", "scheme: 2, scalar: [fixed],")).find("controller.scalar = [...]: allowed double | fixed | float"),
            std::string::npos)
      << error_of(with("scheme: 2,", "scheme: 2, scalar: [fixed],"));
}

TEST(ScenarioReader, ComplexAndDuplicateKeysAreRefused) {
  const std::string cx = error_of(std::string(kGood) + "? [a]\n: 1\n");
  EXPECT_EQ(cx.rfind(kFile + ":10: (key): a key must be a plain name", 0), 0u) << cx;
  const std::string dup = error_of(std::string(kGood) + "mode: realtime\n");
  EXPECT_EQ(dup.rfind(kFile + ":10: mode: duplicate key (first given on line 5)", 0), 0u) << dup;
}

// A key may hold any byte (a double-quoted "\0" is a NUL): the message quotes it printably, so
// that it is never cut at the NUL nor writes control bytes to the terminal.
TEST(ScenarioReader, KeysWithNonPrintableBytesAreQuotedPrintably) {
  const std::string e = error_of(std::string(kGood) + "\"a\\0\\x1B\": 1\n");
  EXPECT_EQ(e.rfind(kFile + ":10: a\\x00\\x1B: unknown key", 0), 0u) << e;
  for (char ch : e) EXPECT_TRUE(static_cast<unsigned char>(ch) >= 0x20 && static_cast<unsigned char>(ch) < 0x7F) << e;
  const std::string dup = error_of(std::string(kGood) + "\"a\\0\": 1\n\"a\\0\": 2\n");
  EXPECT_EQ(dup.rfind(kFile + ":11: a\\x00: duplicate key (first given on line 10)", 0), 0u) << dup;
}

TEST(ScenarioReader, FilesystemErrorsAreScenarioErrors) {
  const std::string long_model = error_of(with("../models/puma560.yaml", std::string(5000, 'x') + ".yaml"));
  EXPECT_EQ(long_model.rfind(kFile + ":2: model: no such file", 0), 0u) << long_model;
  EXPECT_NE(long_model.find("File name too long"), std::string::npos) << long_model;
  const std::string dir_model = error_of(with("../models/puma560.yaml", "../models"));
  EXPECT_NE(dir_model.find("is a directory, not a model file"), std::string::npos) << dir_model;
  try {
    (void)load_scenario(std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios");
    FAIL() << "a directory was read as a scenario";
  } catch (const ScenarioError& e) {
    EXPECT_NE(std::string(e.what()).find("host_sim/scenarios: is a directory, not a scenario file"), std::string::npos) << e.what();
  }
}

TEST(ScenarioReader, InitialAnglesMustBeFiniteAndInsideTheJointLimits) {
  const std::string nan = error_of(std::string(kGood) + "initial_q_rad: [.nan, .inf, 0, 0, 0, 0]\n");
  EXPECT_EQ(nan.rfind(kFile + ":10: initial_q_rad[0] = nan: allowed [", 0), 0u) << nan;
  const std::string big = error_of(std::string(kGood) + "initial_q_rad: [0, 1e300, 0, 0, 0, 0]\n");
  EXPECT_EQ(big.rfind(kFile + ":10: initial_q_rad[1] = 1e+300: allowed [", 0), 0u) << big;
  const std::string count = error_of(std::string(kGood) + "initial_q_rad: [0, 0]\n");
  EXPECT_NE(count.find("initial_q_rad: has 2 entries, the model has 6 joints"), std::string::npos) << count;
}

TEST(ScenarioReader, PeriodIsCheckedAgainstTheFirmwaresRange) {
  const std::string e = error_of(with("period_s: 0.001", "period_s: 5e-5"));
  EXPECT_EQ(e.rfind(kFile + ":3: period_s = 5e-05: allowed [0.0001, 0.1]", 0), 0u) << e;
  EXPECT_EQ(app::range::kPeriod_s.lo, 1e-4);  // the bound above is the firmware's own
}

TEST(ScenarioReader, TrajectoryTimingAndTheSpeedLimitItNeedsAreChecked) {
  const std::string tiny = error_of(with("duration_s: 1}", "duration_s: 1e-9}"));
  EXPECT_EQ(tiny.rfind(kFile + ":9: joints[0].trajectory.duration_s = 1e-09: allowed [0.001,", 0), 0u) << tiny;
  // Within the firmware's duration range but too fast for its speed limit range.
  const std::string fast = error_of(with("q1_rad: 1, duration_s: 1}", "q1_rad: 2.7, duration_s: 0.001}"));
  EXPECT_NE(fast.find("joints[0].trajectory.duration_s = 0.001: the move needs a speed limit of 10125 rad/s"), std::string::npos) << fast;
}

TEST(ScenarioReader, TargetsOutsideTheJointLimitsAreRefused) {
  const std::string e = error_of(with("q1_rad: 1,", "q1_rad: 4,"));
  EXPECT_EQ(e.rfind(kFile + ":9: joints[0].trajectory.q1_rad = 4: allowed [", 0), 0u) << e;
  const std::string j = error_of(with("joint: 1", "joint: 7"));
  EXPECT_NE(j.find("joints[0].joint = 7: allowed [1, 6]"), std::string::npos) << j;
}

TEST(ScenarioReader, FilterAndDesignRangesAreTheFirmwares) {
  const std::string e = error_of(with("zeta: 0.8}", "zeta: 0.8, svf: {omega_nf_rad_s: 0.5}}"));
  EXPECT_NE(e.find("controller.svf.omega_nf_rad_s = 0.5: allowed [1, 100000]"), std::string::npos) << e;
}

TEST(ScenarioReader, ShippedScenariosLoad) {
  for (const auto& f : std::filesystem::directory_iterator(std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios")) {
    EXPECT_NO_THROW((void)load_scenario(f.path().string())) << f.path();
  }
}

TEST(ScenarioReader, FaultScenariosLoad) {
  for (const auto& f : std::filesystem::directory_iterator(std::string(DSERVO_SOURCE_DIR) + "/tests/faults/scenarios")) {
    EXPECT_NO_THROW((void)load_scenario(f.path().string())) << f.path();
  }
}

// The simulator's injections become its --inject-fault options, in the simulator's own text.
TEST(ScenarioReader, SimulatorFaultsBecomeItsOptions) {
  const Scenario s = parse_scenario(std::string(kGood) + "faults:\n  frozen_encoder: {joint: 1, cycle: 800, cycles: 200}\n"
                                                         "  drive_fault: [{joint: 1, cycle: 10, error_code: 0x2310}]\n", kFile);
  ASSERT_EQ(s.sim_faults.size(), 2u);
  EXPECT_EQ(s.sim_faults[0].option, "--inject-fault");
  EXPECT_EQ(s.sim_faults[0].value, "frozen_encoder:joint=1,cycle=800,cycles=200");
  EXPECT_EQ(s.sim_faults[1].option, "--inject-fault");
  EXPECT_EQ(s.sim_faults[1].value, "drive_fault:joint=1,cycle=10,code=8976");
  // A cycle beyond the run (1 s at 1 ms: cycles 0..999), a joint the scenario does not drive,
  // an unknown injection: each refused with its line and field.
  std::string e = error_of(std::string(kGood) + "faults:\n  stall: {joint: 1, cycle: 1000}\n");
  EXPECT_NE(e.find(kFile + ":11: faults.stall.cycle = 1000: allowed [0, 999]"), std::string::npos) << e;
  e = error_of(std::string(kGood) + "faults:\n  stall: {joint: 2, cycle: 10}\n");
  EXPECT_NE(e.find("faults.stall.joint = 2: not a driven joint"), std::string::npos) << e;
  e = error_of(std::string(kGood) + "faults:\n  melt: {joint: 1}\n");
  EXPECT_NE(e.find(kFile + ":11: faults.melt: unknown key"), std::string::npos) << e;
}

// A bus fault by frame name becomes the broker's rule, and the broker's reader checks it.
TEST(ScenarioReader, BusFaultsBecomeTheBrokersRules) {
  const Scenario s = parse_scenario(std::string(kGood) + "bus_faults:\n  - {kind: duplicate, rate: 0.01, frame: rpdo1}\n"
                                                         "  - {kind: delay, rate: 0.1, frame: tpdo1, joint: 1, us: 300}\n"
                                                         "  - {kind: drop, rate: 0.5, frame: sync}\n"
                                                         "bus_fault_seed: 7\n", kFile);
  ASSERT_EQ(s.bus_faults.size(), 3u);
  EXPECT_EQ(s.bus_faults[0].rule, "duplicate:rate=0.01,id=0x200,mask=0x7F8");
  EXPECT_EQ(s.bus_faults[1].rule, "delay:rate=0.10000000000000001,id=0x181,mask=0x7FF,us=300");
  EXPECT_EQ(s.bus_faults[2].rule, "drop:rate=0.5,id=0x80,mask=0x7FF");
  EXPECT_EQ(s.bus_fault_seed, 7u);
  std::string e = error_of(std::string(kGood) + "bus_faults:\n  - {kind: drop, rate: 1.5, frame: sync}\n");
  EXPECT_NE(e.find(kFile + ":11: bus_faults[0].rate = 1.5: allowed [0, 1]"), std::string::npos) << e;
  e = error_of(std::string(kGood) + "bus_faults:\n  - {kind: delay, rate: 0.1, frame: sync}\n");
  EXPECT_NE(e.find("bus_faults[0]: delay needs us or ms"), std::string::npos) << e;
}

// Frames another node sends (inject_frames:) become the simulator's --inject-frame options;
// every part is checked where it is read.
TEST(ScenarioReader, InjectedFramesBecomeTheSimulatorsOptions) {
  const Scenario s = parse_scenario(std::string(kGood) + "inject_frames:\n  - {cycle: 800, id: 0x000, data: [0x81, 0x00]}\n"
                                                         "  - {cycle: 3, id: 0x601, data: [0x23, 0x12, 0x20, 0, 100, 0, 0, 0]}\n", kFile);
  ASSERT_EQ(s.sim_faults.size(), 2u);
  EXPECT_EQ(s.sim_faults[0].option, "--inject-frame");
  EXPECT_EQ(s.sim_faults[0].value, "800:000#8100");
  EXPECT_EQ(s.sim_faults[0].line, 11);
  EXPECT_EQ(s.sim_faults[1].value, "3:601#2312200064000000");
  const auto refusal = [](const std::string& entry) {
    return error_of(std::string(kGood) + "inject_frames:\n  - " + entry + "\n");
  };
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"{cycle: 1000, id: 0, data: [0x81, 0]}", ":11: inject_frames[0].cycle = 1000: allowed [0, 999] (a cycle of this run"},
      {"{cycle: -1, id: 0, data: [0x81, 0]}", ":11: inject_frames[0].cycle = -1: allowed [0, 999]"},
      {"{cycle: 2.5, id: 0, data: [0x81, 0]}", ":11: inject_frames[0].cycle = 2.5: must be a whole number"},
      {"{cycle: 5, id: 0x800, data: [0x81, 0]}", ":11: inject_frames[0].id = 2048: allowed [0, 2047]"},
      {"{cycle: 5, id: 0x080, data: []}", ":11: inject_frames[0].id = 0x080: the simulator sends this identifier itself"},
      {"{cycle: 5, id: 0x181, data: [0]}", ":11: inject_frames[0].id = 0x181: the simulator sends this identifier itself"},
      {"{cycle: 5, id: 0x581, data: [0]}", ":11: inject_frames[0].id = 0x581: the simulator sends"},
      {"{cycle: 5, id: 0}", ":11: inject_frames[0].data: required: a list of 0 to 8 bytes"},
      {"{cycle: 5, id: 0, data: 0x81}", ":11: inject_frames[0].data: must be a list of 0 to 8 bytes"},
      {"{cycle: 5, id: 0, data: [0, 1, 2, 3, 4, 5, 6, 7, 8]}", ":11: inject_frames[0].data: must be a list of 0 to 8 bytes"},
      {"{cycle: 5, id: 0, data: [0x81, 256]}", ":11: inject_frames[0].data[1] = 256: allowed [0, 255]"},
      {"{cycle: 5, id: 0, data: [0x81, 1.5]}", ":11: inject_frames[0].data[1] = 1.5: must be a whole number"},
      {"{cycle: 5, id: 0, data: [0x81, x]}", ":11: inject_frames[0].data[1]: 'x' must be a number"},
      {"{cycle: 5, id: 0, data: [], when: 3}", ":11: inject_frames[0].when: unknown key (allowed: cycle, data, id)"},
      {"{id: 0, data: []}", ":11: inject_frames[0].cycle: required"},
  };
  for (const auto& [entry, message] : bad) {
    const std::string e = refusal(entry);
    EXPECT_NE(e.find(kFile + message), std::string::npos) << entry << ": " << e;
  }
  EXPECT_NE(error_of(std::string(kGood) + "inject_frames: {cycle: 5, id: 0, data: []}\n").find(kFile + ":10: inject_frames: must be a list"),
            std::string::npos);
}

TEST(ScenarioReader, ExpectNamesJointKindAndWindow) {
  const Scenario s = parse_scenario(std::string(kGood) + "expect:\n  faults: [{joint: 1, kind: [following_error, saturation], cycle: [100, 160]}]\n"
                                                         "  missed_cycles_max: 3\n", kFile);
  ASSERT_EQ(s.expect.faults.size(), 1u);
  EXPECT_EQ(s.expect.faults[0].joint, 1);
  EXPECT_EQ(s.expect.faults[0].kinds, (std::vector<std::string>{"following_error", "saturation"}));
  EXPECT_EQ(s.expect.faults[0].first_cycle, 100);
  EXPECT_EQ(s.expect.faults[0].last_cycle, 160);
  EXPECT_EQ(s.expect.missed_cycles_max, 3);
  std::string e = error_of(std::string(kGood) + "expect:\n  faults: [{joint: 1, kind: x, cycle: [160, 100]}]\n");
  EXPECT_NE(e.find("expect.faults[0].cycle = [160, 100]: the last cycle is before the first"), std::string::npos) << e;
  e = error_of(std::string(kGood) + "expect:\n  faults: [{joint: 1, kind: Bad-Kind, cycle: [1, 2]}]\n");
  EXPECT_NE(e.find("expect.faults[0].kind = Bad-Kind"), std::string::npos) << e;
}

}  // namespace
}  // namespace dservo::tools
