// The in-process lockstep engine (engine_inproc.hpp). The programs' own pieces, run by one
// scheduler:
//   - the simulator: SimCore and the Recorder of dservo-sim run (telemetry, candump log, bus
//     traffic), driven as its lockstep scheduler drives them (boot-up, wait for every
//     controller, the last announcement, then per cycle: begin, every frame as it comes, the end
//     of the cycle once every controller's cycle has ended);
//   - each joint: the configuration dservo-fw reads, Joint<S>, JointPort<S> and the
//     SyncRunner<S> stepped frame by frame (on_frame, finish_cycle), its telemetry writer
//     and summary;
//   - InprocBus, in waves as the loopback bus on virtual time carries them: every node reacts to
//     what the last wave gave it; what they send forms the next wave, each node's frames in
//     its order, merged by arbitration (lowest identifier first; one identifier from several
//     nodes by length, then payload); each frame then reaches every other node whose
//     acceptance filters take it, and the simulator's own frames come back to it (own-frame
//     delivery, for the candump log) in that same order.
// What the processes wait for on the wall clock (a controller's heartbeat before the first
// SYNC, a cycle's commands, a joint's feedback) is here the end of the traffic: when no node
// has anything more to send, whatever is awaited will not come, and the step goes on as it
// does when the wait runs out: first a joint waiting for its feedback, then the simulator
// waiting for a cycle's commands.
#include "engine_inproc.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include <fmt/format.h>

#include "config.hpp"
#include "dservo/app/joint_port.hpp"
#include "dservo/app/sync_runner.hpp"
#include "dservo/app/summary.hpp"
#include "dservo/app/telemetry_writer.hpp"
#include "dservo/buslink/filters.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/clock.h"
#include "dservo/hal/loopback.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/sim/injected_frame.hpp"
#include "dservo/sim/run_outputs.hpp"
#include "dservo/sim/sim_core.hpp"
#include "process.hpp"
#include "recorder.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

namespace {

// The name of the bus in the candump log (the process engine logs its loopback bus's name).
constexpr const char* kIface = "inproc";

// One frame as a node receives it.
struct Delivery {
  hal::CanFrame h;
  bool own = false;  // the receiver sent it (own-frame delivery)
};

// Which of two frames waiting in one wave goes first (the loopback bus's order on virtual
// time, hal/loopback/virtual_time.cpp): the arbitration key, then length, then payload.
int bus_order(const hal::CanFrame& a, const hal::CanFrame& b) {
  const std::uint64_t ka = hal::arbitration_key(a), kb = hal::arbitration_key(b);
  if (ka != kb) return ka < kb ? -1 : 1;
  if (a.len != b.len) return a.len < b.len ? -1 : 1;
  for (std::size_t i = 0; i < a.len; ++i) {
    if (a.data[i] != b.data[i]) return a.data[i] < b.data[i] ? -1 : 1;
  }
  return 0;
}

// The bus between the nodes of one run; node 0 is the simulator (it receives its own frames).
class InprocBus {
 public:
  explicit InprocBus(std::size_t nodes) : out_(nodes), in_(nodes), filters_(nodes), connected_(nodes, false) {}

  void connect(std::size_t k, const hal::CanFilterTable& filters) {
    filters_[k] = filters;
    connected_[k] = true;
  }
  void disconnect(std::size_t k) { connected_[k] = false; }
  void connect_again(std::size_t k) { connected_[k] = true; }
  void post(std::size_t k, const hal::CanFrame& h) {
    if (connected_[k]) out_[k].push_back(h);
  }
  bool pending() const {
    for (const auto& q : out_) {
      if (!q.empty()) return true;
    }
    return false;
  }
  // Carries everything sent since the last wave, in bus order, into the receivers' inboxes.
  void wave() {
    std::vector<std::size_t> head(out_.size(), 0);
    for (;;) {
      std::size_t best = out_.size();
      for (std::size_t k = 0; k < out_.size(); ++k) {
        if (head[k] >= out_[k].size()) continue;
        if (best == out_.size() || bus_order(out_[k][head[k]], out_[best][head[best]]) < 0) best = k;
      }
      if (best == out_.size()) break;
      const hal::CanFrame& h = out_[best][head[best]++];
      for (std::size_t r = 0; r < in_.size(); ++r) {
        if (!connected_[r]) continue;
        if (r == best) {
          if (r == 0) in_[r].push_back({h, true});
        } else if (filters_[r].accepts(h)) {
          in_[r].push_back({h, false});
        }
      }
    }
    for (auto& q : out_) q.clear();
  }
  std::vector<Delivery>& inbox(std::size_t k) { return in_[k]; }

