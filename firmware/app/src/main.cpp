// dservo-fw: one joint's firmware process. The command line, the configuration, the real-time
// set-up, the bus with this joint's acceptance filters, the signals, and one run of the joint
// (firmware/joint) in the lockstep or the real-time loop (include/dservo/app/*_runner.hpp),
// with its telemetry and summary. See firmware/app/README.md.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <string>

#include "cli.hpp"
#include "config.hpp"
#include "dservo/app/alloc_count.hpp"
#include "dservo/app/joint_port.hpp"
#include "dservo/app/sync_runner.hpp"
#include "dservo/app/summary.hpp"
#include "dservo/app/telemetry_writer.hpp"
#include "dservo/buslink/filters.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/clock.h"
#include "dservo/hal/realtime.h"
#include "dservo/joint/joint.hpp"

namespace {

using namespace dservo;

std::atomic<bool> g_stop{false};
std::atomic<bool> g_fault_reset{false};
extern "C" void on_stop(int) {
  g_stop.store(true);
}
extern "C" void on_usr1(int) {
  g_fault_reset.store(true);
}

int usage(const std::string& why) {
  std::fprintf(stderr, "dservo-fw: %s\n%s", why.c_str(), app::usage_text());
  return 2;
}

// One joint's run over the scalar set of its control law (config key `scalar`).
template <class S>
class FwRun {
 public:
  FwRun(const app::Options& o, const app::AppConfig& c, hal::CanBus& bus, hal::CanBus* system_bus)
      : opt_(o), cfg_(c), port_(joint_, bus, &telemetry_) {
    port_.set_system_bus(system_bus);
  }

  int run() {
    if (!joint_.init(cfg_.joint).ok()) return 2;
    if (!opt_.telemetry.empty() && !telemetry_.open(opt_.telemetry)) {
      std::fprintf(stderr, "dservo-fw: cannot write %s\n", opt_.telemetry.c_str());
      return 2;
    }
    app::RunControl ctl{&g_stop, &g_fault_reset, opt_.max_cycles};
    allocations_.start();  // from here on, nothing may allocate
    port_.start();
    // One loop for both modes, on the SYNC (sync_runner.hpp); they differ in the bound on
    // the wait for the drive's feedback and in what is measured.
    app::SyncRunnerConfig lc;
    lc.sync_overflow = static_cast<uint32_t>(cfg_.sync_overflow);
    lc.feedback_wait_ms =
        opt_.lockstep ? cfg_.lockstep_feedback_wait_ms : cfg_.realtime_feedback_wait_us / 1000.0;
    lc.measure_latency = !opt_.lockstep;
    app::SyncRunner<S> loop(port_, clock_, lc);
    end_ = loop.run(ctl);
    latency_ = loop.sync_to_command();
    sync_cycles_ = loop.sync_cycles();
    // Orderly stop: disable the drive (controlword 0, zero command), then report.
    final_reaction_ = joint_.reaction();
    port_.shut_down();
    allocations_.stop();
    telemetry_.close();
    return 0;
  }

  void write_summary(const std::string& path) const {
    const joint::Joint<S>& j = joint_;
    app::FwEnd end;
    end.final_fault = j.fault();
    end.final_phase = j.phase();
    end.final_reaction = final_reaction_;
    end.stops = &j.stops();
    end.peaks = j.supervision_peaks();
    end.peaks.feedback_window_bad = j.feedback_window_peak();
    end.run_end = app::to_string(end_);
    if (cfg_.joint.commanded) end.command = &j.command_port();
    end.sync_cycles = sync_cycles_;
    app::write_summary(app::make_summary(cfg_.joint, opt_.lockstep, j.counters(), end,
                                         port_.stats(), latency_, allocations_.count()),
                       path);
    char line[256];
    if (buslink::describe(port_.rejected(), line, sizeof line) > 0) {
      std::fprintf(stderr, "dservo-fw: %s\n", line);
    }
  }

  // A loss (SYNC, bus) ends the process with status 5, the fault named on stderr.
  int exit_status() const {
    if (!app::is_loss(end_)) return 0;
    const joint::JointConfig& c = cfg_.joint;
    const bool sync = end_ == app::RunEnd::kSyncLost;
    std::fprintf(stderr,
                 "dservo-fw: joint %u: fault %s in cycle %u: %s; torque off (controlword "
                 "0x0000) sent, %s; exit status 5\n",
                 static_cast<unsigned>(c.joint), sync ? "sync_lost" : "bus_lost",
                 joint_.counters().fault_first_cycle[static_cast<std::size_t>(
                     sync ? joint::FaultKind::kSyncLost : joint::FaultKind::kBusLost)],
                 sync ? "no SYNC for supervision.sync_lost_periods periods of the wall clock "
                        "(the SYNC producer is gone)"
                      : "the CAN bus reported itself disconnected",
                 sync ? "the drive disables on its own RPDO timeout too"
                      : "which a lost bus may not carry: the drive disables on its RPDO timeout");
    return 5;
  }

