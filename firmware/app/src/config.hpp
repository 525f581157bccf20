// dservo-fw's configuration: the joint YAML file and the disturbance-feedforward table, both
// checked field by field; every error names the file, the line, the field and what is allowed.
// Configuration time only (allocates, may use exceptions internally; never on the loop path).
//
// Error contract (parse_config, load_config, parse_disturbance_table): they never throw
// (std::bad_alloc aside). A result with ok == true carries a configuration that every value is
// within the ranges below and that Joint<S>::init accepts for the configured scalar set S; with
// ok == false, `error` reads "FILE:LINE: FIELD: what is wrong" (the table's FILE is the table),
// quotes at most a short printable excerpt of the input, and `out` is left untouched. Refused
// too: duplicate keys, non-scalar keys, a value of the wrong type, a directory or an unreadable
// file.
#pragma once

#include <string>
#include <vector>

#include "dservo/joint/joint.hpp"

namespace dservo::app {

// The ranges of the configuration's numbers that other readers check against as well: the
// scenario reader of `dservo` refuses a value the firmware would refuse, in its own file.
struct Range {
  double lo;
  double hi;
  constexpr bool contains(double x) const { return x == x && x >= lo && x <= hi; }
};
namespace range {
inline constexpr Range kPeriod_s{1e-4, 0.1};
inline constexpr Range kTrajectoryDuration_s{1e-3, 1e6};
inline constexpr Range kTrajectoryStart_s{0, 1e6};
inline constexpr Range kCruise_rad_s{0, 1e4};
inline constexpr Range kPosition_rad{-1e3, 1e3};
inline constexpr Range kSpeedLimit_rad_s{1e-6, 1e4};
inline constexpr double kVoltageLimitMax_V = 1000;  // and the bus range at voltage_lsb_uV
inline constexpr Range kVoltageLimit_V{1e-3, kVoltageLimitMax_V};
inline constexpr Range kOmegaN_rad_s{0, 1e4};
inline constexpr Range kZeta{0, 10};
inline constexpr Range kXR{0, 1e12};
inline constexpr Range kDesignTime_s{0, 100};
inline constexpr Range kFilterOmega_rad_s{1, 1e5};
inline constexpr Range kFilterZeta{0.1, 5};
inline constexpr Range kDisturbance_Nm{-1e4, 1e4};
// Motor data (section 3 of the paper); the gear ratio is signed, |k_r| in kGearRatioMagnitude.
inline constexpr Range kR_a_ohm{1e-6, 1e6};
inline constexpr Range kK_t_Nm_A{1e-6, 1e4};
inline constexpr Range kK_v_V_s_rad{1e-6, 1e4};
inline constexpr Range kI_m_kg_m2{1e-9, 1e3};
inline constexpr Range kGearRatioMagnitude{1e-3, 1e4};
inline constexpr Range kB_avg_kg_m2{0, 1e6};
inline constexpr Range kG_v{1e-6, 1e6};
// Supervision and the controlled stop (joint side).
inline constexpr Range kFollowingErrorWindow_rad{1e-6, 1e3};
inline constexpr Range kSupervisionTime_ms{0, 60000};
inline constexpr Range kPositionStepFactor{1, 1000};
inline constexpr Range kStopDeceleration_rad_s2{1e-3, 1e5};
inline constexpr Range kStopJerk_rad_s3{1e-3, 1e7};
inline constexpr Range kStopTimeout_s{1e-3, 600};
inline constexpr Range kRestVelocity_rad_s{0, 1e3};
// Commanded motion: the profile's velocity, acceleration and deceleration (0x6081/83/84).
inline constexpr Range kProfileRate{1e-3, 1e5};
// The default following-error window: a loop with the feedforward tracks within a small
// fraction of it; one without lags by design (the shipped scenarios without feedforward lag by
// up to 0.60 rad: textbook-tra4-a-noff), so its default is wider.
inline constexpr double kFollowingErrorWindowFeedforward_rad = 0.25;
inline constexpr double kFollowingErrorWindowNoFeedforward_rad = 1.0;
}  // namespace range

struct AppConfig {
  joint::JointConfig joint{};
  std::vector<double> disturbance_Nm;  // one entry per control cycle (owned here)
  std::string disturbance_file;
  double lockstep_feedback_wait_ms = 100;  // bounded wait for this cycle's feedback after SYNC
  int sync_overflow = 240;                 // the SYNC producer's counter overflow (0x1019)
  double realtime_feedback_wait_us = 500;   // realtime: bounded wait for feedback after SYNC
  std::string source;                      // the file it came from
  std::string scalar = "double";           // the control law's scalar set: double, float, fixed
};

struct ConfigResult {
  bool ok = false;
  std::string error;  // "FILE:LINE: FIELD: ..." when !ok
};

// Parses YAML text (file_name for messages and for resolving a relative table path).
ConfigResult parse_config(const std::string& text, const std::string& file_name, AppConfig& out);
ConfigResult load_config(const std::string& path, AppConfig& out);

// Disturbance feedforward table (CSV): comment lines start with '#'; the first other line is
// the header "t_s,d_Nm"; then one row per control cycle, t_s = i * period_s (within 1e-6 of a
// period), d_Nm the motor-side coupling torque estimate, finite, |d| <= 1e4 N m.
ConfigResult parse_disturbance_table(const std::string& text, const std::string& file_name,
                                     double period_s, std::vector<double>& out);

}  // namespace dservo::app
