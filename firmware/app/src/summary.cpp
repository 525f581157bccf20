#include "dservo/app/summary.hpp"

#include <cmath>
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
                       const FwEnd& end, const RunStats& stats, const hal::LatencyStats& latency,
                       long allocations) {
  FwSummary s;
  s.joint = cfg.joint;
  s.controller_node_id = cfg.controller_node_id;
  s.drive_node_id = cfg.drive_node_id;
  s.mode = lockstep ? "lockstep" : "realtime";
  s.cycles = stats.cycles;
  s.running_cycles = stats.running;
  s.sync_cycles = end.sync_cycles;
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
  s.fault_first_cycle = c.fault_first_cycle;
  s.final_fault = joint::to_string(end.final_fault);
  s.final_phase = joint::to_string(end.final_phase);
  s.ss1_stops = c.ss1_stops;
  s.sto_stops = c.sto_stops;
  s.stops_at_rest = c.stops_at_rest;
  s.escalations = c.escalations;
  s.nmt_stops = c.nmt_stops;
  s.nmt_resets = c.nmt_resets;
  s.holds = c.holds;
  s.fault_resets = c.fault_resets;
  s.commands_refused = c.commands_refused;
  if (end.command != nullptr) {
    static const char* const kStates[] = {"not_ready_to_switch_on", "switch_on_disabled", "ready_to_switch_on",
                                          "switched_on",            "operation_enabled",  "quick_stop_active",
                                          "fault_reaction_active",  "fault"};
    s.commanded = true;
    const auto st = static_cast<std::size_t>(end.command->state());
    s.command_state = st < 8 ? kStates[st] : "?";
    s.command_mode = end.command->mode();
    s.command_statusword = end.command->statusword();
    s.command = end.command->counters();
    s.stream = end.command->stream_counters();
  }
  if (end.stops != nullptr) {
    s.stops.assign(end.stops->log().begin(), end.stops->log().begin() + static_cast<std::ptrdiff_t>(end.stops->log_size()));
    s.stops_dropped = end.stops->dropped();
  }
  s.final_reaction = joint::to_string(end.final_reaction);
  s.run_end = end.run_end;
  const joint::Encoder enc = joint::Encoder::make(cfg.encoder_cpr, cfg.k_r);
  const double count_rad = std::fabs(enc.rad_per_count / enc.k_r);
  const joint::MotionSupervisorConfig mc = joint::MotionSupervisorConfig::from(cfg, enc);
  FwSummary::Peaks& p = s.supervision_peaks;
  p.following_error_rad = end.peaks.following_error_rad;
  p.following_error_window_rad = mc.window_rad;
  p.saturated_cycles = end.peaks.saturated_cycles;
  p.saturation_cycles = mc.saturation_cycles;
  p.position_step_ratio = end.peaks.step_ratio;
  p.frozen_cycles = end.peaks.frozen_cycles;
  p.frozen_reference_counts = end.peaks.frozen_reference_rad / count_rad;
  p.frozen_reference_limit_counts = cfg.supervision.frozen_reference_counts;
  p.frozen_velocity_counts = end.peaks.frozen_velocity_rad / count_rad;
  p.frozen_velocity_limit_counts = cfg.supervision.frozen_velocity_counts;
  p.feedback_window_bad = end.peaks.feedback_window_bad;
  p.feedback_window_bad_max = cfg.supervision.feedback_window_bad_max;
  s.commands_sent = c.commands_sent;
  s.boot_ups = c.boot_ups;
  s.nmt_commands = c.nmt_commands;
  s.drive_emcy = c.drive_emcy;
  s.allocations_after_start = allocations;
  s.max_abs_error_rad = stats.max_abs_e_rad;
  s.rms_error_rad = stats.rms_e_rad();
  s.final_error_rad = stats.final_e_rad;
  s.peak_voltage_V = stats.peak_v_V;
  FwSummary::Latency& l = s.sync_to_command_us;
  l.samples = latency.samples();
  l.min = three_decimals(static_cast<double>(latency.min_ns()) / 1e3);
  l.mean = three_decimals(latency.mean_ns() / 1e3);
  l.p50_upper = three_decimals(static_cast<double>(latency.quantile_upper_ns(0.5)) / 1e3);
  l.p99_upper = three_decimals(static_cast<double>(latency.quantile_upper_ns(0.99)) / 1e3);
  l.max = three_decimals(static_cast<double>(latency.max_ns()) / 1e3);
  return s;
}

