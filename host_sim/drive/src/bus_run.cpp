#include "dservo/sim/bus_run.hpp"

#include <fmt/format.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>

#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/protocol/bus_load.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/sim/drive_node.hpp"
#include "dservo/sim/plant.hpp"
#include "dservo/sim/run_outputs.hpp"

namespace dservo::sim {
namespace {

namespace dp = dservo::protocol;
namespace hal = dservo::hal;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int) {
  g_stop = 1;
}

// Frames from a controller that arrive after its RPDO1 of the cycle are kept for the next
// cycle (see README: a joint's cycle ends with its RPDO1), so that the cycle in which a drive
// sees them does not depend on how the joints' frames interleave.
constexpr std::size_t kDeferCapacity = 32;
// Wall-clock heartbeat of the drives while waiting for the controllers (before cycle 0).
constexpr std::int64_t kStartHeartbeat_ns = 100'000'000;
// How long the simulator keeps reading after its last frame (see linger()).
constexpr std::int64_t kLinger_ns = 100'000'000;
// Longest single blocking receive, so that a signal is noticed promptly.
constexpr std::int64_t kMaxReceiveWait_ns = 20'000'000;

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f != nullptr) std::fclose(f);
  }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

File open_out(const std::string& path, const char* flag) {
  if (path.empty()) return nullptr;
  File f(std::fopen(path.c_str(), "w"));
  if (!f) {
    throw RunError(fmt::format("{} {}: cannot write: {}", flag, path, std::strerror(errno)));
  }
  std::setvbuf(f.get(), nullptr, _IOFBF, 1 << 16);
  return f;
}

class BusRun {
 public:
  explicit BusRun(const RunConfig& c) : cfg_(c), plant_(c.model) {
    const int n = plant_.dof();
    std::uint32_t driven_mask = 0;
    for (int j : cfg_.joints) driven_mask |= 1u << static_cast<unsigned>(j - 1);
    const std::uint32_t all = (1u << static_cast<unsigned>(n)) - 1u;
    plant_.set_locked_joints(all & ~driven_mask);
    for (int i = 0; i < n; ++i) {
      if (((driven_mask >> i) & 1u) == 0u) summary_.held_joints.push_back(i + 1);
    }
    if (cfg_.payload_change) {
      plant_.schedule_payload_change(cfg_.payload_change->time_s, cfg_.payload_change->payload);
    }
    JointVector q0 = cfg_.initial_q_rad ? *cfg_.initial_q_rad : JointVector::Zero(n);
    plant_.reset(q0, JointVector::Zero(n));
    v_c_V_ = JointVector::Zero(n);

    period_us_ = static_cast<std::uint32_t>(std::llround(cfg_.period_s * 1e6));
    for (int j : cfg_.joints) {
      const Drive& d = cfg_.model.joints[static_cast<std::size_t>(j - 1)].drive;
      DriveNodeConfig dc;
      dc.joint = static_cast<std::uint8_t>(j);
      dc.period_us = period_us_;
      dc.motor = {d.encoder_cpr, d.R_a_ohm, d.k_t_Nm_A, d.k_v_V_s_rad, d.G_v};
      dc.hold_stale_cycles = cfg_.hold_stale_cycles;
      dc.rpdo_timeout_cycles = cfg_.rpdo_timeout_cycles;
      drives_.emplace_back(dc);
      JointSummary js;
      js.joint = j;
      summary_.joints.push_back(js);
    }
    drive_of_joint_.fill(-1);
    for (std::size_t k = 0; k < cfg_.joints.size(); ++k) {
      drive_of_joint_[static_cast<std::size_t>(cfg_.joints[k])] = static_cast<int>(k);
    }
    const std::size_t nd = drives_.size();
    rpdo_seen_.assign(nd, false);
    defer_.assign(nd, {});
    defer_count_.assign(nd, 0);
    boot_seen_.assign(nd, false);

    telemetry_ = open_out(cfg_.telemetry_path, "--telemetry");
    candump_ = open_out(cfg_.candump_path, "--candump");
    if (!cfg_.summary_path.empty()) open_out(cfg_.summary_path, "--summary");  // writable?
    if (telemetry_) std::fputs(kTelemetryHeader, telemetry_.get());
    iface_ = candump_iface(cfg_.bus_spec);

    // Own-frame delivery gives the candump log the bus order of every frame.
    std::string spec = cfg_.bus_spec;
    if (candump_) {
      hal::BusSpec parsed;
      std::string err;
      if (hal::parse_bus_spec(spec, parsed, err) && !parsed.options.receive_own) {
        spec += spec.find('?') == std::string::npos ? "?own=1" : "&own=1";
      }
    }
    hal::OpenResult r = hal::open_bus(spec);
    if (!r) throw RunError(fmt::format("--bus {}: {}", cfg_.bus_spec, r.error));
    bus_ = std::move(r.bus);

    summary_.mode = cfg_.mode == RunMode::kLockstep ? "lockstep" : "realtime";
    summary_.bus = cfg_.bus_spec;
    summary_.model = cfg_.model.name;
    summary_.period_s = cfg_.period_s;
    summary_.bitrate_bps = cfg_.bitrate_bps;
    dp::bus::CycleTraffic traffic;
    traffic.joints = static_cast<std::uint8_t>(nd);
    dp::bus::BusConfig bc;
    bc.nominal_bps = cfg_.bitrate_bps;
    const auto load =
        dp::bus::cycle_load(traffic, bc, static_cast<std::uint32_t>(period_us_ * 1000u));
    summary_.steady_load_percent = static_cast<double>(load.load_permyriad) / 100.0;
    cycles_ = static_cast<std::uint64_t>(std::llround(cfg_.duration_s / cfg_.period_s));
  }