 private:
  const app::Options& opt_;
  const app::AppConfig& cfg_;
  hal::PosixClock clock_;
  joint::Joint<S> joint_;
  app::TelemetryWriter telemetry_;
  app::JointPort<S> port_;
  hal::LatencyStats latency_{};  // realtime: SYNC to command (sync_runner.hpp)
  uint64_t sync_cycles_ = 0;     // SYNC periods the loop saw (SyncRunner::sync_cycles)
  alloc_count::Window allocations_;
  app::RunEnd end_ = app::RunEnd::kStopped;
  joint::ReactionState final_reaction_ = joint::ReactionState::kNone;
};

template <class S>
int run_joint(const app::Options& o, const app::AppConfig& cfg, hal::CanBus& bus, hal::CanBus* system_bus) {
  static FwRun<S> run(o, cfg, bus, system_bus);  // static: its buffers are not on the stack
  const int rc = run.run();
  if (rc != 0) return rc;
  run.write_summary(o.summary);
  return run.exit_status();
}

}  // namespace

int main(int argc, char** argv) {
  app::Options o;
  const app::ParseResult pr = app::parse_args(argc, argv, o);
  if (pr.kind == app::ParseResult::Kind::kHelp) {
    std::fputs(app::usage_text(), stdout);
    return 0;
  }
  if (pr.kind == app::ParseResult::Kind::kError) return usage(pr.error);

  app::AppConfig cfg;
  const app::ConfigResult cr = app::load_config(o.config, cfg);
  if (!cr.ok) {
    std::fprintf(stderr, "dservo-fw: %s\n", cr.error.c_str());
    return 2;
  }

  if (o.rt_priority > 0 || o.lock_memory || !o.cpus.empty()) {
    hal::RtConfig rt;
    rt.fifo_priority = o.rt_priority;
    rt.lock_memory = o.lock_memory;
    rt.prefault_stack_bytes = o.lock_memory ? 256 * 1024 : 0;
    std::string err;
    if (!o.cpus.empty() && !hal::parse_cpu_list(o.cpus, rt, err)) return usage(err);
    const hal::RtReport rep = hal::setup_realtime(rt);
    std::fprintf(stderr, "dservo-fw: real-time set-up:\n%s", rep.summary().c_str());
    if (!rep.all_ok()) {
      if (o.require_rt) {
        std::fprintf(stderr, "dservo-fw: --require-rt: refusing to run without it\n");
        return 3;
      }
      std::fprintf(stderr, "dservo-fw: continuing without what was refused\n");
    }
  }

  // A second bus for the supervisor: only for a commanded joint.
  if (!o.system_bus.empty() && !cfg.joint.commanded) {
    return usage("--system-bus: " + o.config + " has no `command` section (only a commanded joint has a supervisor)");
  }
  // With its own bus the supervisor hears the controller's EMCY and heartbeat there too.
  cfg.joint.command.events_on_system_bus = !o.system_bus.empty();
  hal::OpenResult bus = hal::open_bus(o.bus);
  if (!bus) {
    std::fprintf(stderr, "dservo-fw: %s\n", bus.error.c_str());
    return 4;
  }
  hal::OpenResult system_bus;
  if (!o.system_bus.empty()) {
    system_bus = hal::open_bus(o.system_bus);
    if (!system_bus) {
      std::fprintf(stderr, "dservo-fw: --system-bus: %s\n", system_bus.error.c_str());
      return 4;
    }
    hal::CanFilterTable sf;
    buslink::filter_table(buslink::system_bus_controller_listens_to(cfg.joint.controller_node_id), sf);
    system_bus.bus->set_filters(sf);
  }
  // Only this joint's frames (buslink::controller_listens_to), and on one bus its supervisor's.
  hal::CanFilterTable filters;
  buslink::filter_table(cfg.joint.commanded && o.system_bus.empty()
                            ? buslink::commanded_controller_listens_to(cfg.joint.drive_node_id,
                                                                       cfg.joint.controller_node_id)
                            : buslink::controller_listens_to(cfg.joint.drive_node_id),
                        filters);
  bus.bus->set_filters(filters);

  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  sa.sa_handler = on_usr1;
  sigaction(SIGUSR1, &sa, nullptr);

  hal::CanBus* sb = system_bus.bus.get();
  if (cfg.scalar == "fixed") return run_joint<control::FixedScalars>(o, cfg, *bus.bus, sb);
  if (cfg.scalar == "float") return run_joint<control::FloatScalars<float>>(o, cfg, *bus.bus, sb);
  return run_joint<control::FloatScalars<double>>(o, cfg, *bus.bus, sb);
}