 private:
  std::vector<std::vector<hal::CanFrame>> out_;
  std::vector<std::vector<Delivery>> in_;
  std::vector<hal::CanFilterTable> filters_;
  std::vector<bool> connected_;
};

// A firmware's end of InprocBus: what JointPort sends goes onto the bus; what it receives the
// scheduler hands to the runner itself.
class Endpoint final : public hal::CanBus {
 public:
  Endpoint(InprocBus& bus, std::size_t node) : bus_(bus), node_(node) {}
  hal::Status send(const hal::CanFrame& frame, hal::Timeout) noexcept override {
    bus_.post(node_, frame);
    return hal::Status::ok;
  }
  hal::Status receive(hal::CanFrame&, hal::Timeout) noexcept override { return hal::Status::timeout; }
  hal::Status set_filters(const hal::CanFilterTable& f) noexcept override {
    bus_.connect(node_, f);
    return hal::Status::ok;
  }
  hal::CanBusState state() const noexcept override { return hal::CanBusState::error_active; }
  hal::CanErrorCounters counters() const noexcept override { return {}; }
  bool fd_enabled() const noexcept override { return false; }
  const char* name() const noexcept override { return "inproc"; }

 private:
  InprocBus& bus_;
  std::size_t node_;
};

// One joint's firmware, whatever its scalar set.
class Firmware {
 public:
  virtual ~Firmware() = default;
  virtual void start() = 0;
  // The frames of one wave, then the step if a new SYNC was among them and the joint has its
  // feedback (or expects none); else it waits for the feedback (waiting()).
  virtual void receive(const std::vector<Delivery>& frames) = 0;
  virtual bool waiting() const = 0;
  // The wait for the feedback runs out (nothing else is going on): the step without it.
  virtual void wait_expired() = 0;
  // The orderly stop (dservo-fw on SIGTERM), its summary and telemetry written.
  virtual void stop_and_write(const std::string& summary_path) = 0;
};

template <class S>
class FirmwareOf final : public Firmware {
 public:
  FirmwareOf(const app::AppConfig& cfg, InprocBus& bus, std::size_t node, const std::string& telemetry_path)
      : cfg_(cfg), endpoint_(bus, node), port_(joint_, endpoint_, &telemetry_), runner_(port_, clock_, lockstep_config(cfg_)) {
    // cfg_ holds the disturbance table the joint's configuration points into.
    cfg_.joint.disturbance_Nm = cfg_.disturbance_Nm.empty() ? nullptr : cfg_.disturbance_Nm.data();
    if (!joint_.init(cfg_.joint).ok()) throw std::runtime_error(cfg_.source + ": the joint refused its configuration");
    if (!telemetry_.open(telemetry_path)) throw std::runtime_error("cannot write " + telemetry_path);
    hal::CanFilterTable filters;
    buslink::filter_table(buslink::controller_listens_to(cfg_.joint.drive_node_id), filters);
    endpoint_.set_filters(filters);
  }

  void start() override { port_.start(); }

  // As SyncRunner::run: after a new SYNC every frame already there is the cycle's; without
  // the drive's TPDO1 of the cycle among them the joint waits for it (a newer SYNC meanwhile
  // is the cycle it answers).
  void receive(const std::vector<Delivery>& frames) override {
    const uint8_t drive = cfg_.joint.drive_node_id;
    for (const Delivery& d : frames) {
      protocol::Frame f;
      if (!port_.to_protocol(d.h, f)) continue;
      if (runner_.on_frame(f)) {
        pending_ = true;
        fed_ = false;
      } else if (pending_ && buslink::is_cycle_feedback(f, drive)) {
        fed_ = true;
      }
    }
    if (pending_ && (fed_ || !joint_.expects_feedback())) step();
  }
  bool waiting() const override { return pending_; }
  void wait_expired() override {
    if (pending_) step();
  }

