// dservo-fw's loop, the same in both modes: the SYNC is the one time base (rule 2 of the bus
// contract, firmware/buslink/include/dservo/buslink/lockstep.hpp). Cycle k begins with the k-th
// SYNC period since the first SYNC (SyncClock: the counter's wrap included), and nothing else
// starts a step: no timer of the node's own runs the loop. Frames that came before the SYNC
// belong to this cycle; after the SYNC, if feedback is due, the wait for the drive's TPDO1 is
// bounded; then one step, and the frames go out with RPDO1 last, bound to the cycle's SYNC
// counter. The loop never falls behind: after a SYNC it first takes every frame already waiting;
// when newer SYNCs are among them (the process was stopped, e.g. SIGSTOP, or starved), it
// answers only the newest, and the cycles it skipped are counted (skipped_cycles, and as missed
// deadlines of the step, the summary's deadline_misses). Before its first SYNC the node
// announces itself (heartbeat, every 100 ms of the clock) so that a SYNC producer started later
// learns of it and begins.
//
// The two modes differ in the bound on the wait for feedback and in what is measured:
//   lockstep  the SYNC producer holds time until every command came, so the wait is long
//             (feedback_wait_ms, 100 ms by default) and only a dead drive reaches it; nothing
//             reads the clock for the step itself (byte-identical telemetry run to run);
//   realtime  the SYNC producer runs on its own periodic timer, so the answer must reach the
//             drive before the next SYNC: the wait is a fraction of the period, and the time
//             from taking the SYNC to the sent RPDO1 is measured (sync_to_command latency).
//
// The loop over a hal::CanBus and a hal::Clock (run()); a caller with its own scheduling can
// drive the same logic frame by frame (on_frame(), then finish_cycle()).
//
// A dead SYNC producer is a fault, not a hang: once the first SYNC has come, no new SYNC for
// the joint's supervision.sync_lost_periods periods on the clock (and none queued: a node that
// was itself stalled takes what came meanwhile first) ends the loop with one more
// step (the cycle after the last) in which the joint latches sync_lost (STO); a bus that
// reports itself disconnected does the same with bus_lost. Before the first SYNC the node
// waits as long as it takes (a SYNC producer may start later; whoever starts both watches).
#pragma once

#include <cstdint>

#include "dservo/app/joint_port.hpp"
#include "dservo/app/run_control.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/buslink/sync_clock.hpp"
#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/protocol/nmt.hpp"

namespace dservo::app {

struct SyncRunnerConfig {
  double feedback_wait_ms = 100;  // bounded wait for this cycle's feedback after SYNC
  uint32_t sync_overflow = protocol::sync::kMaxOverflow;  // the SYNC producer's 0x1019
  bool measure_latency = false;   // realtime: time from taking the SYNC to the sent RPDO1
};

struct SyncRunnerCounters {
  uint64_t sync_seen = 0;               // SYNC frames (duplicates included)
  uint64_t sync_timeouts = 0;           // receive calls that gave no frame
  uint64_t feedback_waits_expired = 0;  // cycles stepped without the drive's TPDO1
  uint64_t skipped_cycles = 0;          // cycles never answered (newer SYNCs were waiting)
};

template <class S>
class SyncRunner {
 public:
  SyncRunner(JointPort<S>& port, hal::Clock& clock, const SyncRunnerConfig& c)
      : port_(port), clock_(clock), cfg_(c), sync_(c.sync_overflow) {}

  // Runs until stopped, `ctl.max_cycles` steps, the SYNC is lost or the bus goes away.
  RunEnd run(const RunControl& ctl) {
    hal::CanBus& bus = port_.bus();
    const joint::JointConfig& jc = port_.joint().config();
    const auto sync_timeout_ns = static_cast<int64_t>(
        static_cast<double>(jc.supervision.sync_lost_periods) * jc.servo.period_s * 1e9 + 0.5);
    hal::TimeNs last_hb = clock_.now_ns();
    hal::TimeNs last_sync = clock_.now_ns();
    for (;;) {
      if (ctl.stopped()) return RunEnd::kStopped;
      if (ctl.cycles_done(port_.stats().cycles)) return RunEnd::kCycles;
      int64_t wait_ns = kReceiveWait_ns;
      bool overdue = false;  // the SYNC is late: what is queued still counts, then it is lost
      if (sync_.started()) {
        const int64_t left = sync_timeout_ns - hal::elapsed_ns(clock_.now_ns(), last_sync);
        overdue = left <= 0;
        if (left < wait_ns) wait_ns = overdue ? 0 : left;
      }
      hal::CanFrame h;
      const hal::Status s = bus.receive(h, hal::Timeout::from_ns(wait_ns));
      if (s == hal::Status::disconnected) return lose(RunEnd::kBusLost);
      if (s != hal::Status::ok && overdue) return lose(RunEnd::kSyncLost);
      if (s != hal::Status::ok) {
        ++counters_.sync_timeouts;
        if (!sync_.started() && hal::elapsed_ns(clock_.now_ns(), last_hb) >= kAnnounce_ns) {
          last_hb = clock_.now_ns();
          announce();
        }
        continue;
      }
      protocol::Frame f;
      if (!port_.to_protocol(h, f)) continue;
      if (!on_frame(f)) continue;
      const hal::TimeNs sync_taken = clock_.now_ns();
      const bool fed = drain();
      last_sync = clock_.now_ns();  // the newest SYNC taken, drained ones included
      if (!fed && port_.joint().expects_feedback() && !wait_feedback(ctl)) {
        return lose(RunEnd::kBusLost);
      }
      finish_cycle(ctl);
      if (cfg_.measure_latency) latency_.add(hal::elapsed_ns(clock_.now_ns(), sync_taken));
    }
  }

