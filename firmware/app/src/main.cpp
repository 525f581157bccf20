// dservo-fw: one joint's firmware process. Wires dservo::joint to a CAN bus (hal), a timer
// (realtime) or the SYNC of the bus (lockstep), the real-time set-up, telemetry and a summary.
// See firmware/app/README.md.
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>

#include "config.hpp"
#include "dservo/buslink/filters.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/buslink/sync_clock.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/hal/realtime.h"
#include "dservo/joint/joint.hpp"

namespace dservo::app {
long allocations_since_running();  // alloc_count.cpp
void set_running(bool on);
}  // namespace dservo::app

namespace {

using namespace dservo;
namespace dp = dservo::protocol;

std::atomic<bool> g_stop{false};
std::atomic<bool> g_fault_reset{false};
extern "C" void on_stop(int) {
  g_stop.store(true);
}
extern "C" void on_usr1(int) {
  g_fault_reset.store(true);
}

struct Options {
  std::string config, bus, telemetry, summary;
  bool lockstep = false;
  int rt_priority = 0;
  std::string cpus;
  bool lock_memory = false;
  bool require_rt = false;
  long max_cycles = -1;
};

int usage(const char* why) {
  std::fprintf(stderr,
               "dservo-fw: %s\nusage: dservo-fw --config JOINT.yaml --bus SPEC "
               "[--mode realtime|lockstep] [--telemetry FILE.csv] [--summary FILE.json]\n"
               "                 [--rt-priority N] [--cpu LIST] [--lock-memory] [--require-rt] "
               "[--cycles N]\n  SPEC: socketcan:vcan0 | loopback:NAME | inproc:NAME\n",
               why);
  return 2;
}

// Telemetry rows are formatted into a fixed buffer and written with write(2): no allocation
// on the loop path; %.17g keeps every double exactly (lockstep runs compare byte for byte).
class TelemetryWriter {
 public:
  bool open(const std::string& path) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd_ < 0) return false;
    static const char kHeader[] =
        "cycle,t_s,q_d_rad,q_rad,e_rad,v_c_V,node,phase,drive_state,controlword,fresh,fault\n";
    append(kHeader, sizeof kHeader - 1);
    return true;
  }
  void row(const joint::Telemetry& t) {
    if (fd_ < 0) return;
    char line[320];
    const int n = std::snprintf(
        line, sizeof line, "%u,%.17g,%.17g,%.17g,%.17g,%.17g,%s,%s,%u,%u,%d,%s\n", t.cycle, t.t_s,
        t.q_d_rad, t.q_rad, t.e_rad, t.v_c_V, joint::to_string(t.node), joint::to_string(t.phase),
        static_cast<unsigned>(t.drive_state), t.controlword, t.feedback_fresh ? 1 : 0,
        joint::to_string(t.fault));
    if (n > 0) {
      const auto len = static_cast<std::size_t>(n);
      append(line, len < sizeof line ? len : sizeof line - 1);
    }
  }
  void close() {
    flush();
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }

 private:
  void append(const char* s, std::size_t n) {
    if (used_ + n > sizeof buf_) flush();
    std::memcpy(buf_ + used_, s, n);
    used_ += n;
  }
  void flush() {
    std::size_t off = 0;
    while (fd_ >= 0 && off < used_) {
      const ssize_t w = ::write(fd_, buf_ + off, used_ - off);
      if (w <= 0) break;
      off += static_cast<std::size_t>(w);
    }
    used_ = 0;
  }
  int fd_ = -1;
  std::size_t used_ = 0;
  char buf_[1 << 16];
};

struct Stats {
  uint64_t cycles = 0, running = 0;
  double max_abs_e = 0, sum_e2 = 0, final_e = 0, peak_v = 0;
  uint64_t sync_seen = 0, sync_timeouts = 0, feedback_waits_expired = 0;
  void add(const joint::Telemetry& t) {
    ++cycles;
    peak_v = std::fmax(peak_v, std::fabs(t.v_c_V));
    if (!t.running) return;
    ++running;
    max_abs_e = std::fmax(max_abs_e, std::fabs(t.e_rad));
    sum_e2 += t.e_rad * t.e_rad;
    final_e = t.e_rad;
  }
};

// One joint's application over the scalar set of its control law (config key `scalar`).
template <class S>
class App {
  using J = joint::Joint<S>;

 public:
  App(const Options& o, const app::AppConfig& c, hal::CanBus& bus) : opt_(o), cfg_(c), bus_(bus) {}

