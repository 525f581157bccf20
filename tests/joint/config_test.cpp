// dservo-fw's configuration reader: every kind of error names file, line, field and range.
#include <gtest/gtest.h>

#include <string>

#include "config.hpp"

namespace dservo::app {
namespace {

const char* kGood = R"(joint: 1
motor: {R_a_ohm: 10, k_t_Nm_A: 2, k_v_V_s_rad: 2, I_m_kg_m2: 0.01, k_r: 100, b_avg_kg_m2: 50}
scheme: 2
design: {omega_n_rad_s: 10, zeta: 0.8}
limits: {q_min_rad: -1, q_max_rad: 1, qdot_max_rad_s: 5, v_max_V: 500}
voltage_lsb_uV: 20000
trajectory:
  type: quintic
  q0_rad: 0
  q1_rad: 0.5
  duration_s: 1
)";

std::string error_of(const std::string& text) {
  AppConfig c;
  const ConfigResult r = parse_config(text, "j.yaml", c);
  EXPECT_FALSE(r.ok);
  return r.error;
}

TEST(FwConfig, GoodFileGivesTheDesignedGains) {
  AppConfig c;
  const ConfigResult r = parse_config(kGood, "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(c.joint.controller_node_id, 0x41);
  EXPECT_EQ(c.joint.drive_node_id, 1);
  EXPECT_NEAR(c.joint.design.K_V, 32, 1e-9);  // (15): 2 zeta omega_n / k_m
  EXPECT_NEAR(c.joint.design.K_P, 6.25, 1e-9);
  EXPECT_EQ(c.joint.voltage_lsb_uV, 20000u);
}

TEST(FwConfig, UnknownKeyNamesLineAndAllowedKeys) {
  const std::string e = error_of(std::string(kGood) + "speed: 3\n");
  EXPECT_EQ(e.rfind("j.yaml:12: speed: unknown key (allowed: ", 0), 0u) << e;
}

TEST(FwConfig, OutOfRangeNamesLineFieldAndRange) {
  std::string t = kGood;
  t.replace(t.find("v_max_V: 500"), 12, "v_max_V: 900");  // beyond +-655.34 V at 20 mV
  const std::string e = error_of(t);
  EXPECT_NE(e.find("j.yaml:5: limits.v_max_V: 900 outside the allowed range [0.001, 655.34] V"),
            std::string::npos)
      << e;
}

TEST(FwConfig, WrongTypeAndMissingFieldAreNamed) {
  std::string t = kGood;
  t.replace(t.find("k_r: 100"), 8, "k_r: many");
  EXPECT_NE(error_of(t).find("j.yaml:2: motor.k_r: 'many' is not a number"), std::string::npos)
      << error_of(t);
  t = kGood;
  t.replace(t.find("  duration_s: 1\n"), 16, "");
  EXPECT_NE(error_of(t).find("trajectory.duration_s: missing (required, [0.001, 1e+06] s)"),
            std::string::npos)
      << error_of(t);
}

TEST(FwConfig, BadChoiceAndDesignRefusalAreNamed) {
  std::string t = kGood;
  t.replace(t.find("type: quintic"), 13, "type: cubic");
  EXPECT_NE(error_of(t).find("j.yaml:8: trajectory.type: 'cubic' is not one of quintic, trapezoid"),
            std::string::npos)
      << error_of(t);
  t = kGood;
  t.replace(t.find("scheme: 2"), 9, "scheme: 4");
  EXPECT_NE(error_of(t).find("j.yaml:3: scheme: 4 outside the allowed range [1, 3]"),
            std::string::npos);
  t = kGood;
  t.replace(t.find("scheme: 2"), 9, "scheme: 3");  // scheme 3 without X_R: design_gains refuses
  EXPECT_NE(error_of(t).find("j.yaml:4: design: design_gains refused X_R = 0 (allowed (200, inf))"),
            std::string::npos)
      << error_of(t);
}

TEST(FwConfig, TrapezoidCruiseSpeedRangeIsChecked) {
  std::string t = kGood;
  t.replace(t.find("type: quintic"), 13, "type: trapezoid\n  cruise_rad_s: 2");
  EXPECT_NE(error_of(t).find("trajectory.cruise_rad_s: 2 outside the allowed range (0.5, 1] rad/s"),
            std::string::npos)
      << error_of(t);
}

TEST(FwConfig, YamlSyntaxErrorNamesTheLine) {
  EXPECT_EQ(error_of("joint: 1\nmotor: {R_a_ohm: 10\n").rfind("j.yaml:", 0), 0u);
}

TEST(DisturbanceTable, ParsesOneRowPerCycle) {
  std::vector<double> d;
  const ConfigResult r = parse_disturbance_table(
      "# made by a planner\nt_s,d_Nm\n0,0.5\n0.001,-1.25\n0.002,3\n", "d.csv", 0.001, d);
  ASSERT_TRUE(r.ok) << r.error;
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[1], -1.25);
}

TEST(DisturbanceTable, RefusesEachKindOfBadInputNamingTheLine) {
  std::vector<double> d;
  auto err = [&](const std::string& text) {
    const ConfigResult r = parse_disturbance_table(text, "d.csv", 0.001, d);
    EXPECT_FALSE(r.ok);
    return r.error;
  };
  EXPECT_EQ(err("time,torque\n0,1\n").rfind("d.csv:1: header:", 0), 0u);
  EXPECT_EQ(err("t_s,d_Nm\n0,1\n0.002,1\n").rfind("d.csv:3: t_s: 0.002 must be row index", 0), 0u);
  EXPECT_EQ(err("t_s,d_Nm\n0,nan\n").rfind("d.csv:2: d_Nm:", 0), 0u);
  EXPECT_EQ(err("t_s,d_Nm\n0,1,2\n").rfind("d.csv:2: row:", 0), 0u);
  EXPECT_EQ(err("t_s,d_Nm\n0,20000\n").rfind("d.csv:2: d_Nm: 20000 outside", 0), 0u);
  EXPECT_EQ(err("t_s,d_Nm\n").rfind("d.csv:1: row: no data rows", 0), 0u);
  EXPECT_TRUE(d.empty());  // nothing written on failure
}

}  // namespace
}  // namespace dservo::app