  void stop_and_write(const std::string& summary_path) override {
    const joint::ReactionState reaction = joint_.reaction();
    port_.shut_down();
    telemetry_.close();
    app::FwEnd end;
    end.final_fault = joint_.fault();
    end.final_phase = joint_.phase();
    end.final_reaction = reaction;
    end.stops = &joint_.stops();
    end.peaks = joint_.supervision_peaks();
    end.run_end = app::to_string(app::RunEnd::kStopped);
    const hal::LatencyStats no_wake;
    if (!app::write_summary(app::make_summary(cfg_.joint, true, joint_.counters(), end, port_.stats(), no_wake, 0),
                            summary_path)) {
      throw std::runtime_error("cannot write " + summary_path);
    }
  }

 private:
  void step() {
    runner_.finish_cycle(ctl_);
    pending_ = false;
  }
  static app::SyncRunnerConfig lockstep_config(const app::AppConfig& c) {
    app::SyncRunnerConfig lc;
    lc.feedback_wait_ms = c.lockstep_feedback_wait_ms;
    lc.sync_overflow = static_cast<uint32_t>(c.sync_overflow);
    return lc;
  }

  app::AppConfig cfg_;
  hal::PosixClock clock_;  // the runner's; stepping frame by frame never reads it
  joint::Joint<S> joint_;
  app::TelemetryWriter telemetry_;
  Endpoint endpoint_;
  app::JointPort<S> port_;
  app::SyncRunner<S> runner_;
  app::RunControl ctl_{};  // nothing stops it early, no fault reset from outside
  bool pending_ = false;   // a new SYNC came and the cycle is not stepped yet
  bool fed_ = false;       // the drive's TPDO1 came after it
};

std::unique_ptr<Firmware> make_firmware(const std::string& config_path, InprocBus& bus, std::size_t node,
                                        const std::string& telemetry_path) {
  app::AppConfig cfg;
  const app::ConfigResult r = app::load_config(config_path, cfg);
  if (!r.ok) throw std::runtime_error(r.error);
  if (cfg.scalar == "fixed") return std::make_unique<FirmwareOf<control::FixedScalars>>(cfg, bus, node, telemetry_path);
  if (cfg.scalar == "float") return std::make_unique<FirmwareOf<control::FloatScalars<float>>>(cfg, bus, node, telemetry_path);
  return std::make_unique<FirmwareOf<control::FloatScalars<double>>>(cfg, bus, node, telemetry_path);
}

sim::SimCoreConfig core_config(const Scenario& s, const sim::ArmModel& model, const std::vector<double>& q0) {
  sim::SimCoreConfig c;
  c.model = model;
  for (const JointSpec& j : s.joints) c.joints.push_back(j.joint);
  c.period_s = s.period_s;
  sim::JointVector q(model.dof());
  for (int i = 0; i < model.dof(); ++i) q[i] = q0[static_cast<std::size_t>(i)];
  c.initial_q_rad = q;
  if (s.has_payload_change) {
    sim::PayloadChange pc;
    pc.time_s = s.payload_change_time_s;
    pc.payload.mass_kg = s.payload_change_mass_kg;  // a point mass at the last frame's origin, as dservo-sim reads it
    c.payload_change = pc;
  }
  c.hold_back = true;  // lockstep
  for (const SimFaultSpec& f : s.sim_faults) {
    std::string why;
    if (f.option == "--inject-frame") {  // a frame another node sends (the scenario reader checked it)
      sim::InjectedFrame inj;
      if (!sim::parse_injected_frame(f.value, inj, why)) {
        throw ScenarioError(fmt::format("{}:{}: {}: {}", s.file, f.line, f.key, why));
      }
      c.injected_frames.push_back(inj);
      continue;
    }
    sim::SimFault sf;
    if (!sim::parse_sim_fault(f.value, sf, why)) {
      throw ScenarioError(fmt::format("{}:{}: faults.{}: {}", s.file, f.line, f.key, why));
    }
    c.faults.push_back(sf);
  }
  return c;
}

// The simulator's side: SimCore with dservo-sim's recorder and summary.
class Simulator {
 public:
  Simulator(const Scenario& s, const sim::ArmModel& model, const std::vector<double>& q0, const fs::path& out, InprocBus& bus)
      : core_(core_config(s, model, q0)), recorder_(recorder_config(s, out), clock_), bus_(bus) {
    bus_.connect(0, hal::CanFilterTable{});  // the simulator reads everything
    summary_ = sim::begin_summary(core_, "lockstep", std::string("inproc:") + kIface, model.name, s.period_s,
                                  static_cast<std::uint32_t>(s.bus_bitrate));
  }

  sim::SimCore& core() { return core_; }
  sim::Recorder& recorder() { return recorder_; }
  sim::RunSummary& summary() { return summary_; }

