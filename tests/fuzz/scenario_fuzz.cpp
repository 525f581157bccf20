// The scenario reader (tools/dservo/scenario.cpp, parse_scenario): any text is a scenario
// whose values are within their ranges and those of the model and the firmware (its name printable
// ASCII, fit for file names), or a
// ScenarioError naming the file, the line and the field (scenario.hpp's contract). The file
// stands beside the shipped scenarios so that `model: ../models/...` resolves; any other
// exception escaping is a finding.
#include <cmath>

#include "config.hpp"
#include "fuzz_support.hpp"
#include "scenario.hpp"

namespace tools = dservo::tools;
namespace fwr = dservo::app::range;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string file = std::string(DSERVO_SOURCE_DIR) + "/host_sim/scenarios/fuzz.yaml";
  try {
    const tools::Scenario s = tools::parse_scenario(text, file);
    FUZZ_CHECK(fwr::kPeriod_s.contains(s.period_s), "period %g", s.period_s);
    FUZZ_CHECK(s.duration_s >= s.period_s && std::isfinite(s.duration_s), "duration");
    FUZZ_CHECK(!s.joints.empty() && s.model_dof >= 1, "joints");
    FUZZ_CHECK(!s.name.empty() && s.name.size() <= 100 && s.name.find_first_of("/\\") == std::string::npos, "name");
    for (char ch : s.name) FUZZ_CHECK(ch >= 0x20 && ch < 0x7F, "name byte 0x%02x", static_cast<unsigned char>(ch));
    FUZZ_CHECK(s.initial_q_rad.empty() || static_cast<int>(s.initial_q_rad.size()) == s.model_dof, "initial q");
    for (double q : s.initial_q_rad) FUZZ_CHECK(std::isfinite(q), "initial q %g", q);
    for (const auto& j : s.joints) {
      FUZZ_CHECK(j.joint >= 1 && j.joint <= s.model_dof, "joint %d", j.joint);
      FUZZ_CHECK(fwr::kTrajectoryDuration_s.contains(j.trajectory.duration_s), "duration");
      FUZZ_CHECK(fwr::kSpeedLimit_rad_s.contains(tools::firmware_speed_limit_rad_s(j.trajectory)), "speed");
      FUZZ_CHECK(std::isfinite(j.trajectory.q0_rad) && std::isfinite(j.trajectory.q1_rad), "targets");
    }
  } catch (const tools::ScenarioError& e) {
    const std::string msg = e.what();
    FUZZ_CHECK(dservo::fuzz::names_file_line_field(msg, file), "error without file:line: %s", msg.c_str());
  }
  return 0;
}