  // One received protocol frame. True: it is a SYNC that opens cycle `cycle()`: step it (after
  // the wait for feedback when the joint expects one) with finish_cycle(). Anything else is
  // kept for the cycle's step.
  bool on_frame(const protocol::Frame& f) {
    protocol::sync::Sync sy;
    if (!protocol::sync::decode_sync(f, sy)) {
      port_.take(f);
      return false;
    }
    ++counters_.sync_seen;
    return sync_.on_sync(sy).new_cycle;  // false: a duplicated SYNC
  }
  // Steps the current cycle; every cycle between the last one answered and this one is a
  // skipped cycle (passed to the step as missed deadlines).
  void finish_cycle(const RunControl& ctl) {
    port_.take_system();  // a second bus: the supervisor's frames that came meanwhile
    const uint32_t skipped = sync_.cycle() - (answered_ ? last_answered_ + 1u : 0u);
    counters_.skipped_cycles += skipped;
    port_.step(sync_.cycle(), sync_.counter(), skipped, ctl.take_fault_reset());
    last_answered_ = sync_.cycle();
    answered_ = true;
  }
  uint32_t cycle() const { return sync_.cycle(); }
  // SYNC periods from the first SYNC to the newest one taken (that one's cycle + 1; 0 before
  // the first): the cycles stepped plus those skipped.
  uint64_t sync_cycles() const { return sync_.started() ? uint64_t{sync_.cycle()} + 1 : 0; }
  const SyncRunnerCounters& counters() const { return counters_; }
  // Realtime (measure_latency): per stepped cycle, from taking its SYNC off the bus to the
  // step's frames handed to the bus (RPDO1 the last of them); 10 us buckets. Lockstep: empty.
  const hal::LatencyStats& sync_to_command() const { return latency_; }

 private:
  static constexpr int64_t kAnnounce_ns = 100'000'000;
  static constexpr int64_t kReceiveWait_ns = 100'000'000;

  // The loss is the joint's fault in the cycle after the last one: one more step, then out.
  RunEnd lose(RunEnd why) {
    const uint32_t next = sync_.started() ? sync_.cycle() + 1 : 0;
    port_.step_lost(next, why == RunEnd::kSyncLost, why == RunEnd::kBusLost);
    return why;
  }

  void announce() {
    const joint::JointConfig& c = port_.joint().config();
    protocol::Frame f;
    if (protocol::nmt::encode_heartbeat(c.controller_node_id, port_.joint().nmt_state(), f)) {
      port_.send(f);
    }
  }

  // Takes every frame already waiting, without blocking. A SYNC among them opens a newer cycle:
  // the one opened before is skipped (never answered) and the frames taken so far stay in the
  // batch (the joint judges a TPDO1 of a skipped cycle late: bound to another SYNC). True if the
  // drive's TPDO1 came after the newest SYNC (no need to wait for it).
  bool drain() {
    const uint8_t drive = port_.joint().config().drive_node_id;
    bool fed = false;
    hal::CanFrame g;
    while (!port_.batch_full() &&
           port_.bus().receive(g, hal::Timeout::no_wait()) == hal::Status::ok) {
      protocol::Frame pf;
      if (!port_.to_protocol(g, pf)) continue;
      protocol::sync::Sync sy;
      if (protocol::sync::decode_sync(pf, sy)) {
        ++counters_.sync_seen;
        if (sync_.on_sync(sy).new_cycle) fed = false;  // a newer cycle: wait for its feedback
        continue;
      }
      port_.take(pf);
      fed = fed || buslink::is_cycle_feedback(pf, drive);
    }
    return fed;
  }

  // False: the bus went away while waiting.
  bool wait_feedback(const RunControl& ctl) {
    const uint8_t drive = port_.joint().config().drive_node_id;
    const hal::TimeNs until =
        hal::add_ns(clock_.now_ns(), static_cast<int64_t>(cfg_.feedback_wait_ms * 1e6));
    bool got = false;
    while (!got && !ctl.stopped()) {
      const int64_t left = hal::elapsed_ns(until, clock_.now_ns());
      if (left <= 0) break;
      hal::CanFrame g;
      const hal::Status st = port_.bus().receive(g, hal::Timeout::from_ns(left));
      if (st == hal::Status::disconnected) return false;
      if (st != hal::Status::ok) continue;
      protocol::Frame pf;
      if (!port_.to_protocol(g, pf)) continue;
      protocol::sync::Sync sy;
      if (protocol::sync::decode_sync(pf, sy)) {
        // The producer gave up on this cycle (its deadline): answer the newer one instead.
        ++counters_.sync_seen;
        sync_.on_sync(sy);
        continue;
      }
      port_.take(pf);  // everything else that came is this cycle's
      got = buslink::is_cycle_feedback(pf, drive);
    }
    if (!got) ++counters_.feedback_waits_expired;
    return true;
  }

  JointPort<S>& port_;
  hal::Clock& clock_;
  SyncRunnerConfig cfg_;
  buslink::SyncClock sync_;
  SyncRunnerCounters counters_{};
  hal::LatencyStats latency_{};
  uint32_t last_answered_ = 0;  // the cycle of the last step
  bool answered_ = false;
};

}  // namespace dservo::app