namespace dservo::app {
namespace {

TEST(FwConfigInput, DuplicateKeyIsAnErrorNamingBothLines) {
  const std::string e = error_of(std::string("joint: 2\n") + kGood);
  EXPECT_EQ(e, "j.yaml:2: joint: duplicate key (first given on line 1)") << e;
  std::string t = kGood;
  t.replace(t.find("  q0_rad: 0\n"), 11, "  q0_rad: 0\n  q0_rad: 0.2\n");
  EXPECT_NE(error_of(t).find("j.yaml:10: trajectory.q0_rad: duplicate key (first given on line 9)"),
            std::string::npos)
      << error_of(t);
}

// A key may hold any byte (a double-quoted "\0" is a NUL): quoted printably in the message.
TEST(FwConfigInput, KeysWithNonPrintableBytesAreQuotedPrintably) {
  const std::string e = error_of(std::string("\"a\\0\\x1B\": 1\n") + kGood);
  EXPECT_EQ(e.rfind("j.yaml:1: a\\x00\\x1B: unknown key", 0), 0u) << e;
  for (char ch : e) EXPECT_TRUE(static_cast<unsigned char>(ch) >= 0x20 && static_cast<unsigned char>(ch) < 0x7F) << e;
}

TEST(FwConfigInput, ComplexKeyAndWrongTypesAreNamedNotYamlCppErrors) {
  EXPECT_NE(error_of(std::string(kGood) + "? [a]\n: 1\n").find("j.yaml:12: (key): a key must be a plain name"),
            std::string::npos)
      << error_of(std::string(kGood) + "? [a]\n: 1\n");
  std::string t = kGood;
  t.replace(t.find("type: quintic"), 13, "type: [quintic]");
  EXPECT_NE(error_of(t).find("j.yaml:8: trajectory.type: '[...] (a list)' is not one of"),
            std::string::npos)
      << error_of(t);
  t = kGood;
  t.replace(t.find("k_r: 100"), 8, "k_r: {a: 1}");
  EXPECT_NE(error_of(t).find("motor.k_r: '{...} (a mapping)' is not a number"), std::string::npos)
      << error_of(t);
}

TEST(FwConfigInput, DirectoryGivenAsConfigurationIsNamed) {
  AppConfig c;
  const ConfigResult r = load_config(::testing::TempDir(), c);
  ASSERT_FALSE(r.ok);
  EXPECT_NE(r.error.find("is a directory, not a configuration file"), std::string::npos) << r.error;
  const ConfigResult m = load_config(::testing::TempDir() + "/no-such-config.yaml", c);
  EXPECT_NE(m.error.find("no-such-config.yaml: cannot open the configuration file: no such file"),
            std::string::npos)
      << m.error;
}

TEST(FwConfigInput, BinaryFeedforwardTableIsQuotedShortAndPrintable) {
  std::string bin;
  for (int i = 0; i < 300; ++i) bin += static_cast<char>((i * 37 + 11) & 0xFF);
  std::vector<double> d;
  const ConfigResult r = parse_disturbance_table(bin, "d.csv", 0.001, d);
  ASSERT_FALSE(r.ok);
  EXPECT_LT(r.error.size(), 160u) << r.error;
  for (char ch : r.error) {
    const auto u = static_cast<unsigned char>(ch);
    EXPECT_TRUE(u >= 0x20 && u < 0x7F) << "byte 0x" << std::hex << int(u) << " in " << r.error;
  }
  EXPECT_EQ(r.error.rfind("d.csv:", 0), 0u) << r.error;
}

// The configuration of the issue: scheme 1, T_P = 1 us at 0.1 s, fixed point. Its feedforward
// lag coefficient used to come out near 7e53 and overflow QGain's conversion (UB under UBSan);
// now it is 1 - exp(-1e5) and the joint initialises with the fixed-point set.
TEST(FwConfigInput, SchemeOneWithTinyTpInFixedPointIsAcceptedWithoutOverflow) {
  const std::string t = R"(joint: 1
period_s: 0.1
motor: {R_a_ohm: 10, k_t_Nm_A: 2, k_v_V_s_rad: 2, I_m_kg_m2: 0.01, k_r: 100, b_avg_kg_m2: 50}
scheme: 1
gains: {K_P: 1, T_P_s: 1e-6}
scalar: fixed
limits: {q_min_rad: -1, q_max_rad: 1, qdot_max_rad_s: 5, v_max_V: 30}
trajectory: {type: quintic, q0_rad: 0, q1_rad: 0.5, duration_s: 1}
)";
  AppConfig c;
  const ConfigResult r = parse_config(t, "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  const auto sc = control::make_servo_config<control::FixedScalars>(c.joint.design, c.joint.servo);
  ASSERT_TRUE(sc.ok());
  EXPECT_LE(sc.config.ff.lag_alpha.to_double(), 1.0);
  EXPECT_GT(sc.config.ff.lag_alpha.to_double(), 0.99);
}

// parse_config checks with the configured scalar set: a scheme-3 configuration whose
// feedforward c2 = (1 + k_m K_A)/(k_m K_P K_V K_A) is about 1e37 is fine in double and beyond
// what the float set represents.
TEST(FwConfigInput, ValidatorIsTheConfiguredScalarSets) {
  const std::string t = R"(joint: 1
motor: {R_a_ohm: 10, k_t_Nm_A: 2, k_v_V_s_rad: 1e4, I_m_kg_m2: 0.01, k_r: 100, G_v: 1e-6}
scheme: 3
gains: {K_P: 1e-9, K_V: 1e-9, K_A: 1e-9}
filter: {omega_nf_rad_s: 100}
limits: {q_min_rad: -1, q_max_rad: 1, qdot_max_rad_s: 5, v_max_V: 30}
trajectory: {type: quintic, q0_rad: 0, q1_rad: 0.5, duration_s: 1}
)";
  AppConfig c;
  EXPECT_TRUE(parse_config(t + "scalar: double\n", "j.yaml", c).ok);
  const ConfigResult f = parse_config(t + "scalar: float\n", "j.yaml", c);
  ASSERT_FALSE(f.ok);
  EXPECT_NE(f.error.find("feedforward c2: refused by the joint application with scalar: float"),
            std::string::npos)
      << f.error;
}

// Supervision, reactions and the stop: read into the joint's configuration; ss1 is refused,
// naming the field, for a kind where the loop has no valid feedback.
TEST(FwConfig, SupervisionAndFaultReactionsAreRead) {
  AppConfig c;
  const std::string t = std::string(kGood) +
                        "supervision:\n"
                        "  following_error: {window_rad: 0.1, time_ms: 30}\n"
                        "  saturation_ms: 200\n"
                        "  sync_lost_periods: 40\n"
                        "fault_reactions: {following_error: sto, position_limit: ss1}\n"
                        "stop: {deceleration_rad_s2: 8, timeout_s: 1.5}\n";
  const ConfigResult r = parse_config(t, "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  const joint::JointConfig& j = c.joint;
  EXPECT_DOUBLE_EQ(j.supervision.following_error_window_rad, 0.1);
  EXPECT_DOUBLE_EQ(j.supervision.following_error_time_s, 0.03);
  EXPECT_DOUBLE_EQ(j.supervision.saturation_time_s, 0.2);
  EXPECT_EQ(j.supervision.sync_lost_periods, 40u);
  EXPECT_EQ(j.reactions[static_cast<std::size_t>(joint::FaultKind::kFollowingError)],
            joint::FaultReaction::kSto);
  EXPECT_EQ(j.reactions[static_cast<std::size_t>(joint::FaultKind::kPositionLimit)],
            joint::FaultReaction::kSs1);
  EXPECT_DOUBLE_EQ(j.stop.deceleration_rad_s2, 8);
  EXPECT_DOUBLE_EQ(j.stop.timeout_s, 1.5);
}

TEST(FwConfig, Ss1IsRefusedForAKindWithoutValidFeedback) {
  for (const char* kind : {"feedback_frozen", "feedback_jump", "sync_lost", "drive_fault"}) {
    const std::string e =
        error_of(std::string(kGood) + "fault_reactions: {" + kind + ": ss1}\n");
    EXPECT_NE(e.find(std::string("fault_reactions.") + kind), std::string::npos) << e;
    EXPECT_NE(e.find("only sto"), std::string::npos) << e;
  }
  const std::string e = error_of(std::string(kGood) + "fault_reactions: {saturation: brake}\n");
  EXPECT_NE(e.find("'brake' is not one of ss1, sto"), std::string::npos) << e;
}

// The feedback-quality window: read, defaults 200 / 15, each key refused out of its range
// naming the field; feedback_quality may take ss1 (its default) or sto.
TEST(FwConfig, FeedbackWindowIsReadAndCheckedAgainstItsRange) {
  AppConfig d;
  ASSERT_TRUE(parse_config(kGood, "j.yaml", d).ok);
  EXPECT_EQ(d.joint.supervision.feedback_window_cycles, 200u);
  EXPECT_EQ(d.joint.supervision.feedback_window_bad_max, 15u);
  EXPECT_EQ(d.joint.reactions[static_cast<std::size_t>(joint::FaultKind::kFeedbackQuality)],
            joint::FaultReaction::kSs1);
  AppConfig c;
  const ConfigResult r = parse_config(std::string(kGood) +
                                          "supervision: {feedback_window: {cycles: 100, bad_max: 4}}\n"
                                          "fault_reactions: {feedback_quality: sto}\n",
                                      "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_EQ(c.joint.supervision.feedback_window_cycles, 100u);
  EXPECT_EQ(c.joint.supervision.feedback_window_bad_max, 4u);
  EXPECT_EQ(c.joint.reactions[static_cast<std::size_t>(joint::FaultKind::kFeedbackQuality)],
            joint::FaultReaction::kSto);
  for (const char* bad : {"{cycles: 1}", "{cycles: 1025}", "{cycles: 100, bad_max: 100}",
                          "{cycles: 100, bad_max: -1}", "{window: 3}"}) {
    const std::string e = error_of(std::string(kGood) + "supervision: {feedback_window: " + bad + "}\n");
    EXPECT_NE(e.find("supervision.feedback_window"), std::string::npos) << bad << ": " << e;
  }
}

// The default window follows the feedforward: 0.25 rad with it, 1.0 rad without.
TEST(FwConfig, DefaultFollowingErrorWindowFollowsTheFeedforward) {
  AppConfig ff, noff;
  ASSERT_TRUE(parse_config(std::string(kGood) + "feedforward: true\n", "j.yaml", ff).ok);
  ASSERT_TRUE(parse_config(std::string(kGood) + "feedforward: false\n", "j.yaml", noff).ok);
  EXPECT_DOUBLE_EQ(ff.joint.supervision.following_error_window_rad, 0.25);
  EXPECT_DOUBLE_EQ(noff.joint.supervision.following_error_window_rad, 1.0);
}

}  // namespace
}  // namespace dservo::app

namespace dservo::app {
namespace {

// Real time's bounded wait for feedback after the SYNC: half the period unless given, at most
// 90 % of it (the command must still reach the drive before the next SYNC).
TEST(FwConfig, RealtimeFeedbackWaitIsPartOfThePeriod) {
  AppConfig d;
  ASSERT_TRUE(parse_config(kGood, "j.yaml", d).ok);
  EXPECT_DOUBLE_EQ(d.realtime_feedback_wait_us, 0.5 * d.joint.servo.period_s * 1e6);
  // At a period other than the default 1 ms (whose half is also AppConfig's initial 500 us):
  // half of it, with no realtime block and with one that leaves the wait out.
  for (const char* realtime : {"", "realtime: {}\n"}) {
    AppConfig p;
    const ConfigResult rp = parse_config(std::string(kGood) + "period_s: 0.002\n" + realtime, "j.yaml", p);
    ASSERT_TRUE(rp.ok) << rp.error;
    EXPECT_DOUBLE_EQ(p.realtime_feedback_wait_us, 1000.0) << "with '" << realtime << "'";
  }
  AppConfig c;
  const ConfigResult r = parse_config(std::string(kGood) + "realtime: {feedback_wait_us: 300}\n", "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_DOUBLE_EQ(c.realtime_feedback_wait_us, 300.0);
  const std::string e = error_of(std::string(kGood) + "realtime: {feedback_wait_us: 950}\n");
  EXPECT_NE(e.find("realtime.feedback_wait_us: 950 outside the allowed range [1, 900]"), std::string::npos) << e;
  EXPECT_NE(error_of(std::string(kGood) + "realtime: {wait: 3}\n").find("realtime"), std::string::npos);
}

}  // namespace
}  // namespace dservo::app

namespace dservo::app {
namespace {

// The `command` section: present makes the joint commanded; each key lands in its object, and
// a knot or slot period that does not divide the SYNC counter's overflow is refused by name.
TEST(FwConfig, CommandSectionMakesTheJointCommandedWithItsObjects) {
  AppConfig plain;
  ASSERT_TRUE(parse_config(kGood, "j.yaml", plain).ok);
  EXPECT_FALSE(plain.joint.commanded);
  AppConfig c;
  const std::string t = std::string(kGood) +
                        "command: {knot_period_ms: 2, gap_limit_knots: 5, supervisor_heartbeat_ms: 300,"
                        " slot_period: 3, profile: trapezoid, profile_velocity_rad_s: 0.5,"
                        " quick_stop_deceleration_rad_s2: 8, stop_jerk_rad_s3: 80}\n";
  const ConfigResult r = parse_config(t, "j.yaml", c);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(c.joint.commanded);
  EXPECT_EQ(c.joint.command.knot_period, 2);
  EXPECT_EQ(c.joint.command.gap_limit, 5);
  EXPECT_EQ(c.joint.command.supervisor_heartbeat, 0x007F012Cu);  // node 0x7F, 300 ms (0x1016.1)
  EXPECT_EQ(c.joint.command.slot_period, 3);
  EXPECT_EQ(c.joint.command.profile_type, 0);
  EXPECT_EQ(c.joint.command.profile_velocity_rad_s, 0.5);
  EXPECT_EQ(c.joint.command.quick_stop_deceleration_rad_s2, 8);
  EXPECT_EQ(c.joint.command.stop_jerk_rad_s3, 80);
  AppConfig bare;
  ASSERT_TRUE(parse_config(std::string(kGood) + "command:\n", "j.yaml", bare).ok);
  EXPECT_TRUE(bare.joint.commanded);
  EXPECT_EQ(error_of(std::string(kGood) + "command: {knot_period_ms: 7}\n"),
            "j.yaml:12: command.knot_period_ms: 7 does not divide the SYNC counter overflow 240 (allowed: 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 16, 20, 24, 30, 40, 48, 60, 80, 120, 240)");
  EXPECT_NE(error_of(std::string(kGood) + "command: {gap_limit_knots: 13}\n").find("j.yaml:12: command.gap_limit_knots"),
            std::string::npos);
  EXPECT_NE(error_of(std::string(kGood) + "command: {speed: 1}\n").find("j.yaml:12: command.speed: unknown key"),
            std::string::npos);
  const std::string table_too = error_of(std::string(kGood) + "command:\ndisturbance_feedforward: {table: t.csv}\n");
  EXPECT_NE(table_too.find("j.yaml:13: disturbance_feedforward.table: a commanded joint (command) takes its torque"),
            std::string::npos)
      << table_too;
}

}  // namespace
}  // namespace dservo::app
