// dservo-fw's lockstep loop (rule 2 of the bus contract, firmware/buslink/include/dservo/buslink/
// lockstep.hpp): cycle k begins with the k-th SYNC period since the first SYNC (SyncClock).
// Frames that came before the SYNC belong to this cycle; after the SYNC, if feedback is due,
// the wait for the drive's TPDO1 is bounded; then one step, and the frames go out with RPDO1
// last, bound to the cycle's SYNC counter. The loop never falls behind: after a SYNC it first
// takes every frame already waiting; when newer SYNCs are among them (the process was stopped,
// e.g. SIGSTOP, or starved), it answers only the newest, and the cycles it skipped are counted
// (skipped_cycles, and as missed deadlines of the step, the summary's deadline_misses). Before its
// first SYNC the node announces itself (heartbeat, every 100 ms of the clock) so that a SYNC
// producer started later learns of it and begins.
//
// The loop over a hal::CanBus and a hal::Clock (run()); a caller with its own scheduling can
// drive the same logic frame by frame (on_frame(), then finish_cycle()).
#pragma once

#include <cstdint>

#include "dservo/app/joint_port.hpp"
#include "dservo/app/run_control.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/buslink/sync_clock.hpp"
#include "dservo/hal/clock.h"
#include "dservo/protocol/nmt.hpp"

namespace dservo::app {

struct LockstepConfig {
  double feedback_wait_ms = 100;  // bounded wait for this cycle's feedback after SYNC
  uint32_t sync_overflow = protocol::sync::kMaxOverflow;  // the SYNC producer's 0x1019
};

struct LockstepCounters {
  uint64_t sync_seen = 0;               // SYNC frames (duplicates included)
  uint64_t sync_timeouts = 0;           // receive calls that gave no frame
  uint64_t feedback_waits_expired = 0;  // cycles stepped without the drive's TPDO1
  uint64_t skipped_cycles = 0;          // cycles never answered (newer SYNCs were waiting)
};

template <class S>
class LockstepRunner {
 public:
  LockstepRunner(JointPort<S>& port, hal::Clock& clock, const LockstepConfig& c)
      : port_(port), clock_(clock), cfg_(c), sync_(c.sync_overflow) {}

  // Runs until stopped, `ctl.max_cycles` steps, or the bus goes away.
  void run(const RunControl& ctl) {
    hal::CanBus& bus = port_.bus();
    hal::TimeNs last_hb = clock_.now_ns();
    while (!ctl.stopped() && !ctl.cycles_done(port_.stats().cycles)) {
      hal::CanFrame h;
      const hal::Status s = bus.receive(h, hal::Timeout::from_ms(100));
      if (s == hal::Status::disconnected) break;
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
      const bool fed = drain();
      if (!fed && port_.joint().expects_feedback()) wait_feedback(ctl);
      finish_cycle(ctl);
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
    const uint32_t skipped = sync_.cycle() - (answered_ ? last_answered_ + 1u : 0u);
    counters_.skipped_cycles += skipped;
    port_.step(sync_.cycle(), sync_.counter(), skipped, ctl.take_fault_reset());
    last_answered_ = sync_.cycle();
    answered_ = true;
  }
  uint32_t cycle() const { return sync_.cycle(); }
  const LockstepCounters& counters() const { return counters_; }

 private:
  static constexpr int64_t kAnnounce_ns = 100'000'000;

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

  void wait_feedback(const RunControl& ctl) {
    const uint8_t drive = port_.joint().config().drive_node_id;
    const hal::TimeNs until =
        hal::add_ns(clock_.now_ns(), static_cast<int64_t>(cfg_.feedback_wait_ms * 1e6));
    bool got = false;
    while (!got && !ctl.stopped()) {
      const int64_t left = hal::elapsed_ns(until, clock_.now_ns());
      if (left <= 0) break;
      hal::CanFrame g;
      if (port_.bus().receive(g, hal::Timeout::from_ns(left)) != hal::Status::ok) continue;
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
  }

  JointPort<S>& port_;
  hal::Clock& clock_;
  LockstepConfig cfg_;
  buslink::SyncClock sync_;
  LockstepCounters counters_{};
  uint32_t last_answered_ = 0;  // the cycle of the last step
  bool answered_ = false;
};

}  // namespace dservo::app