std::string summary_json(const FwSummary& s) {
  using nlohmann::ordered_json;
  ordered_json by_kind = ordered_json::object();
  for (std::size_t k = 1; k < joint::kFaultKinds; ++k) {
    if (s.faults_by_kind[k] == 0) continue;
    by_kind[joint::to_string(static_cast<joint::FaultKind>(k))] = s.faults_by_kind[k];
  }
  ordered_json first = ordered_json::object();
  for (std::size_t k = 1; k < joint::kFaultKinds; ++k) {
    if (s.faults_by_kind[k] == 0) continue;
    first[joint::to_string(static_cast<joint::FaultKind>(k))] = s.fault_first_cycle[k];
  }
  ordered_json stops = ordered_json::array();
  for (const joint::StopRecord& x : s.stops) {
    ordered_json o;
    o["cycle"] = x.cycle;
    o["cause"] = x.fault != joint::FaultKind::kNone ? joint::to_string(x.fault) : "nmt";
    if (x.fault == joint::FaultKind::kNone) o["nmt_command"] = x.nmt_command;
    o["reaction"] = joint::to_string(x.reaction);
    o["outcome"] = joint::to_string(x.outcome);
    if (x.outcome == joint::StopOutcome::kEscalated) o["escalated_by"] = joint::to_string(x.escalated_by);
    o["end_cycle"] = x.end_cycle;
    if (x.reaction == joint::FaultReaction::kSs1) {
      o["start_q_rad"] = x.start_q_rad;
      o["start_qdot_rad_s"] = x.start_qdot_rad_s;
      o["ramp_distance_rad"] = x.ramp_distance_rad;
      o["ramp_time_s"] = x.ramp_time_s;
      o["distance_rad"] = x.distance_rad;
      o["step_V"] = x.step_V;
    }
    stops.push_back(o);
  }
  const FwSummary::Peaks& p = s.supervision_peaks;
  const FwSummary::Rejected& r = s.frames_rejected;
  const FwSummary::Feedback& f = s.feedback;
  const FwSummary::Latency& w = s.sync_to_command_us;
  ordered_json j;
  j["joint"] = s.joint;
  j["controller_node_id"] = s.controller_node_id;
  j["drive_node_id"] = s.drive_node_id;
  j["mode"] = s.mode;
  j["cycles"] = s.cycles;
  j["running_cycles"] = s.running_cycles;
  j["sync_cycles"] = s.sync_cycles;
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
  j["faults_first_cycle"] = first;
  j["final_fault"] = s.final_fault;
  j["final_phase"] = s.final_phase;
  j["final_reaction"] = s.final_reaction;
  j["run_end"] = s.run_end;
  j["ss1_stops"] = s.ss1_stops;
  j["sto_stops"] = s.sto_stops;
  j["stops_at_rest"] = s.stops_at_rest;
  j["escalations"] = s.escalations;
  j["nmt_stops"] = s.nmt_stops;
  j["nmt_resets"] = s.nmt_resets;
  j["holds"] = s.holds;
  j["fault_resets"] = s.fault_resets;
  if (s.commanded) {
    const joint::CommandPortCounters& k = s.command;
    j["command"] = {{"state", s.command_state},
                    {"mode", s.command_mode},
                    {"statusword", s.command_statusword},
                    {"frames_rejected", k.frames_rejected},
                    {"setpoints_accepted", k.setpoints_accepted},
                    {"setpoints_refused", k.setpoints_refused},
                    {"moves_started", k.moves_started},
                    {"segments", k.segments},
                    {"link_stops", k.link_stops},
                    {"stream_gaps", k.stream_gaps},
                    {"supervisor_timeouts", k.supervisor_timeouts},
                    {"commands_refused", s.commands_refused},
                    {"knots", s.stream.knots},
                    {"knots_dropped",
                     {{"incomplete", s.stream.incomplete},
                      {"rejected_frames", s.stream.rejected_frames},
                      {"late_or_early", s.stream.late_or_early},
                      {"bad_tag", s.stream.bad_tag},
                      {"duplicate", s.stream.duplicate},
                      {"overflowed", s.stream.overflowed}}},
                    {"sdo", {{"requests", k.sdo_requests},
                             {"aborts", k.sdo_aborts},
                             {"writes", k.sdo_writes},
                             {"answers_replaced", k.sdo_answers_replaced}}},
                    {"events", {{"sent", k.events_sent}, {"dropped", k.events_dropped}}}};
  }
  j["stops"] = stops;
  j["stops_dropped"] = s.stops_dropped;
  j["commands_sent"] = s.commands_sent;
  j["boot_ups"] = s.boot_ups;
  j["nmt_commands"] = s.nmt_commands;
  j["drive_emcy"] = s.drive_emcy;
  j["allocations_after_start"] = s.allocations_after_start;
  j["max_abs_error_rad"] = s.max_abs_error_rad;
  j["rms_error_rad"] = s.rms_error_rad;
  j["final_error_rad"] = s.final_error_rad;
  j["peak_voltage_V"] = s.peak_voltage_V;
  j["supervision_peaks"] = {{"following_error_rad", p.following_error_rad},
                            {"following_error_window_rad", p.following_error_window_rad},
                            {"saturated_cycles", p.saturated_cycles},
                            {"saturation_cycles", p.saturation_cycles},
                            {"position_step_ratio", p.position_step_ratio},
                            {"frozen_cycles", p.frozen_cycles},
                            {"frozen_reference_counts", p.frozen_reference_counts},
                            {"frozen_reference_limit_counts", p.frozen_reference_limit_counts},
                            {"frozen_velocity_counts", p.frozen_velocity_counts},
                            {"frozen_velocity_limit_counts", p.frozen_velocity_limit_counts},
                            {"feedback_window_bad", p.feedback_window_bad},
                            {"feedback_window_bad_max", p.feedback_window_bad_max}};
  j["sync_to_command_us"] = {{"samples", w.samples},   {"min", w.min},
                             {"mean", w.mean},         {"p50_upper", w.p50_upper},
                             {"p99_upper", w.p99_upper}, {"max", w.max}};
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
