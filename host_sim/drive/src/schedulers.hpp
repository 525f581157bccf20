// The ways of keeping time of `dservo-sim run`, each a loop that runs the core (SimCore) over
// the bus (SimPort): the start phase (wait for every controller), lockstep (the cycle ends when
// every controller's cycle has ended, rule 3 of the bus contract, or at a wall-clock deadline)
// and real time (a cycle per tick of the simulator's own periodic timer). See host_sim/README.md,
// "dservo-sim run: the drives on the bus".
#pragma once

#include <csignal>
#include <cstdint>
#include <string>
#include <vector>

#include "dservo/hal/clock.h"
#include "dservo/sim/run_outputs.hpp"
#include "dservo/sim/sim_core.hpp"
#include "recorder.hpp"
#include "sim_port.hpp"

namespace dservo::sim {

/// Longest single blocking receive of a scheduler, so that a signal is noticed promptly.
inline constexpr std::int64_t kMaxReceiveWait_ns = 20'000'000;

struct Schedule {
  SimCore& core;
  SimPort& port;
  Recorder& recorder;
  hal::Clock& clock;
  RunSummary& summary;                     // missed cycles, late commands, timer overruns
  const volatile std::sig_atomic_t& stop;  // set by SIGINT/SIGTERM
  std::uint64_t cycles = 0;                // cycles to run
  double period_s = 0.001;
};

/// Boot-up, then every drive's heartbeat each 100 ms of wall clock until a boot-up or heartbeat
/// of every controller came (RunError after `timeout_s`, naming the joints; `bus_spec` for the
/// message), then every drive's heartbeat once more.
void wait_for_controllers(Schedule& s, double timeout_s, const std::string& bus_spec);

/// Lockstep: per cycle, SYNC and the bursts, then frames until the cycle is complete or
/// `cycle_deadline_ms` after the SYNC; a joint without an RPDO1 by then counts a missed cycle.
void run_lockstep(Schedule& s, double cycle_deadline_ms);

/// Real time: each tick closes the cycle begun at the previous one with the newest commands
/// (a joint without one counts a late command), then begins the next.
void run_realtime(Schedule& s);

/// The end of a cycle: the core steps, its frames go out (in the cycle that ended), the rows
/// and the cycle's bus load are recorded.
void finish_cycle(Schedule& s);

}  // namespace dservo::sim