  int run() {
    if (!joint_.init(cfg_.joint).ok()) return 2;
    if (!opt_.telemetry.empty() && !tel_.open(opt_.telemetry)) {
      std::fprintf(stderr, "dservo-fw: cannot write %s\n", opt_.telemetry.c_str());
      return 2;
    }
    app::set_running(true);  // from here on, nothing may allocate
    joint_.start(out_);
    send_outputs();
    if (opt_.lockstep) {
      lockstep();
    } else {
      realtime();
    }
    // Orderly stop: disable the drive (controlword 0, zero command), then report.
    joint::StepInputs in;
    in.cycle = cycle_ + 1;
    in.shutdown = true;
    joint_.step(in, out_);
    send_outputs();
    app::set_running(false);
    tel_.close();
    return 0;
  }

  void write_summary(const std::string& path, long allocations) const {
    const joint::Counters c = joint_.counters();
    const auto& f = c.feedback;
    char buf[4096];
    const double rms =
        stats_.running ? std::sqrt(stats_.sum_e2 / static_cast<double>(stats_.running)) : 0.0;
    std::string faults_by_kind;
    for (std::size_t k = 1; k < joint::kFaultKinds; ++k) {
      if (c.faults_by_kind[k] == 0) continue;
      if (!faults_by_kind.empty()) faults_by_kind += ", ";
      faults_by_kind += std::string("\"") + joint::to_string(static_cast<joint::FaultKind>(k)) +
                        "\": " + std::to_string(c.faults_by_kind[k]);
    }
    std::snprintf(
        buf, sizeof buf,
        "{\n  \"joint\": %u,\n  \"controller_node_id\": %u,\n  \"drive_node_id\": %u,\n"
        "  \"mode\": \"%s\",\n  \"cycles\": %llu,\n  \"running_cycles\": %llu,\n"
        "  \"frames_rejected\": {\"total\": %u, \"wrong_crc\": %u, \"wrong_length\": %u, "
        "\"repeated\": %u, \"wrong_sequence\": %u, \"status_frames\": %u},\n"
        "  \"feedback\": {\"ok\": %u, \"ok_some_lost\": %u, \"lost_frames\": %u, \"initial\": %u, "
        "\"no_new_data\": %u},\n"
        "  \"bad_feedback_cycles\": %u,\n  \"deadline_misses\": %u,\n  \"faults\": %u,\n"
        "  \"faults_by_kind\": {%s},\n  \"final_fault\": \"%s\",\n  \"final_phase\": \"%s\",\n"
        "  \"commands_sent\": %u,\n  \"boot_ups\": %u,\n  \"nmt_commands\": %u,\n"
        "  \"drive_emcy\": %u,\n  \"allocations_after_start\": %ld,\n"
        "  \"max_abs_error_rad\": %.17g,\n  \"rms_error_rad\": %.17g,\n"
        "  \"final_error_rad\": %.17g,\n  \"peak_voltage_V\": %.17g,\n"
        "  \"wake_latency_us\": {\"samples\": %llu, \"min\": %.3f, \"mean\": %.3f, "
        "\"p99_upper\": %.3f, \"max\": %.3f}\n}\n",
        cfg_.joint.joint, cfg_.joint.controller_node_id, cfg_.joint.drive_node_id,
        opt_.lockstep ? "lockstep" : "realtime", static_cast<unsigned long long>(stats_.cycles),
        static_cast<unsigned long long>(stats_.running), c.frames_rejected, f.wrong_crc,
        f.wrong_length, f.repeated, f.wrong_sequence,
        c.drive_status.wrong_crc + c.drive_status.wrong_length + c.drive_status.repeated +
            c.drive_status.wrong_sequence,
        f.ok, f.ok_some_lost, f.lost_frames, f.initial, f.no_new_data, c.bad_feedback_cycles,
        c.deadline_misses, c.faults, faults_by_kind.c_str(), joint::to_string(joint_.fault()),
        joint::to_string(joint_.phase()), c.commands_sent, c.boot_ups, c.nmt_commands, c.drive_emcy,
        allocations, stats_.max_abs_e, rms, stats_.final_e, stats_.peak_v,
        static_cast<unsigned long long>(wake_.samples()), static_cast<double>(wake_.min_ns()) / 1e3,
        wake_.mean_ns() / 1e3, static_cast<double>(wake_.quantile_upper_ns(0.99)) / 1e3,
        static_cast<double>(wake_.max_ns()) / 1e3);
    if (path.empty() || path == "-") {
      std::fputs(buf, stdout);
      return;
    }
    FILE* fp = std::fopen(path.c_str(), "w");
    if (!fp) {
      std::fprintf(stderr, "dservo-fw: cannot write %s\n", path.c_str());
      return;
    }
    std::fputs(buf, fp);
    std::fclose(fp);
  }

