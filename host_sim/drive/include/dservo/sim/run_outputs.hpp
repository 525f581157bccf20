// The file formats of `dservo-sim run`: telemetry CSV rows, candump log lines and the summary
// JSON. Row and line formatters write into a caller's buffer (no allocation on the cycle path).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "dservo/protocol/frame.hpp"
#include "dservo/sim/drive_node.hpp"

namespace dservo::sim {

/// CSV header line (with the newline) of the telemetry file.
inline constexpr const char* kTelemetryHeader =
    "cycle,t_s,joint,q_rad,qd_rad_s,q_motor_rad,v_c_V,v_a_V,current_A,d_Nm,drive_state,"
    "brake_engaged,power_stage\n";

/// One telemetry row: the state at the end of cycle `cycle` (t_s = (cycle + 1) period), v_c
/// the voltage held over the cycle, drive_state the CiA 402 state code 0..7 (TPDO1 coding)
/// after the cycle's step, brake_engaged the plant's brake at the end of the cycle (1 holds),
/// power_stage the drive's amplifier over the cycle (0 open, 1 on, 2 shorted). New columns
/// go at the end, so readers of the first ones are unaffected. Doubles in shortest round-trip form, so identical runs give
/// identical bytes.
struct TelemetryRow {
  std::uint32_t cycle = 0;
  double t_s = 0.0;
  int joint = 1;
  double q_rad = 0.0, qd_rad_s = 0.0, q_motor_rad = 0.0;
  double v_c_V = 0.0, v_a_V = 0.0, current_A = 0.0, d_Nm = 0.0;
  int drive_state = 0;
  int brake_engaged = 1;  ///< the plant's brake of the joint at the end of the cycle (0/1)
  int power_stage = 0;    ///< the drive's amplifier over the cycle: PowerStage (0 open, 1 on, 2 shorted)
};
/// Writes the row with its newline into buf; returns the length (0 if it did not fit).
std::size_t format_telemetry_row(const TelemetryRow& row, char* buf, std::size_t size);

/// A candump log line `(SECONDS.MICROS) IFACE ID#DATA\n` (the format canplayer replays):
/// the id as 3 hex digits (8 for extended ids), the data as upper-case hex pairs.
std::size_t format_candump_line(std::uint64_t time_us, const char* iface, std::uint32_t id,
                                bool extended, const std::uint8_t* data, std::size_t len, char* buf,
                                std::size_t size);

/// The interface name a bus spec gives in the candump log: the part between ':' and '?'
/// ("loopback:arm?wait_ms=5" -> "arm"), "can" if empty.
std::string candump_iface(const std::string& bus_spec);

struct JointSummary {
  int joint = 1;
  std::uint32_t missed_cycles = 0;  ///< lockstep: no RPDO1 before the cycle deadline
  std::uint32_t late_commands = 0;  ///< real time: no RPDO1 between two SYNCs
  DriveCounters drive{};
  int final_state = 0;
  std::int64_t first_fault_cycle = -1;  ///< first cycle the drive ended in Fault (reaction); -1 none
};

struct RunSummary {
  std::string mode;  ///< "lockstep" or "realtime"
  std::string bus;
  std::string model;
  std::uint64_t cycles = 0;
  double period_s = 0.001;
  std::vector<JointSummary> joints;
  std::vector<int> held_joints;
  std::uint64_t bus_frames = 0;      ///< every frame sent or received, start-up included
  std::uint64_t cycle_frames = 0;    ///< of those, sent or received from the first SYNC on
  std::uint64_t cycle_bits = 0;      ///< worst-case bit times of cycle_frames
  std::uint64_t max_cycle_bits = 0;  ///< the busiest cycle
  std::uint32_t max_cycle_frames = 0;
  std::uint64_t send_failures = 0;  ///< frames the bus refused or timed out
  std::uint32_t bitrate_bps = 1'000'000;
  double steady_load_percent = 0.0;   ///< bus_load::cycle_load of SYNC + N x (RPDO1+TPDO1)
  std::uint64_t deadline_misses = 0;  ///< real time: sim timer overruns
  double wall_time_s = 0.0;           ///< first SYNC to the end
  double start_wait_s = 0.0;          ///< boot-up to the first SYNC
  bool interrupted = false;           ///< stopped by SIGINT/SIGTERM
};

/// What went wrong for each driven joint, one line each ("joint 2: its drive faulted 1 time,
/// first in cycle 812"): a drive that faulted, cycles missed (lockstep) or commands late (real
/// time), a drive that ended outside Operation enabled. Empty: every joint came through clean.
/// `dservo-sim run` exits 3 when it is not empty (host_sim/README.md).
std::vector<std::string> joint_problems(const RunSummary& s);

/// The summary as JSON text (keys in the README). Derived fields: bus_frames_per_cycle,
/// bus_bits_per_cycle (mean worst case), bus_load_percent (of bitrate x period),
/// real_time_factor (simulated time / wall time).
std::string summary_json(const RunSummary& s);

class SimCore;
/// A run's summary before its first cycle, the same for every engine that runs `core`: how it
/// runs, one entry per driven joint, the held joints and the bus's steady load at
/// `bitrate_bps` and `period_s`.
RunSummary begin_summary(const SimCore& core, std::string mode, std::string bus, std::string model,
                         double period_s, std::uint32_t bitrate_bps);

}  // namespace dservo::sim
