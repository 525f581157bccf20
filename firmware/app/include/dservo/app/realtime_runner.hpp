// dservo-fw's real-time loop: the node's own periodic timer on absolute deadlines
// (hal::PeriodicTimer; missed deadlines are skipped and counted); each tick takes every frame
// that arrived since the last one (the newest feedback wins inside the joint) and steps once.
// The cycle number advances by 1 + the missed deadlines. Once the SYNCs run, a tick that took
// no new SYNC does not step: the timer is not locked to the SYNC producer's, and a second step
// after the same SYNC would send a second RPDO1 bound to it (a duplicate the drive refuses;
// one command per cycle). Its missed deadlines go to the next step.
//
// Once the first SYNC has come (the drives apply their commands at the SYNC), no SYNC for the
// joint's supervision.sync_lost_periods cycles of the timer ends the loop with a step in which
// the joint latches sync_lost (STO); a bus that reports itself disconnected, with bus_lost.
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

  // Runs until stopped, `ctl.max_cycles` steps, the SYNC is lost or the bus goes away.
  RunEnd run(const RunControl& ctl) {
    const joint::JointConfig& jc = port_.joint().config();
    const auto period_ns = static_cast<int64_t>(jc.servo.period_s * 1e9 + 0.5);
    hal::PeriodicTimer timer(clock_, period_ns);
    timer.start();
    uint32_t cycle = 0;
    uint8_t sync_counter = 0;  // of the newest SYNC taken; 0: none yet
    bool first = true;
    bool sync_seen = false;
    uint32_t last_sync_cycle = 0;
    uint32_t missed = 0;  // deadlines missed since the last step
    RunEnd end = RunEnd::kStopped;
    for (;;) {
      if (ctl.stopped()) break;
      if (ctl.cycles_done(port_.stats().cycles)) {
        end = RunEnd::kCycles;
        break;
      }
      const hal::TimerTick t = timer.wait();
      cycle = first ? 0 : cycle + 1 + static_cast<uint32_t>(t.missed);
      first = false;
      missed += static_cast<uint32_t>(t.missed);
      bool new_sync = false;
      hal::CanFrame h;
      hal::Status st = hal::Status::ok;
      while (!port_.batch_full() &&
             (st = port_.bus().receive(h, hal::Timeout::no_wait())) == hal::Status::ok) {
        protocol::Frame f;
        if (!port_.to_protocol(h, f)) continue;
        protocol::sync::Sync sy;
        if (protocol::sync::decode_sync(f, sy)) {
          sync_seen = true;
          new_sync = true;
          last_sync_cycle = cycle;
          sync_counter = protocol::sync::binding_counter(sy);
        }
        port_.take(f);
      }
      if (st == hal::Status::disconnected) {
        port_.step_lost(cycle, false, true);
        end = RunEnd::kBusLost;
        break;
      }
      if (sync_seen && cycle - last_sync_cycle >= jc.supervision.sync_lost_periods) {
        port_.step_lost(cycle, true, false);
        end = RunEnd::kSyncLost;
        break;
      }
      if (sync_seen && !new_sync) continue;  // this SYNC is answered already
      // The cyclic frames are bound to the newest SYNC that came (protocol/e2e.hpp).
      port_.step(cycle, sync_counter, missed, ctl.take_fault_reset());
      missed = 0;
    }
    wake_ = timer.latency();
    return end;
  }

  // The loop's wake-up latency (for the summary).
  const hal::LatencyStats& wake_latency() const { return wake_; }

 private:
  JointPort<S>& port_;
  hal::Clock& clock_;
  hal::LatencyStats wake_{};
};

}  // namespace dservo::app
