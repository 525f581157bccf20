// `dservo run`: options, results, and the pieces tests use.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"
#include "scenario.hpp"

namespace dservo::tools {

// Exit status of `dservo run` (tools/dservo/README.md, "Exit status").
inline constexpr int kRunOk = 0;              // ran to the end; every joint clean, or as the scenario expects
inline constexpr int kRunProcessFailed = 1;   // a process died, could not start, or Ctrl-C
inline constexpr int kRunBadInput = 2;        // the scenario or the command line
inline constexpr int kRunJointFailed = 3;     // a joint faulted, lagged or ended disabled, not as expected

struct RunOptions {
  std::string scenario, bus, mode, out_dir;
  std::string engine = "processes";  // or "inproc" (engine_inproc.hpp)
  bool quiet = false;
  // 1..99: dservo run takes SCHED_FIFO at this priority before it starts the processes, which
  // inherit it (the bus, the simulator, every dservo-fw); 0: the scheduler is left alone.
  int rt_priority = 0;
};

// One fault of a joint, as its firmware's summary (source "joint") or the simulator's drive
// (source "drive") reports it. Kinds are the summaries' own names: dservo run has no list.
struct FaultRecord {
  std::string kind;
  std::string source = "joint";
  long first_cycle = -1;   // -1: not known
  long count = 1;
  bool after_run = false;  // fired after the simulator's last cycle: the end of the run, not the run
};

// An emergency message on the bus (candump log): from the joint's firmware or from its drive.
struct EmcyRecord {
  std::string from;  // "joint" or "drive"
  unsigned code = 0;
  double time_s = 0;  // candump time (lockstep: cycle x period)
  bool after_run = false;  // after the simulator's last SYNC
};

struct JointResult {
  int joint = 0;
  double max_abs_error_rad = 0, rms_error_rad = 0, final_error_rad = 0, peak_voltage_V = 0;
  long deadline_misses = 0;      // SYNCs the firmware never answered (newer ones were waiting)
  long frames_rejected = 0;      // by the firmware and by its drive
  long late_commands = 0;        // real time: cycles the drive had no new command (simulator)
  long missed_cycles = 0;        // lockstep: cycles closed at the deadline without the command (simulator)
  long joint_missed_cycles = 0;  // SYNCs the firmware skipped (its summary's missed_cycles, where given)
  // Real time: microseconds from the firmware taking a cycle's SYNC to its command sent (its
  // summary's sync_to_command_us; the quantiles are upper edges of 10 us buckets). 0 samples in
  // lockstep.
  struct SyncToCommand {
    long samples = 0;
    double p50_upper_us = 0, p99_upper_us = 0, max_us = 0;
  } sync_to_command;
  std::vector<FaultRecord> faults;
  // Stops the firmware began because an NMT command came ("NMT reset node (0x81) at cycle 800:
  // a controlled stop, escalated by feedback_missing at cycle 805"), from its summary's stops:
  // the why behind the faults that follow.
  std::vector<std::string> nmt_stops;
  std::vector<EmcyRecord> emcy;
  int final_drive_state = -1;  // CiA 402 state code at the end (4: Operation enabled); -1 not known
  bool ended_disabled = false;
  bool firmware_summary = false;  // its fw*-summary.json was read
  std::string final_fault, final_phase;
  std::size_t samples = 0;
};

// The first process that ended before the run did, and how the run then ended.
struct ProcessFailure {
  bool failed = false;
  std::string who;         // "the firmware of joint 2 (dservo-fw, pid 1234)"
  std::string how;         // "was killed by signal 9 (SIGKILL)"
  std::string last_words;  // the last line of its log
  std::string log_file;
  double at_s = 0;         // seconds after the processes were started
  double stopped_s = 0;    // seconds from noticing it until every other process had ended
  std::vector<std::string> others;  // how each other process then ended
};

struct Outcome {
  int status = kRunOk;
  std::vector<std::string> problems;  // what makes the run fail, each naming the joint and why
  std::vector<std::string> met;       // expected faults that came in their window
};

struct RunResult {
  std::vector<JointResult> joints;
  double bus_load_percent = 0, real_time_factor = 0;
  unsigned frames_per_cycle = 0, bus_bits_per_cycle = 0;
  long cycles = 0, planned_cycles = 0;
  bool sim_summary = false, interrupted = false;
  std::string mode, bus, out_dir;
  int rt_priority = 0;  // SCHED_FIFO priority every process ran at (0: the default scheduler)
  ProcessFailure failure;
  std::vector<std::string> notes;  // firmware that exited by itself as the run ended
  Outcome outcome;
};

struct BusChoice {
  std::string spec, reason, loopback_name;
  bool loopback = false;
};

BusChoice choose_bus(const std::string& requested);
RunResult run_scenario(const RunOptions& o);

// The run's outputs in `r.out_dir` (plant.csv, the summaries, the firmware telemetry, the
// candump log) into r.joints and the bus figures; writes telemetry.csv. What is missing (a
// process that died) is left out, never made up.
void collect_results(const Scenario& s, RunResult& r);
// The outcome of a collected run against what the scenario expects (`expect:`).
Outcome judge(const Scenario& s, const RunResult& r);

std::string format_table(const RunResult& r);
// The lines after the table: the process that failed, or the joints' problems, or the
// expected outcome met.
std::string format_outcome(const RunResult& r);
nlohmann::json to_json(const RunResult& r);
int plot_run(const std::string& run_dir, bool quiet);

// The joint firmware's configuration for one driven joint (the dservo-fw config format).
void write_firmware_config(const Scenario& s, const JointSpec& j, const sim::ArmModel& model,
                           const sim::DriveDesignData& drive, const std::string& coupling_table,
                           const std::string& path);

}  // namespace dservo::tools
