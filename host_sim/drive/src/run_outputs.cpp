#include "dservo/sim/run_outputs.hpp"

#include <cmath>
#include <utility>

#include "dservo/protocol/bus_load.hpp"
#include "dservo/sim/sim_core.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

namespace dservo::sim {

namespace {
constexpr int kOperationEnabled = static_cast<int>(protocol::cia402::State::kOperationEnabled);
}  // namespace

std::size_t format_telemetry_row(const TelemetryRow& r, char* buf, std::size_t size) {
  // "{}" is fmt's shortest round-trip representation: exact, and the same bytes every run.
  const auto res = fmt::format_to_n(buf, size, "{},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.cycle,
                                    r.t_s, r.joint, r.q_rad, r.qd_rad_s, r.q_motor_rad, r.v_c_V,
                                    r.v_a_V, r.current_A, r.d_Nm, r.drive_state, r.brake_engaged,
                                    r.power_stage);
  return res.size <= size ? res.size : 0;
}

std::size_t format_candump_line(std::uint64_t time_us, const char* iface, std::uint32_t id,
                                bool extended, const std::uint8_t* data, std::size_t len, char* buf,
                                std::size_t size) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  char hex[2 * 64 + 1];
  std::size_t n = 0;
  for (std::size_t i = 0; i < len && i < 64; ++i) {
    hex[n++] = kHex[data[i] >> 4];
    hex[n++] = kHex[data[i] & 0x0F];
  }
  hex[n] = '\0';
  const auto res = extended
                       ? fmt::format_to_n(buf, size, "({}.{:06}) {} {:08X}#{}\n",
                                          time_us / 1000000u, time_us % 1000000u, iface, id, hex)
                       : fmt::format_to_n(buf, size, "({}.{:06}) {} {:03X}#{}\n",
                                          time_us / 1000000u, time_us % 1000000u, iface, id, hex);
  return res.size <= size ? res.size : 0;
}

std::string candump_iface(const std::string& bus_spec) {
  const auto colon = bus_spec.find(':');
  std::string name = colon == std::string::npos ? bus_spec : bus_spec.substr(colon + 1);
  const auto q = name.find('?');
  if (q != std::string::npos) name = name.substr(0, q);
  return name.empty() ? "can" : name;
}

std::vector<std::string> joint_problems(const RunSummary& s) {
  std::vector<std::string> out;
  for (const JointSummary& j : s.joints) {
    std::string p;
    const auto add = [&p](const std::string& what) { p += (p.empty() ? "" : ", ") + what; };
    if (j.drive.faults > 0) {
      add(fmt::format("its drive faulted {} time{}{}", j.drive.faults, j.drive.faults == 1 ? "" : "s",
                      j.first_fault_cycle >= 0 ? fmt::format(", first in cycle {}", j.first_fault_cycle) : ""));
    }
    if (j.missed_cycles > 0) add(fmt::format("{} cycles closed at the deadline without its command", j.missed_cycles));
    if (j.late_commands > 0) add(fmt::format("{} cycles without a new command (late)", j.late_commands));
    if (j.final_state != kOperationEnabled) {
      add(fmt::format("its drive ended disabled (CiA 402 state {}, not Operation enabled)", j.final_state));
    }
    // EMCYs alone are reports, not failures: the drive sends one for every frame it rejects
    // (0x8200), which a bus fault the binding absorbs can cause without any effect on the joint;
    // the faults they announce are counted above. The count is in the summary.
    if (!p.empty()) out.push_back(fmt::format("joint {}: {}", j.joint, p));
  }
  return out;
}

