// dservo-fw's configuration: the joint YAML file and the disturbance-feedforward table, both
// checked field by field; every error names the file, the line, the field and what is allowed.
// Configuration time only (allocates, may use exceptions internally; never on the loop path).
#pragma once

#include <string>
#include <vector>

#include "dservo/joint/joint.hpp"

namespace dservo::app {

struct AppConfig {
  joint::JointConfig joint{};
  std::vector<double> disturbance_Nm;  // one entry per control cycle (owned here)
  std::string disturbance_file;
  double lockstep_feedback_wait_ms = 100;  // bounded wait for this cycle's feedback after SYNC
  int sync_overflow = 240;                 // the SYNC producer's counter overflow (0x1019)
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
