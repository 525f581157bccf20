// `dservo run`: options, results, and the pieces tests use.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"
#include "scenario.hpp"

namespace dservo::tools {

struct RunOptions {
  std::string scenario, bus, mode, out_dir;
  bool quiet = false;
};

struct JointResult {
  int joint = 0;
  double max_abs_error_rad = 0, rms_error_rad = 0, final_error_rad = 0, peak_voltage_V = 0;
  long deadline_misses = 0, frames_rejected = 0;
  std::size_t samples = 0;
};

struct RunResult {
  std::vector<JointResult> joints;
  double bus_load_percent = 0, real_time_factor = 0;
  unsigned frames_per_cycle = 0, bus_bits_per_cycle = 0;
  long cycles = 0;
  std::string mode, bus, out_dir;
};

struct BusChoice {
  std::string spec, reason, loopback_name;
  bool loopback = false;
};

BusChoice choose_bus(const std::string& requested);
RunResult run_scenario(const RunOptions& o);
std::string format_table(const RunResult& r);
nlohmann::json to_json(const RunResult& r);
int plot_run(const std::string& run_dir, bool quiet);

// The joint firmware's configuration for one driven joint (the dservo-fw config format).
void write_firmware_config(const Scenario& s, const JointSpec& j, const sim::ArmModel& model,
                           const sim::DriveDesignData& drive, const std::string& coupling_table,
                           const std::string& path);

}  // namespace dservo::tools
