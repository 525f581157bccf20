// dservo-fw's real-time loop: the node's own periodic timer on absolute deadlines
// (hal::PeriodicTimer; missed deadlines are skipped and counted); each tick takes every frame
// that arrived since the last one (the newest feedback wins inside the joint) and steps once.
// The cycle number advances by 1 + the missed deadlines.
#pragma once

#include <cstdint>

#include "dservo/app/joint_port.hpp"
#include "dservo/app/run_control.hpp"
#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/protocol/nmt.hpp"

namespace dservo::app {

template <class S>
class RealtimeRunner {
 public:
  RealtimeRunner(JointPort<S>& port, hal::Clock& clock) : port_(port), clock_(clock) {}

  // Runs until stopped or `ctl.max_cycles` steps.
  void run(const RunControl& ctl) {
    const auto period_ns = static_cast<int64_t>(port_.joint().config().servo.period_s * 1e9 + 0.5);
    hal::PeriodicTimer timer(clock_, period_ns);
    timer.start();
    uint32_t cycle = 0;
    uint8_t sync_counter = 0;  // of the newest SYNC taken; 0: none yet
    bool first = true;
    while (!ctl.stopped() && !ctl.cycles_done(port_.stats().cycles)) {
      const hal::TimerTick t = timer.wait();
      cycle = first ? 0 : cycle + 1 + static_cast<uint32_t>(t.missed);
      first = false;
      hal::CanFrame h;
      while (!port_.batch_full() &&
             port_.bus().receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
        protocol::Frame f;
        if (!port_.to_protocol(h, f)) continue;
        protocol::sync::Sync sy;
        if (protocol::sync::decode_sync(f, sy)) sync_counter = protocol::sync::binding_counter(sy);
        port_.take(f);
      }
      // The cyclic frames are bound to the newest SYNC that came (protocol/e2e.hpp).
      port_.step(cycle, sync_counter, static_cast<uint32_t>(t.missed), ctl.take_fault_reset());
    }
    wake_ = timer.latency();
  }

  // The loop's wake-up latency (for the summary).
  const hal::LatencyStats& wake_latency() const { return wake_; }

 private:
  JointPort<S>& port_;
  hal::Clock& clock_;
  hal::LatencyStats wake_{};
};

}  // namespace dservo::app