 private:
  static constexpr std::size_t kBatch = 64;

  void send(const dp::Frame& f) {
    hal::CanFrame h;
    if (!buslink::to_hal(f, h) || bus_.send(h, hal::Timeout::from_ms(10)) != hal::Status::ok) {
      ++send_failures_;
    }
  }
  void send_outputs() {
    for (std::size_t i = 0; i < out_.count; ++i) send(out_.frames[i]);
  }
  void do_step(uint32_t cycle, uint32_t misses) {
    joint::StepInputs in;
    in.cycle = cycle;
    in.frames = batch_;
    in.frame_count = n_;
    in.deadline_misses = misses;
    in.fault_reset = g_fault_reset.exchange(false);
    joint_.step(in, out_);
    send_outputs();
    stats_.add(out_.telemetry);
    tel_.row(out_.telemetry);
    n_ = 0;
    cycle_ = cycle;
  }
  bool cycles_done() const {
    return opt_.max_cycles >= 0 && stats_.cycles >= static_cast<uint64_t>(opt_.max_cycles);
  }

  // Lockstep (rule 2 of firmware/buslink/include/dservo/buslink/lockstep.hpp): cycle k begins
  // with the k-th SYNC period since the first SYNC. Frames that came before the SYNC belong to
  // this cycle; after the SYNC, if feedback is due, the wait for the drive's TPDO1 is bounded;
  // then one step, and the frames go out with RPDO1 last.
  void lockstep() {
    const uint8_t drive = cfg_.joint.drive_node_id;
    buslink::SyncClock sync(static_cast<uint32_t>(cfg_.sync_overflow));
    hal::PosixClock clock;
    hal::TimeNs last_hb = clock.now_ns();
    while (!g_stop.load() && !cycles_done()) {
      hal::CanFrame h;
      const hal::Status s = bus_.receive(h, hal::Timeout::from_ms(100));
      if (s == hal::Status::disconnected) break;
      if (s != hal::Status::ok) {
        ++stats_.sync_timeouts;
        // Before the first SYNC the loop has no time base: announce this node (heartbeat,
        // wall clock) so that a SYNC producer started later learns of it and begins.
        if (!sync.started() && hal::elapsed_ns(clock.now_ns(), last_hb) >= 100'000'000) {
          last_hb = clock.now_ns();
          dp::Frame f;
          if (dp::nmt::encode_heartbeat(cfg_.joint.controller_node_id, joint_.nmt_state(), f)) {
            send(f);
          }
        }
        continue;
      }
      dp::Frame f;
      if (!bridge_.to_protocol(h, f)) continue;  // counted, never acted on
      dp::sync::Sync sy;
      if (!dp::sync::decode_sync(f, sy)) {
        if (n_ < kBatch) batch_[n_++] = f;
        continue;
      }
      ++stats_.sync_seen;
      const buslink::SyncClock::Tick tick = sync.on_sync(sy);
      if (!tick.new_cycle) continue;  // a duplicated SYNC: not a new period
      if (joint_.expects_feedback()) {
        const hal::TimeNs until =
            hal::add_ns(clock.now_ns(), static_cast<int64_t>(cfg_.lockstep_feedback_wait_ms * 1e6));
        bool got = false;
        while (!got && !g_stop.load()) {
          const int64_t left = hal::elapsed_ns(until, clock.now_ns());
          if (left <= 0) break;
          hal::CanFrame g;
          if (bus_.receive(g, hal::Timeout::from_ns(left)) != hal::Status::ok) continue;
          dp::Frame pf;
          if (!bridge_.to_protocol(g, pf)) continue;
          if (n_ < kBatch) batch_[n_++] = pf;
          got = buslink::is_cycle_feedback(pf, drive);
        }
        if (!got) ++stats_.feedback_waits_expired;
      }
      do_step(tick.cycle, 0);
    }
  }

  // Realtime: the own periodic timer on absolute deadlines; each tick takes every frame that
  // arrived since the last one (the newest feedback wins inside the joint) and steps once.
  void realtime() {
    hal::PosixClock clock;
    const auto period_ns = static_cast<int64_t>(cfg_.joint.servo.period_s * 1e9 + 0.5);
    hal::PeriodicTimer timer(clock, period_ns);
    timer.start();
    uint32_t cycle = 0;
    bool first = true;
    while (!g_stop.load() && !cycles_done()) {
      const hal::TimerTick t = timer.wait();
      cycle = first ? 0 : cycle + 1 + static_cast<uint32_t>(t.missed);
      first = false;
      hal::CanFrame h;
      while (n_ < kBatch && bus_.receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
        dp::Frame f;
        if (bridge_.to_protocol(h, f)) batch_[n_++] = f;
      }
      do_step(cycle, static_cast<uint32_t>(t.missed));
    }
    wake_ = timer.latency();  // realtime only: the loop's wake-up latency for the summary
  }

