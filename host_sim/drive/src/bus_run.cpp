// `dservo-sim run`, the wiring: set-up (bus, files, the summary's fixed fields), the start
// phase, one scheduler, the end of the run (the drives leave the bus, the last frames are
// recorded) and the summary. The cycle logic is SimCore's, the timing the schedulers', the
// files the Recorder's.
#include "dservo/sim/bus_run.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>

#include "dservo/hal/bus_factory.h"
#include "dservo/sim/sim_core.hpp"
#include "recorder.hpp"
#include "schedulers.hpp"
#include "sim_port.hpp"

namespace dservo::sim {
namespace {

namespace dp = dservo::protocol;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int) {
  g_stop = 1;
}

// How long the simulator keeps reading after its last frame (SimPort::linger).
constexpr std::int64_t kLinger_ns = 100'000'000;

SimCoreConfig core_config(const RunConfig& c) {
  SimCoreConfig s;
  s.model = c.model;
  s.joints = c.joints;
  s.period_s = c.period_s;
  s.initial_q_rad = c.initial_q_rad;
  s.payload_change = c.payload_change;
  s.hold_stale_cycles = c.hold_stale_cycles;
  s.rpdo_timeout_cycles = c.rpdo_timeout_cycles;
  s.hold_back = c.mode == RunMode::kLockstep;
  s.faults = c.faults;
  s.injected_frames = c.injected_frames;
  return s;
}

RecorderConfig recorder_config(const RunConfig& c) {
  RecorderConfig r;
  r.telemetry_path = c.telemetry_path;
  r.candump_path = c.candump_path;
  r.iface = candump_iface(c.bus_spec);
  r.virtual_time = c.mode == RunMode::kLockstep;
  r.period_us = static_cast<std::uint32_t>(std::llround(c.period_s * 1e6));
  return r;
}

// The bus, once the files are known to be writable (the summary is written at the end; it is
// checked here so that a bad path fails before anything runs).
// `own_echo`: the bus returns the simulator's own frames.
std::unique_ptr<hal::CanBus> open_run_bus(const RunConfig& c, bool log_frames, bool& own_echo) {
  if (!c.summary_path.empty()) open_out(c.summary_path, "--summary");
  // Own-frame delivery gives the candump log the bus order of every frame.
  std::string spec = c.bus_spec;
  hal::BusSpec parsed;
  std::string err;
  const bool parsed_ok = hal::parse_bus_spec(spec, parsed, err);
  own_echo = parsed_ok && parsed.options.receive_own;
  if (log_frames && parsed_ok && !parsed.options.receive_own) {
    spec += spec.find('?') == std::string::npos ? "?own=1" : "&own=1";
    own_echo = true;
  }
  hal::OpenResult r = hal::open_bus(spec);
  if (!r) throw RunError(fmt::format("--bus {}: {}", c.bus_spec, r.error));
  return std::move(r.bus);
}

class BusRun {
 public:
  explicit BusRun(const RunConfig& c)
      : cfg_(c),
        core_(core_config(c)),
        recorder_(recorder_config(c), clock_),
        bus_(open_run_bus(c, recorder_.logs_frames(), own_echo_)),
        port_(*bus_, recorder_, core_, own_echo_) {
    summary_ = begin_summary(core_, cfg_.mode == RunMode::kLockstep ? "lockstep" : "realtime", cfg_.bus_spec,
                             cfg_.model.name, cfg_.period_s, cfg_.bitrate_bps);
    cycles_ = static_cast<std::uint64_t>(std::llround(cfg_.duration_s / cfg_.period_s));
  }

  const RunSummary& summary() const { return summary_; }

  int run() {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    struct sigaction old_int {
    }, old_term{};
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    g_stop = 0;

    Schedule s{core_, port_, recorder_, clock_, summary_, g_stop, cycles_, cfg_.period_s};
    const auto t0 = std::chrono::steady_clock::now();
    wait_for_controllers(s, cfg_.start_timeout_s, cfg_.bus_spec);
    const auto t1 = std::chrono::steady_clock::now();
    if (cfg_.mode == RunMode::kLockstep) {
      run_lockstep(s, cfg_.cycle_deadline_ms);
    } else {
      run_realtime(s);
    }
    port_.send(core_.shut_down());
    const auto t2 = std::chrono::steady_clock::now();
    port_.linger(clock_, kLinger_ns);
    write_summary(std::chrono::duration<double>(t1 - t0).count(),
                  std::chrono::duration<double>(t2 - t1).count());
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
    if (port_.lost()) {
      std::fprintf(stderr, "dservo-sim run: --bus %s: the bus went away after %llu cycles\n",
                   cfg_.bus_spec.c_str(), static_cast<unsigned long long>(core_.cycle()));
      return 1;
    }
    return 0;
  }

 private:
  void write_summary(double start_wait_s, double wall_time_s) {
    summary_.start_wait_s = start_wait_s;
    summary_.wall_time_s = wall_time_s;
    summary_.cycles = core_.cycle();
    summary_.interrupted = g_stop != 0;
    for (std::size_t k = 0; k < core_.drive_count(); ++k) {
      summary_.joints[k].drive = core_.drive(k).counters();
      summary_.joints[k].final_state = static_cast<int>(core_.drive(k).state());
    }
    const BusTraffic& t = recorder_.traffic();
    summary_.bus_frames = t.bus_frames;
    summary_.cycle_frames = t.cycle_frames;
    summary_.cycle_bits = t.cycle_bits;
    summary_.max_cycle_bits = t.max_cycle_bits;
    summary_.max_cycle_frames = t.max_cycle_frames;
    summary_.send_failures = port_.send_failures();
    recorder_.flush();
    const std::string json = summary_json(summary_);
    if (!cfg_.summary_path.empty()) {
      File f = open_out(cfg_.summary_path, "--summary");
      std::fputs(json.c_str(), f.get());
    }
    const std::uint64_t cycles = core_.cycle();
    std::fprintf(stderr,
                 "dservo-sim run: %s, %llu cycles (%.3f s simulated) in %.3f s wall, %llu bus "
                 "frames%s\n",
                 summary_.mode.c_str(), static_cast<unsigned long long>(cycles),
                 static_cast<double>(cycles) * cfg_.period_s, summary_.wall_time_s,
                 static_cast<unsigned long long>(summary_.bus_frames),
                 summary_.interrupted ? " (stopped by signal)" : "");
    char line[256];
    if (buslink::describe(port_.rejected(), line, sizeof line) > 0) {
      std::fprintf(stderr, "dservo-sim run: %s\n", line);
    }
  }

  RunConfig cfg_;
  hal::PosixClock clock_;
  SimCore core_;
  Recorder recorder_;
  bool own_echo_ = false;  // set by open_run_bus (bus_'s initialiser)
  std::unique_ptr<hal::CanBus> bus_;
  SimPort port_;
  RunSummary summary_;
  std::uint64_t cycles_ = 0;
};

}  // namespace

int run_on_bus(const RunConfig& config, RunSummary* summary) {
  BusRun run(config);
  const int rc = run.run();
  if (summary != nullptr) *summary = run.summary();
  return rc;
}

}  // namespace dservo::sim
