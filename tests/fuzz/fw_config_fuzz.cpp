// The firmware configuration reader (firmware/app/src/config.cpp): any text is either
// accepted, with every value in its documented range and a joint that initialises with the
// configured scalar set, or refused with "FILE:LINE: FIELD: ..." (config.hpp's contract).
// parse_config never throws: an exception escaping here is a finding.
#include "config.hpp"
#include "fuzz_support.hpp"

namespace app = dservo::app;
namespace ctl = dservo::control;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string file = "/nonexistent/fuzz/joint.yaml";  // a relative table never resolves
  app::AppConfig c;
  const app::ConfigResult r = app::parse_config(text, file, c);
  if (!r.ok) {
    FUZZ_CHECK(dservo::fuzz::names_file_line_field(r.error, file), "error without file:line: field: %s",
               r.error.c_str());
    FUZZ_CHECK(r.error.size() < 2000, "error of %zu characters", r.error.size());
    return 0;
  }
  const auto& j = c.joint;
  FUZZ_CHECK(app::range::kPeriod_s.contains(j.servo.period_s), "period %g", j.servo.period_s);
  FUZZ_CHECK(j.joint >= 1 && j.joint <= 6, "joint %d", j.joint);
  FUZZ_CHECK(j.limits.q_min_rad < j.limits.q_max_rad && app::range::kPosition_rad.contains(j.limits.q_min_rad) &&
                 app::range::kPosition_rad.contains(j.limits.q_max_rad),
             "limits");
  FUZZ_CHECK(app::range::kSpeedLimit_rad_s.contains(j.limits.qdot_max_rad_s), "speed limit");
  FUZZ_CHECK(app::range::kVoltageLimit_V.contains(j.servo.v_max_V), "v_max %g", j.servo.v_max_V);
  FUZZ_CHECK(j.trajectory.q0_rad >= j.limits.q_min_rad && j.trajectory.q0_rad <= j.limits.q_max_rad, "q0");
  FUZZ_CHECK(j.trajectory.q1_rad >= j.limits.q_min_rad && j.trajectory.q1_rad <= j.limits.q_max_rad, "q1");
  FUZZ_CHECK(app::range::kTrajectoryDuration_s.contains(j.trajectory.duration_s), "duration");
  const ctl::Design& d = j.design;
  FUZZ_CHECK(ctl::kRealisableGain.contains(d.K_P), "K_P %g", d.K_P);
  FUZZ_CHECK(ctl::kRealisableTime_s.contains(d.T_m_s) || d.scheme == ctl::Scheme::kPosition, "T_m %g", d.T_m_s);
  FUZZ_CHECK(c.scalar == "double" || c.scalar == "float" || c.scalar == "fixed", "scalar");
  FUZZ_CHECK(c.disturbance_Nm.empty(), "a table was read from a path that does not exist");
  // The promise of the contract: the joint initialises with the configured set.
  dservo::joint::ConfigCheck chk;
  if (c.scalar == "fixed") chk = dservo::joint::Joint<ctl::FixedScalars>{}.init(j);
  if (c.scalar == "float") chk = dservo::joint::Joint<ctl::FloatScalars<float>>{}.init(j);
  if (c.scalar == "double") chk = dservo::joint::Joint<ctl::FloatScalars<double>>{}.init(j);
  FUZZ_CHECK(chk.ok(), "accepted but the joint refuses %s", chk.field);
  return 0;
}
