// `dservo run`'s table, the lines under it, and its JSON.
#include <fmt/format.h>

#include "run.hpp"

namespace dservo::tools {
namespace {

std::string faults_cell(const JointResult& j) {
  std::string t;
  for (const FaultRecord& f : j.faults) {
    std::string one = (f.source == "drive" ? "drive:" : "") + f.kind;
    if (f.first_cycle >= 0) one += fmt::format("@{}", f.first_cycle);
    if (f.after_run) one += "(after)";
    t += (t.empty() ? "" : ",") + one;
  }
  return t.empty() ? "-" : t;
}

std::size_t emcy_in_run(const JointResult& j) {
  std::size_t n = 0;
  for (const EmcyRecord& e : j.emcy) n += e.after_run ? 0 : 1;
  return n;
}

std::string end_cell(const JointResult& j) {
  if (j.final_drive_state < 0) return "?";
  return j.ended_disabled ? "disabled" : "enabled";
}

}  // namespace

std::string format_table(const RunResult& r) {
  std::string t = fmt::format("{:>5} {:>14} {:>14} {:>14} {:>10} {:>8} {:>5} {:>6} {:>8} {:>4} {:>8}  {}\n", "joint", "max |e| rad",
                              "RMS e rad", "final e rad", "peak V", "deadline", "late", "missed", "rejected", "EMCY", "end",
                              "faults");
  for (const JointResult& j : r.joints) {
    t += fmt::format("{:>5} {:>14.6g} {:>14.6g} {:>14.6g} {:>10.4g} {:>8} {:>5} {:>6} {:>8} {:>4} {:>8}  {}\n", j.joint,
                     j.max_abs_error_rad, j.rms_error_rad, j.final_error_rad, j.peak_voltage_V, j.deadline_misses,
                     j.late_commands, std::max(j.missed_cycles, j.joint_missed_cycles), j.frames_rejected, emcy_in_run(j),
                     end_cell(j), faults_cell(j));
  }
  for (const JointResult& j : r.joints) {
    const JointResult::SyncToCommand& l = j.sync_to_command;
    if (l.samples > 0) {
      t += fmt::format("joint {}: SYNC to command p50 <= {:.0f} us, p99 <= {:.0f} us, max {:.1f} us ({} cycles)\n", j.joint,
                       l.p50_upper_us, l.p99_upper_us, l.max_us, l.samples);
    }
  }
  t += fmt::format("bus {} ({}): {} frames per cycle, worst case {} bit times, {:.1f}% of the cycle at the configured bitrate\n",
                   r.bus, r.mode, r.frames_per_cycle, r.bus_bits_per_cycle, r.bus_load_percent);
  if (r.real_time_factor > 0) t += fmt::format("{} cycles, real-time factor {:.2f}\n", r.cycles, r.real_time_factor);
  if (r.rt_priority > 0) t += fmt::format("every process at SCHED_FIFO priority {}\n", r.rt_priority);
  return t;
}

std::string format_outcome(const RunResult& r) {
  std::string t;
  const ProcessFailure& f = r.failure;
  if (f.failed) {
    t += fmt::format("dservo run: FAILED: {} {} {:.3f} s into the run", f.who, f.how, f.at_s);
    if (r.cycles > 0) t += fmt::format(" (the plant had run {} of {} cycles)", r.cycles, r.planned_cycles);
    t += fmt::format("; every other process stopped {:.3f} s later\n", f.stopped_s);
    if (!f.last_words.empty()) t += fmt::format("  its last words ({}): {}\n", f.log_file, f.last_words);
    for (const std::string& o : f.others) t += "  then " + o + "\n";
  }
  for (const std::string& n : r.notes) t += "dservo run: note: " + n + "\n";
  for (const std::string& p : r.outcome.problems) t += "dservo run: " + p + "\n";
  if (!r.outcome.met.empty() && r.outcome.status == kRunOk) {
    t += "dservo run: the outcome the scenario expects:";
    for (const std::string& m : r.outcome.met) t += " " + m + ";";
    t.back() = '\n';
  }
  if (r.outcome.status == kRunJointFailed) {
    t += fmt::format("dservo run: exit status {}: a joint faulted, lagged or ended disabled, and the scenario does not expect it\n",
                     kRunJointFailed);
  }
  return t;
}

nlohmann::json to_json(const RunResult& r) {
  nlohmann::ordered_json j;
  j["joints"] = nlohmann::json::array();
  for (const JointResult& x : r.joints) {
    nlohmann::ordered_json o;
    o["joint"] = x.joint;
    o["max_abs_error_rad"] = x.max_abs_error_rad;
    o["rms_error_rad"] = x.rms_error_rad;
    o["final_error_rad"] = x.final_error_rad;
    o["peak_voltage_V"] = x.peak_voltage_V;
    o["deadline_misses"] = x.deadline_misses;
    o["frames_rejected"] = x.frames_rejected;
    o["late_commands"] = x.late_commands;
    o["missed_cycles"] = x.missed_cycles;
    o["joint_missed_cycles"] = x.joint_missed_cycles;
    if (x.sync_to_command.samples > 0) {
      o["sync_to_command_us"] = nlohmann::ordered_json{{"samples", x.sync_to_command.samples},
                                                       {"p50_upper", x.sync_to_command.p50_upper_us},
                                                       {"p99_upper", x.sync_to_command.p99_upper_us},
                                                       {"max", x.sync_to_command.max_us}};
    }
    o["faults"] = nlohmann::json::array();
    for (const FaultRecord& f : x.faults) {
      nlohmann::ordered_json fo;
      fo["kind"] = f.kind;
      fo["source"] = f.source;
      fo["first_cycle"] = f.first_cycle >= 0 ? nlohmann::json(f.first_cycle) : nlohmann::json();
      fo["count"] = f.count;
      fo["after_run"] = f.after_run;
      o["faults"].push_back(fo);
    }
    o["emcy"] = nlohmann::json::array();
    for (const EmcyRecord& e : x.emcy) {
      o["emcy"].push_back(nlohmann::ordered_json{{"from", e.from}, {"code", e.code}, {"time_s", e.time_s}, {"after_run", e.after_run}});
    }
    o["final_drive_state"] = x.final_drive_state >= 0 ? nlohmann::json(x.final_drive_state) : nlohmann::json();
    o["ended_disabled"] = x.ended_disabled;
    o["final_fault"] = x.final_fault;
    o["final_phase"] = x.final_phase;
    j["joints"].push_back(o);
  }
  j["bus_load_percent"] = r.bus_load_percent;
  j["mode"] = r.mode;
  j["rt_priority"] = r.rt_priority;
  j["bus"] = r.bus;
  j["frames_per_cycle"] = r.frames_per_cycle;
  j["cycles"] = r.cycles;
  j["planned_cycles"] = r.planned_cycles;
  j["out_dir"] = r.out_dir;
  nlohmann::ordered_json out;
  out["status"] = r.outcome.status;
  out["problems"] = r.outcome.problems;
  out["expected_and_met"] = r.outcome.met;
  out["notes"] = r.notes;
  if (r.failure.failed) {
    out["process_failure"] = nlohmann::ordered_json{{"who", r.failure.who},         {"how", r.failure.how},
                                                    {"at_s", r.failure.at_s},       {"stopped_s", r.failure.stopped_s},
                                                    {"last_words", r.failure.last_words}, {"then", r.failure.others}};
  }
  j["outcome"] = out;
  return j;
}

}  // namespace dservo::tools