  const Options& opt_;
  const app::AppConfig& cfg_;
  hal::CanBus& bus_;
  buslink::FrameBridge bridge_;
  J joint_;
  joint::StepOutputs out_;
  hal::LatencyStats wake_{};
  dp::Frame batch_[kBatch];
  std::size_t n_ = 0;
  uint32_t cycle_ = 0;
  Stats stats_;
  TelemetryWriter tel_;
  uint64_t send_failures_ = 0;
};

}  // namespace

template <class S>
int run_app(const Options& o, const app::AppConfig& cfg, hal::CanBus& bus) {
  static App<S> app_instance(o, cfg, bus);  // static: its buffers are not on the stack
  const int rc = app_instance.run();
  if (rc != 0) return rc;
  app_instance.write_summary(o.summary, app::allocations_since_running());
  return 0;
}

int main(int argc, char** argv) {
  Options o;
  hal::RtConfig rt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&](std::string& dst) {
      if (i + 1 >= argc) return false;
      dst = argv[++i];
      return true;
    };
    std::string v;
    if (a == "--config") {
      if (!val(o.config)) return usage("--config needs a file");
    } else if (a == "--bus") {
      if (!val(o.bus)) return usage("--bus needs a spec");
    } else if (a == "--telemetry") {
      if (!val(o.telemetry)) return usage("--telemetry needs a file");
    } else if (a == "--summary") {
      if (!val(o.summary)) return usage("--summary needs a file");
    } else if (a == "--mode") {
      if (!val(v) || (v != "realtime" && v != "lockstep")) {
        return usage("--mode: realtime or lockstep");
      }
      o.lockstep = v == "lockstep";
    } else if (a == "--rt-priority") {
      if (!val(v)) return usage("--rt-priority needs 1..99");
      char* end = nullptr;
      const long p = std::strtol(v.c_str(), &end, 10);
      if (*end || p < 1 || p > 99) return usage("--rt-priority: allowed range 1..99");
      o.rt_priority = static_cast<int>(p);
    } else if (a == "--cpu") {
      if (!val(o.cpus)) return usage("--cpu needs a list, e.g. 1 or 0,2-3");
    } else if (a == "--lock-memory") {
      o.lock_memory = true;
    } else if (a == "--require-rt") {
      o.require_rt = true;
    } else if (a == "--cycles") {
      if (!val(v)) return usage("--cycles needs a count");
      o.max_cycles = std::strtol(v.c_str(), nullptr, 10);
    } else {
      return usage(("unknown option " + a).c_str());
    }
  }
  if (o.config.empty()) return usage("--config is required");
  if (o.bus.empty()) return usage("--bus is required");

  app::AppConfig cfg;
  const app::ConfigResult cr = app::load_config(o.config, cfg);
  if (!cr.ok) {
    std::fprintf(stderr, "dservo-fw: %s\n", cr.error.c_str());
    return 2;
  }

  if (o.rt_priority > 0 || o.lock_memory || !o.cpus.empty()) {
    rt.fifo_priority = o.rt_priority;
    rt.lock_memory = o.lock_memory;
    rt.prefault_stack_bytes = o.lock_memory ? 256 * 1024 : 0;
    std::string err;
    if (!o.cpus.empty() && !hal::parse_cpu_list(o.cpus, rt, err)) return usage(err.c_str());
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

  hal::OpenResult bus = hal::open_bus(o.bus);
  if (!bus) {
    std::fprintf(stderr, "dservo-fw: %s\n", bus.error.c_str());
    return 4;
  }
  // Only this joint's frames: NMT, SYNC, and the drive's EMCY, TPDO1, TPDO2, SDO and heartbeat.
  hal::CanFilterTable filters;
  buslink::filter_table(buslink::controller_listens_to(cfg.joint.drive_node_id), filters);
  bus.bus->set_filters(filters);

  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  sa.sa_handler = on_usr1;
  sigaction(SIGUSR1, &sa, nullptr);

  if (cfg.scalar == "fixed") return run_app<control::FixedScalars>(o, cfg, *bus.bus);
  if (cfg.scalar == "float") return run_app<control::FloatScalars<float>>(o, cfg, *bus.bus);
  return run_app<control::FloatScalars<double>>(o, cfg, *bus.bus);
}