  template <std::size_t N>
  void send(const buslink::FrameList<N>& frames, std::uint64_t log_cycle) {
    for (const protocol::Frame& f : frames) {
      hal::CanFrame h;
      if (!buslink::to_hal(f, h)) {
        ++summary_.send_failures;
        continue;
      }
      bus_.post(0, h);
      recorder_.sent(h, log_cycle);
    }
  }
  template <std::size_t N>
  void send(const buslink::FrameList<N>& frames) {
    send(frames, core_.cycle());
  }
  // One frame from the bus (SimPort::receive_one): recorded; acted on unless it is the
  // simulator's own (an identifier it sends, or a copy of a frame it put on the bus for another
  // node: an injected frame) or `acting` is false (after the run).
  void receive(const Delivery& d, bool acting) {
    const bool own = d.own || core_.router().is_own(d.h.id);
    recorder_.received(d.h, own, core_.cycle());
    if (own || !acting) return;
    protocol::Frame f;
    if (!bridge_.to_protocol(d.h, f)) return;  // counted, never acted on
    send(core_.on_frame(f));
  }
  // The end of a cycle (the lockstep scheduler's): the joints without their command counted,
  // the core steps, its frames go out in the cycle that ended, the rows recorded.
  void finish_cycle() {
    for (std::size_t k = 0; k < core_.drive_count(); ++k) {
      if (!core_.cycle_ended(k)) ++summary_.joints[k].missed_cycles;
    }
    const sim::SimCore::CycleEnd& e = core_.end_cycle();
    for (std::size_t r = 0; r < e.row_count; ++r) {
      const auto st = static_cast<protocol::cia402::State>(e.rows[r].drive_state);
      if (st != protocol::cia402::State::kFault && st != protocol::cia402::State::kFaultReactionActive) continue;
      for (sim::JointSummary& j : summary_.joints) {
        if (j.joint == e.rows[r].joint && j.first_fault_cycle < 0) j.first_fault_cycle = e.rows[r].cycle;
      }
    }
    send(e.frames, e.cycle);
    recorder_.rows(e.rows.data(), e.row_count);
    recorder_.close_cycle();
  }
  void write_summary(const fs::path& path, double start_wait_s, double wall_time_s) {
    summary_.start_wait_s = start_wait_s;
    summary_.wall_time_s = wall_time_s;
    summary_.cycles = core_.cycle();
    for (std::size_t k = 0; k < core_.drive_count(); ++k) {
      summary_.joints[k].drive = core_.drive(k).counters();
      summary_.joints[k].final_state = static_cast<int>(core_.drive(k).state());
    }
    const sim::BusTraffic& t = recorder_.traffic();
    summary_.bus_frames = t.bus_frames;
    summary_.cycle_frames = t.cycle_frames;
    summary_.cycle_bits = t.cycle_bits;
    summary_.max_cycle_bits = t.max_cycle_bits;
    summary_.max_cycle_frames = t.max_cycle_frames;
    recorder_.flush();
    sim::File f = sim::open_out(path.string(), "sim-summary.json");
    std::fputs(sim::summary_json(summary_).c_str(), f.get());
  }

 private:
  static sim::RecorderConfig recorder_config(const Scenario& s, const fs::path& out) {
    sim::RecorderConfig r;
    r.telemetry_path = (out / "plant.csv").string();
    r.candump_path = (out / "candump.log").string();
    r.iface = kIface;
    r.virtual_time = true;
    r.period_us = static_cast<std::uint32_t>(std::llround(s.period_s * 1e6));
    return r;
  }

  hal::PosixClock clock_;  // the recorder's; on virtual time it stamps by cycle
  sim::SimCore core_;
  sim::Recorder recorder_;
  InprocBus& bus_;
  buslink::FrameBridge bridge_;
  sim::RunSummary summary_;
};

}  // namespace

std::string inproc_refusal(const Scenario& s, const std::string& mode) {
  if (mode != "lockstep") {
    return fmt::format("{}: mode = {}: the in-process engine runs lockstep only (realtime needs the processes and the wall clock: --engine processes)",
                       s.file, mode);
  }
  if (!s.bus_faults.empty()) {
    return fmt::format("{}:{}: bus_faults: the loopback bus broker injects them, and the in-process engine has no broker (--engine processes)",
                       s.file, s.bus_faults.front().line);
  }
  for (const SimFaultSpec& f : s.sim_faults) {
    if (f.option != "--inject-fault" && f.option != "--inject-frame") {
      return fmt::format("{}:{}: faults.{}: {} is an option of dservo-sim, not an injection the in-process engine has", s.file,
                         f.line, f.key, f.option);
    }
  }
  return "";
}

