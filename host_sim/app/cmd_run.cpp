// `dservo-sim run`: the plant on the CAN bus, one emulated CiA 402 drive per driven joint
// (host_sim/drive, README "dservo-sim run: the drives on the bus"). This file checks the
// command line; dservo::sim::run_on_bus does the work.
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "cli_common.hpp"
#include "commands.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/sim/bus_run.hpp"
#include "dservo/sim/injected_frame.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/router.hpp"
#include "dservo/sim/run_outputs.hpp"
#include "dservo/sim/sim_fault.hpp"

namespace dservo::sim::cli {
namespace {

// Exit status of a run whose cycles all ran but a joint's drive faulted, missed cycles or
// commands, or ended disabled (0 every joint clean, 1 the run failed, 2 bad input).
constexpr int kJointProblems = 3;

struct RunArgs {
  std::string model, bus, mode = "lockstep", payload_change, telemetry, summary, candump;
  std::vector<int> joints;
  std::vector<double> initial_q;
  double duration_s = 0.0;
  double period_s = 0.001;
  double cycle_deadline_ms = 200.0;
  double start_timeout_s = 10.0;
  double bitrate_bps = 1e6;
  int hold_stale_cycles = 1;
  int rpdo_timeout_cycles = 20;
  std::vector<std::string> faults;  // --inject-fault, repeatable
  std::vector<std::string> frames;  // --inject-frame, repeatable
};

void check_range(const char* flag, double v, double lo, double hi, const char* unit) {
  if (!std::isfinite(v) || v < lo || v > hi) {
    throw UsageError(
        fmt::format("{} = {}: must be a finite number in [{}, {}] {}", flag, v, lo, hi, unit));
  }
}
void check_open_low(const char* flag, double v, double lo, double hi, const char* unit) {
  if (!std::isfinite(v) || v <= lo || v > hi) {
    throw UsageError(
        fmt::format("{} = {}: must be a finite number in ({}, {}] {}", flag, v, lo, hi, unit));
  }
}

PayloadChange parse_payload_change(const std::string& text, double duration_s) {
  const auto colon = text.find(':');
  double t = 0.0, m = 0.0;
  bool ok = colon != std::string::npos;
  if (ok) {
    try {
      std::size_t used_t = 0, used_m = 0;
      const std::string ts = text.substr(0, colon), ms = text.substr(colon + 1);
      t = std::stod(ts, &used_t);
      m = std::stod(ms, &used_m);
      ok = used_t == ts.size() && used_m == ms.size();
    } catch (const std::exception&) {
      ok = false;
    }
  }
  if (!ok) {
    throw UsageError(fmt::format(
        "--payload-change = '{}': expected T_S:MASS_KG, e.g. 0.5:10 (10 kg from t = 0.5 s)", text));
  }
  check_range("--payload-change time", t, 0.0, duration_s, "s (within --duration-s)");
  check_range("--payload-change mass", m, 0.0, 1e5, "kg");
  PayloadChange pc;
  pc.time_s = t;
  pc.payload.mass_kg = m;  // a point mass at the last frame's origin
  return pc;
}

int run(const RunArgs& a) {
  RunConfig c;
  c.model = load_model_file(a.model);
  const int n = c.model.dof();

  hal::BusSpec spec;
  std::string err;
  if (!hal::parse_bus_spec(a.bus, spec, err)) {
    throw UsageError(fmt::format("--bus {}: {}", a.bus, err));
  }
  c.bus_spec = a.bus;

  if (a.joints.empty()) throw UsageError("--joints: at least one joint");
  std::vector<int> joints = a.joints;
  std::sort(joints.begin(), joints.end());
  for (std::size_t i = 0; i < joints.size(); ++i) {
    if (joints[i] < 1 || joints[i] > n) {
      throw UsageError(fmt::format("--joints: joint {} is outside 1..{} (the joints of '{}')",
                                   joints[i], n, c.model.name));
    }
    if (i > 0 && joints[i] == joints[i - 1]) {
      throw UsageError(fmt::format("--joints: joint {} is listed twice", joints[i]));
    }
  }
  c.joints = joints;

  if (a.mode == "lockstep") {
    c.mode = RunMode::kLockstep;
  } else if (a.mode == "realtime") {
    c.mode = RunMode::kRealtime;
  } else {
    throw UsageError(fmt::format("--mode = '{}': must be lockstep or realtime", a.mode));
  }

  check_range("--period-s", a.period_s, 1e-5, 1.0, "s");
  const double period_us = a.period_s * 1e6;
  if (std::fabs(period_us - std::round(period_us)) > 1e-6) {
    throw UsageError(
        fmt::format("--period-s = {}: must be a whole number of microseconds", a.period_s));
  }
  c.period_s = a.period_s;
  check_open_low("--duration-s", a.duration_s, 0.0, 1e6, "s");
  if (a.duration_s < a.period_s) {
    throw UsageError(
        fmt::format("--duration-s = {}: shorter than one period ({} s)", a.duration_s, a.period_s));
  }
  c.duration_s = a.duration_s;

  if (!a.initial_q.empty()) {
    const JointVector q = joint_vector("--initial-q", a.initial_q, c.model, -100.0, 100.0, "rad");
    for (int i = 0; i < n; ++i) {
      const Joint& jt = c.model.joints[static_cast<std::size_t>(i)];
      if (q[i] < jt.q_min_rad || q[i] > jt.q_max_rad) {
        throw UsageError(fmt::format(
            "--initial-q: value {} (joint {}) = {}: must be within the joint limits [{}, {}] rad "
            "of {}",
            i + 1, i + 1, q[i], jt.q_min_rad, jt.q_max_rad, c.model.source));
      }
    }
    c.initial_q_rad = q;
  }
  if (!a.payload_change.empty())
    c.payload_change = parse_payload_change(a.payload_change, a.duration_s);

  check_open_low("--cycle-deadline-ms", a.cycle_deadline_ms, 0.0, 600000.0, "ms");
  check_open_low("--start-timeout-s", a.start_timeout_s, 0.0, 3600.0, "s");
  check_range("--bitrate", a.bitrate_bps, 10000.0, 8e6, "bit/s");
  if (a.hold_stale_cycles < 0 || a.hold_stale_cycles > 1000) {
    throw UsageError(fmt::format("--hold-stale-cycles = {}: must be an integer in [0, 1000]",
                                 a.hold_stale_cycles));
  }
  if (a.rpdo_timeout_cycles < 1 || a.rpdo_timeout_cycles > 1000000) {
    throw UsageError(fmt::format("--rpdo-timeout-cycles = {}: must be an integer in [1, 1000000]",
                                 a.rpdo_timeout_cycles));
  }
  c.cycle_deadline_ms = a.cycle_deadline_ms;
  c.start_timeout_s = a.start_timeout_s;
  c.bitrate_bps = static_cast<std::uint32_t>(a.bitrate_bps);
  c.hold_stale_cycles = static_cast<std::uint32_t>(a.hold_stale_cycles);
  c.rpdo_timeout_cycles = static_cast<std::uint32_t>(a.rpdo_timeout_cycles);
  for (const std::string& text : a.faults) {
    SimFault f;
    std::string why;
    if (!parse_sim_fault(text, f, why)) throw UsageError("--inject-fault " + why);
    if (std::find(c.joints.begin(), c.joints.end(), f.joint) == c.joints.end()) {
      throw UsageError(
          fmt::format("--inject-fault '{}': joint {} is not in --joints", text, f.joint));
    }
    c.faults.push_back(f);
  }
  const std::uint64_t cycles = static_cast<std::uint64_t>(std::llround(c.duration_s / c.period_s));
  for (const std::string& text : a.frames) {
    InjectedFrame f;
    std::string why;
    if (!parse_injected_frame(text, f, why)) throw UsageError("--inject-frame " + why);
    if (f.cycle >= cycles) {
      throw UsageError(fmt::format("--inject-frame '{}': cycle {} is not a cycle of the run (0..{})",
                                   text, f.cycle, cycles - 1));
    }
    if (Router(c.joints).is_own(f.frame.id)) {
      throw UsageError(fmt::format(
          "--inject-frame '{}': 0x{:03X} is an identifier the simulator sends itself (SYNC, or a "
          "drive's EMCY, TPDO, SDO answer or heartbeat)", text, f.frame.id));
    }
    c.injected_frames.push_back(f);
  }
  c.telemetry_path = a.telemetry;
  c.summary_path = a.summary;
  c.candump_path = a.candump;
  RunSummary summary;
  const int rc = run_on_bus(c, &summary);
  if (rc != 0) return rc;
  // Every cycle ran: a joint whose drive faulted, lagged or ended disabled makes it 3.
  const std::vector<std::string> problems = joint_problems(summary);
  for (const std::string& p : problems) std::fprintf(stderr, "dservo-sim run: %s\n", p.c_str());
  return problems.empty() ? 0 : kJointProblems;
}

}  // namespace

Runner add_run_command(CLI::App& app) {
  auto a = std::make_shared<RunArgs>();
  CLI::App* sub = app.add_subcommand(
      "run", "Run the plant on a CAN bus: one emulated CiA 402 drive per driven joint");
  sub->footer(
      "Exit status: 0 every cycle ran and every drive came through clean (or SIGINT/SIGTERM stopped it),\n"
      "3 every cycle ran but a drive faulted, a cycle closed without its command (lockstep) or without a\n"
      "new one (realtime), or a drive ended outside Operation enabled (one line per joint on stderr),\n"
      "2 bad input, 1 the bus or a controller failed.");
  sub->add_option("--model", a->model, "Model file (YAML)")->required();
  sub->add_option("--bus", a->bus, "Bus spec: loopback:NAME, socketcan:IF, inproc:NAME")
      ->required();
  sub->add_option("--joints", a->joints, "Driven joints, 1-based (others are held by brakes)")
      ->required()
      ->delimiter(',');
  sub->add_option("--mode", a->mode, "lockstep (deterministic, default) or realtime")
      ->capture_default_str();
  sub->add_option("--duration-s", a->duration_s, "Simulated time [s]")->required();
  sub->add_option("--period-s", a->period_s, "Cycle period [s]")->capture_default_str();
  sub->add_option("--initial-q", a->initial_q, "Initial joint angles [rad], one per joint")
      ->delimiter(',');
  sub->add_option("--payload-change", a->payload_change,
                  "T_S:MASS_KG: a point-mass payload from time T_S (replaces the model's)");
  sub->add_option("--telemetry", a->telemetry, "Telemetry CSV (one row per cycle per joint)");
  sub->add_option("--summary", a->summary, "Summary JSON");
  sub->add_option("--candump", a->candump, "Every bus frame in candump log format");
  sub->add_option("--cycle-deadline-ms", a->cycle_deadline_ms,
                  "Lockstep: wall-clock wait for a cycle's commands [ms]")
      ->capture_default_str();
  sub->add_option("--start-timeout-s", a->start_timeout_s,
                  "Wall-clock wait for every controller's boot-up/heartbeat [s]")
      ->capture_default_str();
  sub->add_option("--bitrate", a->bitrate_bps, "Bit rate for the computed bus load [bit/s]")
      ->capture_default_str();
  sub->add_option("--hold-stale-cycles", a->hold_stale_cycles,
                  "Cycles a drive holds its last setpoint without a new command, then 0 V")
      ->capture_default_str();
  sub->add_option("--rpdo-timeout-cycles", a->rpdo_timeout_cycles,
                  "Stale cycles in Operation enabled before the drive faults (EMCY 0x8250)")
      ->capture_default_str();
  sub->add_option("--inject-fault", a->faults,
                  "A fault of a drive or the plant at a cycle (repeatable): "
                  "frozen_encoder:joint=J,cycle=C,cycles=N | jump_encoder:joint=J,cycle=C,rad=X | "
                  "stall:joint=J,cycle=C | drive_fault:joint=J,cycle=C,code=E | "
                  "drive_reset:joint=J,cycle=C");
  sub->add_option("--inject-frame", a->frames,
                  "A frame another node sends, put on the bus at a SYNC cycle (repeatable): "
                  "CYCLE:ID#DATA in hex, e.g. 800:000#8100 (NMT reset of every node)");
  return [a]() { return run(*a); };
}

}  // namespace dservo::sim::cli