std::string summary_json(const RunSummary& s) {
  using nlohmann::json;
  json joints = json::array();
  for (const JointSummary& j : s.joints) {
    const DriveRejects& r = j.drive.rejected;
    joints.push_back({
        {"joint", j.joint},
        {"missed_cycles", j.missed_cycles},
        {"late_commands", j.late_commands},
        {"frames_rejected",
         {{"e2e_repeated", r.e2e_repeated},
          {"e2e_late", r.e2e_late},
          {"e2e_wrong_sequence", r.e2e_wrong_sequence},
          {"e2e_wrong_crc", r.e2e_wrong_crc},
          {"e2e_wrong_length", r.e2e_wrong_length},
          {"invalid_field", r.invalid_field},
          {"mode_mismatch", r.mode_mismatch},
          {"bad_service", r.bad_service},
          {"total", r.total()},
          {"not_operational", r.not_operational}}},
        {"drive_faults", j.drive.faults},
        {"commands_accepted", j.drive.commands_accepted},
        {"stale_cycles", j.drive.stale_cycles},
        {"heartbeat_timeouts", j.drive.heartbeat_timeouts},
        {"voltage_clamped_cycles", j.drive.voltage_clamped_cycles},
        {"emcy_sent", j.drive.emcy_sent},
        {"sdo_requests", j.drive.sdo_requests},
        {"sdo_refused_in_motion", j.drive.sdo_refused_in_motion},
        {"nmt_commands", j.drive.nmt_commands},
        {"final_drive_state", j.final_state},
        {"ended_disabled", j.final_state != kOperationEnabled},
        {"first_fault_cycle", j.first_fault_cycle >= 0 ? json(j.first_fault_cycle) : json()},
    });
  }
  const double cycles = s.cycles > 0 ? static_cast<double>(s.cycles) : 1.0;
  const double bits_per_cycle = static_cast<double>(s.cycle_bits) / cycles;
  const double cycle_bit_times = static_cast<double>(s.bitrate_bps) * s.period_s;
  const double sim_time_s = static_cast<double>(s.cycles) * s.period_s;
  json j = {
      {"mode", s.mode},
      {"bus", s.bus},
      {"model", s.model},
      {"period_s", s.period_s},
      {"cycles", s.cycles},
      {"interrupted", s.interrupted},
      {"joints", joints},
      {"held_joints", s.held_joints},
      {"bus_frames", s.bus_frames},
      {"bus_frames_in_cycles", s.cycle_frames},
      {"bus_frames_per_cycle", static_cast<double>(s.cycle_frames) / cycles},
      {"bus_frames_per_cycle_max", s.max_cycle_frames},
      {"bitrate_bps", s.bitrate_bps},
      {"bus_bits_per_cycle", bits_per_cycle},
      {"bus_bits_per_cycle_max", s.max_cycle_bits},
      {"bus_load_percent", 100.0 * bits_per_cycle / cycle_bit_times},
      {"bus_load_percent_max", 100.0 * static_cast<double>(s.max_cycle_bits) / cycle_bit_times},
      {"bus_load_steady_percent", s.steady_load_percent},
      {"send_failures", s.send_failures},
      {"deadline_misses", s.deadline_misses},
      {"start_wait_s", s.start_wait_s},
      {"wall_time_s", s.wall_time_s},
      {"real_time_factor", s.wall_time_s > 0.0 ? sim_time_s / s.wall_time_s : 0.0},
      {"joint_problems", joint_problems(s)},
  };
  return j.dump(2) + "\n";
}

RunSummary begin_summary(const SimCore& core, std::string mode, std::string bus, std::string model,
                         double period_s, std::uint32_t bitrate_bps) {
  RunSummary s;
  s.mode = std::move(mode);
  s.bus = std::move(bus);
  s.model = std::move(model);
  s.period_s = period_s;
  s.bitrate_bps = bitrate_bps;
  s.held_joints = core.held_joints();
  for (std::size_t k = 0; k < core.drive_count(); ++k) {
    JointSummary js;
    js.joint = core.joint(k);
    s.joints.push_back(js);
  }
  protocol::bus::CycleTraffic traffic;
  traffic.joints = static_cast<std::uint8_t>(core.drive_count());
  protocol::bus::BusConfig bc;
  bc.nominal_bps = bitrate_bps;
  const auto period_us = static_cast<std::uint32_t>(std::llround(period_s * 1e6));
  const auto load = protocol::bus::cycle_load(traffic, bc, static_cast<std::uint32_t>(period_us * 1000u));
  s.steady_load_percent = static_cast<double>(load.load_permyriad) / 100.0;
  return s;
}

}  // namespace dservo::sim
