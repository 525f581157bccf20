// The simulator's end of the bus: sends the frames the core returns (in order, each recorded),
// reads one frame at a time and hands it to the core (recorded, checked by the one frame
// bridge of firmware/buslink), and notices when the bus goes away. The schedulers run the core
// through it.
#pragma once

#include <array>
#include <cstdint>

#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/can.h"
#include "dservo/hal/clock.h"
#include "dservo/sim/sim_core.hpp"
#include "recorder.hpp"

namespace dservo::sim {

class SimPort {
 public:
  /// `own_echo`: the bus returns this endpoint's own frames (own-frame delivery on).
  SimPort(hal::CanBus& bus, Recorder& recorder, SimCore& core, bool own_echo)
      : bus_(bus), recorder_(recorder), core_(core), own_echo_(own_echo) {}

  /// Sends `frames` in order, recorded as sent in cycle `log_cycle`.
  template <std::size_t N>
  void send(const buslink::FrameList<N>& frames, std::uint64_t log_cycle) {
    for (const protocol::Frame& f : frames) send(f, log_cycle);
  }
  template <std::size_t N>
  void send(const buslink::FrameList<N>& frames) {
    send(frames, core_.cycle());
  }
  /// Waits up to `wait_ns` for one frame and hands it on; the core's answers go out at once.
  /// False on a timeout or when the bus went away (lost()).
  bool receive_one(std::int64_t wait_ns);
  /// After the last frames: reads the bus for `duration_ns` more, recording, not acting, so that
  /// the final heartbeats are on the bus before this endpoint closes (a broker may drop what a
  /// closed socket still held) and the controllers' last frames reach the candump log.
  void linger(hal::Clock& clock, std::int64_t duration_ns);

  bool lost() const { return lost_; }  ///< the bus went away (disconnected)
  std::uint64_t send_failures() const { return send_failures_; }
  const buslink::BridgeCounters& rejected() const { return bridge_.counters(); }

 private:
  void send(const protocol::Frame& f, std::uint64_t log_cycle);
  // `h` is the returned copy of the oldest injected frame still awaited (consumed if so).
  bool own_copy(const hal::CanFrame& h);

  hal::CanBus& bus_;
  Recorder& recorder_;
  SimCore& core_;
  buslink::FrameBridge bridge_;
  // The injected frames sent (ids not the simulator's own, SimCore::begin_cycle) whose copies
  // the bus has still to return: a copy is the simulator's, never handed to its drives again.
  bool own_echo_;
  std::array<hal::CanFrame, 16> echo_{};
  std::size_t echo_head_ = 0, echo_tail_ = 0;
  bool lost_ = false;
  std::uint64_t send_failures_ = 0;
};

}  // namespace dservo::sim
