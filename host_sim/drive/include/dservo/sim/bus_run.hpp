// `dservo-sim run`: the plant on the CAN bus, one emulated CiA 402 drive (DriveNode) per
// driven joint; joints not driven are held by their brakes (Plant::set_locked_joints).
//
// Lockstep (deterministic, the default): the simulator is the SYNC producer and advances the
// plant one period only when the RPDO1 of every driven joint's controller for the cycle is in
// (or the wall-clock cycle deadline passed). Real time: SYNC on the simulator's own periodic
// timer; the plant advances one period per tick with the newest command of each drive.
// The protocol as implemented is in host_sim/README.md, "dservo-sim run: the drives on the bus".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dservo/sim/injected_frame.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/sim_fault.hpp"
#include "dservo/sim/types.hpp"

namespace dservo::sim {

enum class RunMode { kLockstep, kRealtime };

struct RunConfig {
  ArmModel model;
  std::string bus_spec;     ///< hal open_bus spec, e.g. loopback:NAME?wait_ms=5000
  std::vector<int> joints;  ///< driven joints, 1-based, strictly increasing
  RunMode mode = RunMode::kLockstep;
  double duration_s = 1.0;  ///< simulated time; cycles = round(duration / period)
  double period_s = 0.001;
  std::optional<JointVector> initial_q_rad;     ///< all joints; default 0 clamped into the limits
  std::optional<PayloadChange> payload_change;  ///< replaces the model file's, if given
  std::string telemetry_path, summary_path, candump_path;  ///< "" = not written
  double cycle_deadline_ms = 200.0;       ///< lockstep: wall-clock wait for a cycle's commands
  double start_timeout_s = 10.0;          ///< wall-clock wait for every controller's heartbeat
  std::uint32_t bitrate_bps = 1'000'000;  ///< for the computed bus load (classic CAN)
  std::uint32_t hold_stale_cycles = 1;    ///< DriveNodeConfig (see drive_node.hpp)
  std::uint32_t rpdo_timeout_cycles = 20;
  std::vector<SimFault> faults;  ///< injected faults (sim_fault.hpp), on driven joints only
  std::vector<InjectedFrame> injected_frames;  ///< frames put on the bus (injected_frame.hpp)
};

/// Thrown by run_on_bus during set-up for problems of the environment (bus cannot be opened,
/// output file cannot be written, controllers did not come up); never on the cycle path.
class RunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RunSummary;

/// Runs the scenario; returns 0 when all cycles ran (or a signal stopped it cleanly). Writes
/// the requested files and one summary line to stderr; the summary also into `*summary`
/// (if given), for the caller's verdict on the joints (run_outputs.hpp, joint_problems).
int run_on_bus(const RunConfig& config, RunSummary* summary = nullptr);

}  // namespace dservo::sim
