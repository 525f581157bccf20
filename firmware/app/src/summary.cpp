#include "dservo/app/summary.hpp"

#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>

namespace dservo::app {

namespace {

// The latency in microseconds to the nanosecond, as the summary has always given it.
double three_decimals(double us) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3f", us);
  return std::strtod(buf, nullptr);
}

}  // namespace

FwSummary make_summary(const joint::JointConfig& cfg, bool lockstep, const joint::Counters& c,
                       joint::FaultKind final_fault, joint::Phase final_phase,
                       const RunStats& stats, const hal::LatencyStats& wake, long allocations) {
  FwSummary s;
  s.joint = cfg.joint;
  s.controller_node_id = cfg.controller_node_id;
  s.drive_node_id = cfg.drive_node_id;
  s.mode = lockstep ? "lockstep" : "realtime";
  s.cycles = stats.cycles;
  s.running_cycles = stats.running;
  const auto& f = c.feedback;
  s.frames_rejected.total = c.frames_rejected;
  s.frames_rejected.wrong_crc = f.wrong_crc;
  s.frames_rejected.wrong_length = f.wrong_length;
  s.frames_rejected.repeated = f.repeated;
  s.frames_rejected.wrong_sequence = f.wrong_sequence;
  s.frames_rejected.late = f.late;
  s.frames_rejected.status_frames = c.drive_status.wrong_crc + c.drive_status.wrong_length +
                                    c.drive_status.repeated + c.drive_status.wrong_sequence;
  s.feedback = {f.ok, f.ok_some_lost, f.lost_frames, f.initial, f.no_new_data};
  s.bad_feedback_cycles = c.bad_feedback_cycles;
  s.deadline_misses = c.deadline_misses;
  s.faults = c.faults;
  s.faults_by_kind = c.faults_by_kind;
  s.final_fault = joint::to_string(final_fault);
  s.final_phase = joint::to_string(final_phase);
  s.commands_sent = c.commands_sent;
  s.boot_ups = c.boot_ups;
  s.nmt_commands = c.nmt_commands;
  s.drive_emcy = c.drive_emcy;
  s.allocations_after_start = allocations;
  s.max_abs_error_rad = stats.max_abs_e_rad;
  s.rms_error_rad = stats.rms_e_rad();
  s.final_error_rad = stats.final_e_rad;
  s.peak_voltage_V = stats.peak_v_V;
  s.wake_latency_us.samples = wake.samples();
  s.wake_latency_us.min = three_decimals(static_cast<double>(wake.min_ns()) / 1e3);
  s.wake_latency_us.mean = three_decimals(wake.mean_ns() / 1e3);
  s.wake_latency_us.p99_upper =
      three_decimals(static_cast<double>(wake.quantile_upper_ns(0.99)) / 1e3);
  s.wake_latency_us.max = three_decimals(static_cast<double>(wake.max_ns()) / 1e3);
  return s;
}

std::string summary_json(const FwSummary& s) {
  using nlohmann::ordered_json;
  ordered_json by_kind = ordered_json::object();
  for (std::size_t k = 1; k < joint::kFaultKinds; ++k) {
    if (s.faults_by_kind[k] == 0) continue;
    by_kind[joint::to_string(static_cast<joint::FaultKind>(k))] = s.faults_by_kind[k];
  }
  const FwSummary::Rejected& r = s.frames_rejected;
  const FwSummary::Feedback& f = s.feedback;
  const FwSummary::WakeLatency& w = s.wake_latency_us;
  ordered_json j;
  j["joint"] = s.joint;
  j["controller_node_id"] = s.controller_node_id;
  j["drive_node_id"] = s.drive_node_id;
  j["mode"] = s.mode;
  j["cycles"] = s.cycles;
  j["running_cycles"] = s.running_cycles;
  j["frames_rejected"] = {{"total", r.total},
                          {"wrong_crc", r.wrong_crc},
                          {"wrong_length", r.wrong_length},
                          {"repeated", r.repeated},
                          {"wrong_sequence", r.wrong_sequence},
                          {"late", r.late},
                          {"status_frames", r.status_frames}};
  j["feedback"] = {{"ok", f.ok},
                   {"ok_some_lost", f.ok_some_lost},
                   {"lost_frames", f.lost_frames},
                   {"initial", f.initial},
                   {"no_new_data", f.no_new_data}};
  j["bad_feedback_cycles"] = s.bad_feedback_cycles;
  j["deadline_misses"] = s.deadline_misses;
  j["faults"] = s.faults;
  j["faults_by_kind"] = by_kind;
  j["final_fault"] = s.final_fault;
  j["final_phase"] = s.final_phase;
  j["commands_sent"] = s.commands_sent;
  j["boot_ups"] = s.boot_ups;
  j["nmt_commands"] = s.nmt_commands;
  j["drive_emcy"] = s.drive_emcy;
  j["allocations_after_start"] = s.allocations_after_start;
  j["max_abs_error_rad"] = s.max_abs_error_rad;
  j["rms_error_rad"] = s.rms_error_rad;
  j["final_error_rad"] = s.final_error_rad;
  j["peak_voltage_V"] = s.peak_voltage_V;
  j["wake_latency_us"] = {{"samples", w.samples},
                          {"min", w.min},
                          {"mean", w.mean},
                          {"p99_upper", w.p99_upper},
                          {"max", w.max}};
  return j.dump(2) + "\n";
}

bool write_summary(const FwSummary& s, const std::string& path) {
  const std::string text = summary_json(s);
  if (path.empty() || path == "-") {
    std::fputs(text.c_str(), stdout);
    return true;
  }
  std::FILE* fp = std::fopen(path.c_str(), "w");
  if (!fp) {
    std::fprintf(stderr, "dservo-fw: cannot write %s\n", path.c_str());
    return false;
  }
  std::fputs(text.c_str(), fp);
  std::fclose(fp);
  return true;
}

}  // namespace dservo::app
