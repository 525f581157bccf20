// `dservo run --engine inproc`: the whole lockstep system in this one process and thread. The
// simulator's core (SimCore: the plant and one emulated drive per driven joint), every joint's
// firmware (Joint<S> behind the same JointPort and SyncRunner that dservo-fw runs), and a
// bus (InprocBus, engine_inproc.cpp) that does what the loopback bus on virtual time does: each
// node's frames in the order it sent them, arbitrated among the nodes by identifier, every
// frame seen by every other node in that one order, the firmware's acceptance filters applied.
// It writes the files the process engine's programs write (plant.csv, sim-summary.json,
// candump.log, fwJ.csv, fwJ-summary.json), so that collect_results() reads both alike.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "dservo/sim/model.hpp"
#include "scenario.hpp"

namespace dservo::tools {

// The reason the in-process engine cannot run `s` in `mode` ("file:line: field: why"), or ""
// when it can. What needs processes or a wall clock is refused: realtime mode, the loopback
// broker's bus faults.
std::string inproc_refusal(const Scenario& s, const std::string& mode);

// Runs `s` to its end in this thread, or until SIGINT/SIGTERM (install_stop_handler(): then
// the files are written up to the last whole cycle and the simulator's summary says
// `interrupted`). `fw_configs[i]` is the firmware configuration of
// s.joints[i] (as dservo-fw reads it); `initial_q_rad` every joint's start angle. Files go
// into `out`. Throws std::runtime_error for what cannot be set up (a configuration the firmware
// refuses, a file that cannot be written).
void run_inproc(const Scenario& s, const sim::ArmModel& model, const std::vector<double>& initial_q_rad,
                const std::vector<std::string>& fw_configs, const std::filesystem::path& out);

}  // namespace dservo::tools