void run_inproc(const Scenario& s, const sim::ArmModel& model, const std::vector<double>& initial_q_rad,
                const std::vector<std::string>& fw_configs, const fs::path& out) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const std::size_t n = s.joints.size();
  InprocBus bus(n + 1);
  Simulator sim(s, model, initial_q_rad, out, bus);
  std::vector<std::unique_ptr<Firmware>> fws;
  for (std::size_t i = 0; i < n; ++i) {
    const int j = s.joints[i].joint;
    fws.push_back(make_firmware(fw_configs[i], bus, i + 1, (out / fmt::format("fw{}.csv", j)).string()));
    bus.disconnect(i + 1);  // on the bus only once started, after the drives' boot-up
  }
  sim::SimCore& core = sim.core();

  // One wave, and every node's reaction to it. `acting`: the simulator still runs (after its
  // last cycle it only records, as it does while it lingers). The simulator ends its cycle as
  // soon as every controller's cycle has ended, and begins the next.
  const std::uint64_t cycles = static_cast<std::uint64_t>(std::llround(s.duration_s / s.period_s));
  bool in_cycle = false;
  auto begin_cycle = [&] {
    sim.send(core.begin_cycle());
    in_cycle = true;
  };
  auto end_cycles_while_complete = [&] {
    while (in_cycle && core.cycle_complete()) {
      sim.finish_cycle();
      in_cycle = false;
      if (core.cycle() < cycles) begin_cycle();
    }
  };
  auto wave = [&](bool acting) {
    bus.wave();
    for (std::size_t i = 0; i < n; ++i) {
      std::vector<Delivery>& in = bus.inbox(i + 1);
      if (!in.empty()) fws[i]->receive(in);
      in.clear();
    }
    std::vector<Delivery>& in = bus.inbox(0);
    for (const Delivery& d : in) {
      sim.receive(d, acting);
      if (acting) end_cycles_while_complete();
    }
    in.clear();
  };
  // A joint waiting for its feedback gives up once nobody has anything more to send (its
  // wall-clock wait runs out while the others are idle), and steps. True if one did.
  auto expire_waits = [&] {
    bool any = false;
    for (auto& fw : fws) {
      if (!fw->waiting()) continue;
      fw->wait_expired();
      any = true;
    }
    return any;
  };
  auto settle = [&](bool acting) {
    for (;;) {
      while (bus.pending()) wave(acting);
      if (!expire_waits()) return;
    }
  };

  // Start-up: the drives boot, the controllers start (and answer), the drives announce
  // themselves once more, then the first SYNC.
  sim.recorder().start_clock();
  sim.send(core.boot());
  settle(false);
  for (std::size_t i = 0; i < n; ++i) {
    bus.connect_again(i + 1);
    fws[i]->start();
  }
  settle(true);
  if (!core.controllers_seen()) {
    throw std::runtime_error("the in-process engine: a controller sent no boot-up or heartbeat");
  }
  sim.send(core.announce());
  settle(true);
  const auto t1 = Clock::now();

  sim.recorder().begin_cycles();
  if (cycles > 0) begin_cycle();
  end_cycles_while_complete();
  while (in_cycle) {
    if (stop_requested()) {
      sim.summary().interrupted = true;  // the interrupted cycle is not advanced, as with processes
      break;
    }
    if (bus.pending()) {
      wave(true);
      continue;
    }
    if (expire_waits()) continue;
    // Nobody has anything more to send and the cycle is not complete: its deadline.
    sim.finish_cycle();
    in_cycle = false;
    if (core.cycle() < cycles) begin_cycle();
    end_cycles_while_complete();
  }
  sim.send(core.shut_down());
  const auto t2 = Clock::now();
  settle(false);
  bus.disconnect(0);  // the simulator has left when the controllers are stopped
  sim.write_summary(out / "sim-summary.json", std::chrono::duration<double>(t1 - t0).count(),
                    std::chrono::duration<double>(t2 - t1).count());
  for (std::size_t i = 0; i < n; ++i) {
    fws[i]->stop_and_write((out / fmt::format("fw{}-summary.json", s.joints[i].joint)).string());
  }
}

}  // namespace dservo::tools