  int run() {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    struct sigaction old_int {
    }, old_term{};
    sigaction(SIGINT, &sa, &old_int);
    sigaction(SIGTERM, &sa, &old_term);
    g_stop = 0;

    const auto t0 = std::chrono::steady_clock::now();
    start_phase();
    const auto t1 = std::chrono::steady_clock::now();
    if (cfg_.mode == RunMode::kLockstep) {
      lockstep();
    } else {
      realtime();
    }
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      drives_[k].shut_down();
      flush(k);
    }
    const auto t2 = std::chrono::steady_clock::now();
    linger();
    summary_.start_wait_s = std::chrono::duration<double>(t1 - t0).count();
    summary_.wall_time_s = std::chrono::duration<double>(t2 - t1).count();
    summary_.cycles = cycle_;
    summary_.interrupted = g_stop != 0;
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      summary_.joints[k].drive = drives_[k].counters();
      summary_.joints[k].final_state = static_cast<int>(drives_[k].state());
    }
    if (telemetry_) std::fflush(telemetry_.get());
    if (candump_) std::fflush(candump_.get());
    const std::string json = summary_json(summary_);
    if (!cfg_.summary_path.empty()) {
      File f = open_out(cfg_.summary_path, "--summary");
      std::fputs(json.c_str(), f.get());
    }
    std::fprintf(stderr,
                 "dservo-sim run: %s, %llu cycles (%.3f s simulated) in %.3f s wall, %llu bus "
                 "frames%s\n",
                 summary_.mode.c_str(), static_cast<unsigned long long>(cycle_),
                 static_cast<double>(cycle_) * cfg_.period_s, summary_.wall_time_s,
                 static_cast<unsigned long long>(summary_.bus_frames),
                 summary_.interrupted ? " (stopped by signal)" : "");
    sigaction(SIGINT, &old_int, nullptr);
    sigaction(SIGTERM, &old_term, nullptr);
    if (bus_lost_) {
      std::fprintf(stderr, "dservo-sim run: --bus %s: the bus went away after %llu cycles\n",
                   cfg_.bus_spec.c_str(), static_cast<unsigned long long>(cycle_));
      return 1;
    }
    return 0;
  }

 private:
  // --- frame accounting and logging -----------------------------------------------------------
  void count_frame(std::uint8_t len) {
    ++summary_.bus_frames;
    if (in_cycles_) {
      ++cycle_frames_now_;
      cycle_bits_now_ += dp::bus::classic_frame_bits(len);
    }
  }
  void close_cycle_accounting() {
    summary_.cycle_frames += cycle_frames_now_;
    summary_.cycle_bits += cycle_bits_now_;
    if (cycle_bits_now_ > summary_.max_cycle_bits) summary_.max_cycle_bits = cycle_bits_now_;
    if (cycle_frames_now_ > summary_.max_cycle_frames)
      summary_.max_cycle_frames = cycle_frames_now_;
    cycle_frames_now_ = 0;
    cycle_bits_now_ = 0;
  }
  std::uint64_t log_time_us() {
    if (cfg_.mode == RunMode::kLockstep) {
      return static_cast<std::uint64_t>(cycle_) * period_us_;  // virtual: cycle x period
    }
    // Real time: when the simulator took the frame, from the drives' boot-up on.
    const std::int64_t d = hal::elapsed_ns(clock_.now_ns(), log_origin_ns_);
    return d > 0 ? static_cast<std::uint64_t>(d) / 1000u : 0u;
  }
  // The candump time of a frame: for the simulator's own frames (returned by own-frame
  // delivery in the order they were sent) the time they were sent, so that an answer sent in
  // cycle k carries cycle k even if its copy is read in cycle k + 1.
  void log_frame(const hal::CanFrame& h, bool own) {
    if (!candump_) return;
    std::uint64_t t_us = log_time_us();
    if (own && sent_head_ != sent_tail_) t_us = sent_time_us_[sent_tail_++ % sent_time_us_.size()];
    char line[256];
    const std::size_t n =
        format_candump_line(t_us, iface_.c_str(), h.id, (h.flags & hal::kCanFlagIde) != 0,
                            h.data.data(), h.len, line, sizeof line);
    if (n > 0) std::fwrite(line, 1, n, candump_.get());
  }

  void send(const dp::Frame& f) {
    hal::CanFrame h;
    if (!buslink::to_hal(f, h) || bus_->send(h, hal::Timeout::from_ms(100)) != hal::Status::ok) {
      ++summary_.send_failures;
      return;
    }
    count_frame(f.len);
    // With own-frame delivery the copy comes back and is logged in bus order then, with the
    // time noted here (a ring: the bus returns own frames long before 256 more are sent).
    if (candump_) sent_time_us_[sent_head_++ % sent_time_us_.size()] = log_time_us();
  }
  void flush(std::size_t k) {
    DriveNode& d = drives_[k];
    for (std::size_t i = 0; i < d.output_count(); ++i) send(d.outputs()[i]);
    d.clear_outputs();
  }

  // A frame the simulator itself produced (seen again through own-frame delivery).
  bool is_own(std::uint32_t id) const {
    if (id == dp::kSyncCobId) return true;
    dp::CobIdParts p;
    if (!dp::split_cob_id(id, p)) return false;
    if (p.node_id > dp::kMaxJoints || drive_of_joint_[p.node_id] < 0) return false;
    return p.function == dp::FunctionCode::kEmcy || p.function == dp::FunctionCode::kTpdo1 ||
           p.function == dp::FunctionCode::kTpdo2 || p.function == dp::FunctionCode::kSdoTx ||
           p.function == dp::FunctionCode::kHeartbeat;
  }

  // The driven joint a controller-to-drive frame belongs to, or -1. NMT broadcasts: -2.
  int route(const dp::Frame& f) const {
    if (f.id == dp::kNmtCobId) {
      if (f.len == 2 && f.data[1] == 0) return -2;
      if (f.len == 2 && f.data[1] >= 1 && f.data[1] <= dp::kMaxJoints) {
        return drive_of_joint_[f.data[1]];
      }
      return -1;
    }
    dp::CobIdParts p;
    if (!dp::split_cob_id(f.id, p)) return -1;
    if ((p.function == dp::FunctionCode::kRpdo1 || p.function == dp::FunctionCode::kSdoRx) &&
        p.node_id <= dp::kMaxJoints) {
      return drive_of_joint_[p.node_id];
    }
    if (p.function == dp::FunctionCode::kHeartbeat && p.node_id > dp::kControllerNodeIdBase &&
        p.node_id <= dp::kControllerNodeIdBase + dp::kMaxJoints) {
      return drive_of_joint_[p.node_id - dp::kControllerNodeIdBase];
    }
    return -1;
  }

  void deliver(std::size_t k, const dp::Frame& f) {
    if (drives_[k].on_frame(f, cycle32())) rpdo_seen_[k] = true;
    flush(k);  // SDO answers go out at once
  }

  // Lockstep: once drive k holds this cycle's RPDO1, its later frames wait for the next cycle.
  void deliver_or_defer(std::size_t k, const dp::Frame& f) {
    if (cfg_.mode == RunMode::kLockstep && in_cycles_ && rpdo_seen_[k]) {
      if (defer_count_[k] < kDeferCapacity) {
        defer_[k][defer_count_[k]++] = f;
      } else {
        ++defer_overflow_;
      }
      return;
    }
    deliver(k, f);
  }

  // Receives one frame (up to `wait_ns`) and hands it on. Returns false on timeout.
  bool receive_one(std::int64_t wait_ns) {
    hal::CanFrame h;
    const hal::Status st = bus_->receive(h, hal::Timeout::from_ns(wait_ns));
    if (st == hal::Status::timeout) return false;
    if (st != hal::Status::ok) {
      if (st == hal::Status::disconnected) bus_lost_ = true;
      return false;
    }
    const bool own = is_own(h.id);
    log_frame(h, own);
    if (own) return true;  // counted when sent
    count_frame(h.len);
    dp::Frame f;
    if (!bridge_.to_protocol(h, f)) return true;  // counted, never acted on
    const int k = route(f);
    if (k == -2) {
      for (std::size_t i = 0; i < drives_.size(); ++i) deliver_or_defer(i, f);
    } else if (k >= 0) {
      if (!in_cycles_) note_controller_alive(static_cast<std::size_t>(k), f);
      deliver_or_defer(static_cast<std::size_t>(k), f);
    }
    return true;
  }

  void note_controller_alive(std::size_t k, const dp::Frame& f) {
    dp::nmt::Heartbeat hb;
    if (dp::nmt::decode_heartbeat(f, hb)) boot_seen_[k] = true;
  }

  std::uint32_t cycle32() const { return static_cast<std::uint32_t>(cycle_); }

  // After the last frames: keep reading for a moment, so that the final heartbeats are on the
  // bus before this endpoint closes (a broker may drop what a closed socket still held) and
  // the controllers' last frames reach the candump log. Frames are logged, not acted on.
  void linger() {
    const hal::TimeNs t0 = clock_.now_ns();
    while (!bus_lost_ && hal::elapsed_ns(clock_.now_ns(), t0) < kLinger_ns) {
      hal::CanFrame h;
      if (bus_->receive(h, hal::Timeout::from_ns(5'000'000)) != hal::Status::ok) continue;
      const bool own = is_own(h.id);
      log_frame(h, own);
      if (!own) count_frame(h.len);
    }
  }

  // --- phases ---------------------------------------------------------------------------------
  void start_phase() {
    log_origin_ns_ = clock_.now_ns();
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      drives_[k].boot();
      flush(k);
    }
    const hal::TimeNs t0 = clock_.now_ns();
    hal::TimeNs next_hb = hal::add_ns(t0, kStartHeartbeat_ns);
    const auto timeout_ns = static_cast<std::int64_t>(cfg_.start_timeout_s * 1e9);
    for (;;) {
      bool all = true;
      for (bool b : boot_seen_) all = all && b;
      if (all || g_stop != 0) break;
      if (bus_lost_) throw RunError(fmt::format("--bus {}: the bus went away", cfg_.bus_spec));
      const hal::TimeNs now = clock_.now_ns();
      if (hal::elapsed_ns(now, t0) > timeout_ns) {
        std::string missing;
        for (std::size_t k = 0; k < drives_.size(); ++k) {
          if (!boot_seen_[k]) {
            missing += fmt::format(
                "{}{} (0x{:03X})", missing.empty() ? "" : ", ", cfg_.joints[k],
                0x700 + dp::controller_node_id(static_cast<std::uint8_t>(cfg_.joints[k])));
          }
        }
        throw RunError(fmt::format(
            "--start-timeout-s {}: no boot-up or heartbeat from the controller of joint {} on {}",
            cfg_.start_timeout_s, missing, cfg_.bus_spec));
      }
      if (hal::time_reached(now, next_hb)) {
        // The drives keep announcing themselves, so a controller started after the simulator
        // still finds them (the boot-up went out before it listened).
        for (DriveNode& d : drives_) {
          dp::Frame f;
          if (dp::nmt::encode_heartbeat(d.node_id(), d.nmt_state(), f)) send(f);
        }
        next_hb = hal::add_ns(next_hb, kStartHeartbeat_ns);
      }
      receive_one(10'000'000);
    }
    // The last word before cycle 0: every drive announces itself once more, so that every
    // controller's first cycle starts from the same knowledge of its drive whether or not it
    // heard the boot-up (a lockstep run must not depend on which process started first).
    for (DriveNode& d : drives_) {
      dp::Frame f;
      if (dp::nmt::encode_heartbeat(d.node_id(), d.nmt_state(), f)) send(f);
    }
  }

  void begin_cycle() {
    // Every drive's frames of this cycle are made at once (sensors at t_k) and go out in the
    // order of rule 1 of firmware/buslink/include/dservo/buslink/lockstep.hpp.
    const Measurement& m = plant_.measure();
    std::array<buslink::DriveBurst, dp::kMaxJoints> bursts{};
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      const auto i = static_cast<Eigen::Index>(cfg_.joints[k] - 1);
      DriveSensors sensors{m.encoder_counts[i], m.motor_velocity_rad_s[i], m.current_A[i]};
      drives_[k].on_sync(cycle32(), sensors);
      rpdo_seen_[k] = false;
      bursts[k] = {drives_[k].outputs(), drives_[k].output_count()};
    }
    sync_counter_ = dp::sync::next_counter(sync_counter_, dp::sync::kMaxOverflow);
    dp::Frame s;
    dp::sync::encode_sync(dp::sync::Sync{true, sync_counter_}, s);
    std::array<dp::Frame, dp::kMaxJoints * DriveNode::kMaxOutputs + 1> ordered;
    const std::size_t n = buslink::order_cycle_start(bursts.data(), drives_.size(), &s,
                                                     ordered.data(), ordered.size());
    for (std::size_t i = 0; i < n; ++i) send(ordered[i]);
    for (DriveNode& d : drives_) d.clear_outputs();
  }

  void end_cycle() {
    v_c_V_.setZero();  // held joints: 0 V (their brakes hold them anyway)
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      v_c_V_[cfg_.joints[k] - 1] = drives_[k].end_cycle(cycle32());
      flush(k);
    }
    plant_.set_command_voltages(v_c_V_);
    plant_.advance(cfg_.period_s);
    record_telemetry();
    close_cycle_accounting();
    ++cycle_;
  }

  void record_telemetry() {
    if (!telemetry_) return;
    const TrueState& t = plant_.true_state();
    char buf[512];
    for (std::size_t k = 0; k < drives_.size(); ++k) {
      const auto i = static_cast<Eigen::Index>(cfg_.joints[k] - 1);
      TelemetryRow r;
      r.cycle = cycle32();
      // (k + 1) period from the cycle number: the plant's own clock sums sub-steps and
      // drifts by rounding; the row's time is the exact end of the cycle.
      r.t_s = static_cast<double>(cycle_ + 1) * cfg_.period_s;
      r.joint = cfg_.joints[k];
      r.q_rad = t.q_rad[i];
      r.qd_rad_s = t.qd_rad_s[i];
      r.q_motor_rad = t.q_motor_rad[i];
      r.v_c_V = v_c_V_[i];
      r.v_a_V = t.v_a_V[i];
      r.current_A = t.current_A[i];
      r.d_Nm = t.coupling_d_Nm[i];
      r.drive_state = static_cast<int>(drives_[k].state());
      const std::size_t n = format_telemetry_row(r, buf, sizeof buf);
      std::fwrite(buf, 1, n, telemetry_.get());
    }
  }

  void lockstep() {
    in_cycles_ = true;
    const auto deadline_ns = static_cast<std::int64_t>(cfg_.cycle_deadline_ms * 1e6);
    while (cycle_ < cycles_ && g_stop == 0 && !bus_lost_) {
      begin_cycle();
      // Frames held back from the previous cycle come first, in their order.
      for (std::size_t k = 0; k < drives_.size(); ++k) {
        const std::size_t n = defer_count_[k];
        defer_count_[k] = 0;
        for (std::size_t i = 0; i < n; ++i) deliver_or_defer(k, defer_[k][i]);
      }
      const hal::TimeNs start = clock_.now_ns();
      for (;;) {
        bool all = true;
        for (bool b : rpdo_seen_) all = all && b;
        if (all || g_stop != 0 || bus_lost_) break;
        const std::int64_t left = deadline_ns - hal::elapsed_ns(clock_.now_ns(), start);
        if (left <= 0) break;
        receive_one(left < kMaxReceiveWait_ns ? left : kMaxReceiveWait_ns);
      }
      if (g_stop != 0) break;  // the interrupted cycle is not advanced
      for (std::size_t k = 0; k < drives_.size(); ++k) {
        if (!rpdo_seen_[k]) ++summary_.joints[k].missed_cycles;
      }
      end_cycle();
    }
  }

  void realtime() {
    in_cycles_ = true;
    hal::PeriodicTimer timer(clock_, static_cast<std::int64_t>(period_us_) * 1000);
    timer.start_at(clock_.now_ns());
    bool open_cycle = false;
    for (;;) {
      const hal::TimerTick tick = timer.wait();
      summary_.deadline_misses += tick.missed;
      if (open_cycle) {
        // Close the cycle begun at the previous SYNC with the newest commands.
        for (std::size_t k = 0; k < drives_.size(); ++k) {
          if (!rpdo_seen_[k]) ++summary_.joints[k].late_commands;
        }
        end_cycle();
        open_cycle = false;
      }
      if (cycle_ >= cycles_ || g_stop != 0 || bus_lost_) break;
      begin_cycle();
      open_cycle = true;
      for (;;) {
        const std::int64_t left = hal::elapsed_ns(timer.next_deadline_ns(), clock_.now_ns());
        if (left <= 0 || g_stop != 0 || bus_lost_) break;
        receive_one(left < kMaxReceiveWait_ns ? left : kMaxReceiveWait_ns);
      }
    }
  }

  RunConfig cfg_;
  Plant plant_;
  std::vector<DriveNode> drives_;
  std::array<int, dp::kMaxJoints + 1> drive_of_joint_{};
  std::vector<bool> rpdo_seen_, boot_seen_;
  std::vector<std::array<dp::Frame, kDeferCapacity>> defer_;
  std::vector<std::size_t> defer_count_;
  std::uint64_t defer_overflow_ = 0;
  std::unique_ptr<hal::CanBus> bus_;
  buslink::FrameBridge bridge_;
  hal::PosixClock clock_;
  hal::TimeNs log_origin_ns_ = 0;
  File telemetry_, candump_;
  std::array<std::uint64_t, 256> sent_time_us_{};
  std::uint64_t sent_head_ = 0, sent_tail_ = 0;
  std::string iface_;
  JointVector v_c_V_;
  std::uint32_t period_us_ = 1000;
  std::uint64_t cycles_ = 0;
  std::uint64_t cycle_ = 0;
  std::uint8_t sync_counter_ = 0;
  bool in_cycles_ = false;
  bool bus_lost_ = false;
  std::uint32_t cycle_frames_now_ = 0;
  std::uint64_t cycle_bits_now_ = 0;
  RunSummary summary_;
};

}  // namespace

int run_on_bus(const RunConfig& config) {
  BusRun run(config);
  return run.run();
}

}  // namespace dservo::sim
