// dservo-fw's summary of a run, as a struct, and its JSON (written at the end of the run, after
// the loop: this part may allocate). The keys are those firmware/app/README.md lists; `dservo
// run` (tools/dservo) and the tests read them.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "dservo/app/run_stats.hpp"
#include "dservo/hal/periodic_timer.h"
#include "dservo/joint/joint.hpp"

namespace dservo::app {

struct FwSummary {
  unsigned joint = 0, controller_node_id = 0, drive_node_id = 0;
  std::string mode;  // "lockstep" or "realtime"
  uint64_t cycles = 0, running_cycles = 0;
  uint64_t sync_cycles = 0;  // SYNC periods from the first SYNC to the last one taken
  // Feedback frames (TPDO1) that failed a check, by reason, and status frames (TPDO2).
  struct Rejected {
    uint32_t total = 0, wrong_crc = 0, wrong_length = 0, repeated = 0, wrong_sequence = 0;
    uint32_t late = 0;  // bound to an earlier SYNC cycle (protocol/e2e.hpp)
    uint32_t status_frames = 0;
  } frames_rejected;
  struct Feedback {
    uint32_t ok = 0, ok_some_lost = 0, lost_frames = 0, initial = 0, no_new_data = 0;
  } feedback;
  uint32_t bad_feedback_cycles = 0, deadline_misses = 0, faults = 0;
  std::array<uint32_t, joint::kFaultKinds> faults_by_kind{};  // only non-zero ones are written
  std::array<uint32_t, joint::kFaultKinds> fault_first_cycle{};  // written for non-zero counts
  std::string final_fault, final_phase;
  // Fault reactions: the stops taken, by kind and outcome, and every stop's record.
  uint32_t ss1_stops = 0, sto_stops = 0, stops_at_rest = 0, escalations = 0;
  uint32_t nmt_stops = 0, nmt_resets = 0, holds = 0, fault_resets = 0;
  // A commanded joint: its controller's state at the end and what its supervisor's commands did.
  bool commanded = false;
  std::string command_state;
  int command_mode = 0;
  unsigned command_statusword = 0;
  joint::CommandPortCounters command{};
  protocol::system::StreamCounters stream{};  // the knot receiver's (dropped knots by reason)
  uint32_t commands_refused = 0;  // moves/segments/stops the control step refused
  std::vector<joint::StopRecord> stops;
  uint32_t stops_dropped = 0;
  std::string final_reaction;  // running, ss1, sto, holding, none
  std::string run_end;         // stopped (signal), cycles (--cycles), sync_lost, bus_lost
  // How close the run came to each supervision threshold (peak, and the threshold it fires at).
  struct Peaks {
    double following_error_rad = 0, following_error_window_rad = 0;
    uint32_t saturated_cycles = 0, saturation_cycles = 0;
    double position_step_ratio = 0;  // the largest step / the allowed step (fires above 1)
    uint32_t frozen_cycles = 0;      // the longest run of one count that reached the rule's length
    double frozen_reference_counts = 0, frozen_reference_limit_counts = 0;
    double frozen_velocity_counts = 0, frozen_velocity_limit_counts = 0;
    uint32_t feedback_window_bad = 0, feedback_window_bad_max = 0;  // fires above the max
  } supervision_peaks;
  uint32_t commands_sent = 0, boot_ups = 0, nmt_commands = 0, drive_emcy = 0;
  long allocations_after_start = 0;
  double max_abs_error_rad = 0, rms_error_rad = 0, final_error_rad = 0, peak_voltage_V = 0;
  // Realtime: per cycle, microseconds from taking the SYNC to the sent command (RPDO1), the
  // wait for the drive's TPDO1 included (sync_runner.hpp); the quantiles are upper edges of
  // 10 us buckets. Lockstep: no samples, all 0 (nothing there reads the clock for a step).
  struct Latency {
    uint64_t samples = 0;
    double min = 0, mean = 0, p50_upper = 0, p99_upper = 0, max = 0;
  } sync_to_command_us;
};

// How the joint ended its run, beyond its counters.
struct FwEnd {
  joint::FaultKind final_fault = joint::FaultKind::kNone;
  joint::Phase final_phase = joint::Phase::kIdle;
  joint::ReactionState final_reaction = joint::ReactionState::kNone;
  const joint::SafeStop* stops = nullptr;  // the stop records (may be nullptr)
  joint::SupervisionPeaks peaks{};
  const char* run_end = "stopped";
  const joint::CommandPort* command = nullptr;  // a commanded joint's port (nullptr: not commanded)
  uint64_t sync_cycles = 0;  // SyncRunner::sync_cycles
};

// The summary of a joint's run from its counters, its end, its run statistics and the loop's
// SYNC-to-command latency.
FwSummary make_summary(const joint::JointConfig& cfg, bool lockstep, const joint::Counters& c,
                       const FwEnd& end, const RunStats& stats, const hal::LatencyStats& latency,
                       long allocations);

std::string summary_json(const FwSummary& s);
// To `path`, or stdout for "" and "-". False (and a line on stderr) if it cannot be written.
bool write_summary(const FwSummary& s, const std::string& path);

}  // namespace dservo::app
