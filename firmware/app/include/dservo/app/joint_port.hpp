// One joint on a bus: the frames received for the coming step (in bus order), the step, the
// joint's frames sent in the order it made them (RPDO1 last: rule 2 of the bus contract,
// firmware/buslink/include/dservo/buslink/lockstep.hpp), the cycle's statistics and telemetry
// row. What the runner (sync_runner.hpp) and the in-process engine drive; it owns no thread
// and no clock, and allocates nothing after construction.
#pragma once

#include <cstddef>
#include <cstdint>

#include "dservo/app/run_stats.hpp"
#include "dservo/app/telemetry_writer.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/frame_list.hpp"
#include "dservo/hal/can.h"
#include "dservo/joint/joint.hpp"

namespace dservo::app {

template <class S>
class JointPort {
 public:
  static constexpr std::size_t kBatch = 64;  // frames one step takes at most

  // `telemetry` may be nullptr (no file); both must outlive the port.
  JointPort(joint::Joint<S>& joint, hal::CanBus& bus, TelemetryWriter* telemetry)
      : joint_(joint), bus_(bus), telemetry_(telemetry) {}

  // Power-on: the joint's boot-up (and, self-starting, its first frames) go out.
  void start() {
    joint_.start(out_);
    send_outputs();
  }
  // A frame received for the coming step, in bus order (dropped when the batch is full).
  void take(const protocol::Frame& f) { batch_.push(f); }
  bool batch_full() const { return batch_.full(); }
  // A received frame through the one frame bridge: false (and counted) if it is not a
  // protocol frame, which is then never acted on.
  bool to_protocol(const hal::CanFrame& h, protocol::Frame& f) { return bridge_.to_protocol(h, f); }

  // One step of cycle `cycle` (its SYNC counter `sync_counter`, 0: none) with the frames taken
  // since the last one.
  void step(uint32_t cycle, uint8_t sync_counter, uint32_t deadline_misses, bool fault_reset) {
    joint::StepInputs in;
    in.sync_counter = sync_counter;
    in.deadline_misses = deadline_misses;
    in.fault_reset = fault_reset;
    run_step(cycle, in);
  }
  // The step in which the runner reports a loss: no SYNC for the configured periods, or the
  // bus gone. The joint faults (STO) on it; the runner then ends its loop. No new SYNC came:
  // the last cycle's binding.
  void step_lost(uint32_t cycle, bool sync_lost, bool bus_lost) {
    joint::StepInputs in;
    in.sync_counter = last_sync_counter_;
    in.sync_lost = sync_lost;
    in.bus_lost = bus_lost;
    run_step(cycle, in);
  }
  // The orderly stop: one more step, in the cycle after the last, that disables the joint
  // (controlword 0, zero command) and sends its frames out. No new SYNC came, so the joint sends
  // no second RPDO1 bound to the SYNC it answered (joint.hpp): the drive disables itself and
  // engages its brake on the lost commands (RPDO timeout) and the controller's heartbeat.
  void shut_down() {
    joint::StepInputs in;
    in.cycle = last_cycle_ + 1;
    in.sync_counter = last_sync_counter_;  // the last cycle's binding: no new SYNC came
    in.shutdown = true;
    joint_.step(in, out_);
    send_outputs();
  }
  // One frame of the joint's own outside a step (a heartbeat before the first SYNC).
  void send(const protocol::Frame& f) { send(f, &bus_); }

  joint::Joint<S>& joint() { return joint_; }
  const joint::Joint<S>& joint() const { return joint_; }
  hal::CanBus& bus() { return bus_; }
  // A second bus for the joint's supervisor (dservo-fw --system-bus): the command port's frames
  // go out there, and take_system() takes what came there. nullptr: one bus.
  void set_system_bus(hal::CanBus* b) { system_bus_ = b; }
  bool has_system_bus() const { return system_bus_ != nullptr; }
  // Every frame waiting on the system bus, without blocking, into the coming step's batch. The
  // two buses are two sockets, so a frame's place relative to the SYNC is not known: the
  // supervisor's commands are bound by the SYNC counter they name (a move's start, a knot's
  // tag), not by the window they came in, so taking one a cycle early changes nothing.
  void take_system() {
    if (system_bus_ == nullptr) return;
    hal::CanFrame h;
    while (!batch_.full() && system_bus_->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
      protocol::Frame f;
      if (bridge_.to_protocol(h, f)) batch_.push(f);
    }
  }
  const RunStats& stats() const { return stats_; }
  // What the last step (or start, or stop) made: its frames, as sent, and its telemetry row.
  const joint::StepOutputs& last_outputs() const { return out_; }
  uint32_t last_cycle() const { return last_cycle_; }
  const buslink::BridgeCounters& rejected() const { return bridge_.counters(); }
  uint64_t send_failures() const { return send_failures_; }

 private:
  void run_step(uint32_t cycle, joint::StepInputs in) {
    in.cycle = cycle;
    in.frames = batch_.data();
    in.frame_count = batch_.size();
    joint_.step(in, out_);
    send_outputs();
    stats_.add(out_.telemetry);
    if (telemetry_ != nullptr) telemetry_->row(out_.telemetry);
    batch_.clear();
    last_cycle_ = cycle;
    last_sync_counter_ = in.sync_counter;
  }
  void send_outputs() {
    // The status for the supervisor first (on the system bus when there is one), then the
    // drive's frames (RPDO1 last: what ends this joint's cycle at the SYNC producer).
    hal::CanBus* system = system_bus_ != nullptr ? system_bus_ : &bus_;
    for (std::size_t i = 0; i < out_.system_count; ++i) send(out_.system_frames[i], system);
    for (std::size_t i = 0; i < out_.count; ++i) send(out_.frames[i]);
  }
  void send(const protocol::Frame& f, hal::CanBus* on) {
    hal::CanFrame h;
    if (!buslink::to_hal(f, h) || on->send(h, hal::Timeout::from_ms(10)) != hal::Status::ok) ++send_failures_;
  }

  joint::Joint<S>& joint_;
  hal::CanBus& bus_;
  hal::CanBus* system_bus_ = nullptr;
  TelemetryWriter* telemetry_;
  buslink::FrameBridge bridge_;
  buslink::FrameList<kBatch> batch_;
  joint::StepOutputs out_;
  RunStats stats_;
  uint32_t last_cycle_ = 0;
  uint8_t last_sync_counter_ = 0;
  uint64_t send_failures_ = 0;
};

}  // namespace dservo::app
