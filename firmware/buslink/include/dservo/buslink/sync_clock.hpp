// A controller's cycle number from the bus SYNC (rule 2 of lockstep.hpp). The cycle number is the
// only clock of a lockstep run: cycle k is the k-th SYNC period since the first SYNC this node
// saw. Pure: no I/O, no heap, no exceptions.
//
//  - The first SYNC is cycle 0.
//  - With the counter (CiA 301 0x1019: 1..overflow, then 1 again) a step of the counter by d is
//    d periods, so lost SYNCs still advance the cycle by the right amount; a SYNC whose counter
//    equals the last one is a duplicate and starts no new cycle.
//  - A SYNC without counter, or the first with a counter after one without, is one period.
//  - The cycle number wraps modulo 2^32: users compare cycles by unsigned difference.
//  - counter(): the SYNC counter s_k of the current cycle, what its cyclic frames are bound to
//    (protocol/e2e.hpp, "The cycle binding"); 0 when that SYNC had no counter.
#pragma once

#include <cstdint>

#include "dservo/protocol/nmt.hpp"

namespace dservo::buslink {

class SyncClock {
 public:
  // `overflow`: the SYNC producer's counter overflow value (0x1019), 2..240.
  explicit constexpr SyncClock(uint32_t overflow = protocol::sync::kMaxOverflow)
      : overflow_(overflow < protocol::sync::kMinOverflow ? protocol::sync::kMinOverflow
                                                          : overflow) {}

  struct Tick {
    bool new_cycle = false;  // false: a duplicated SYNC (not a new period)
    uint32_t cycle = 0;      // the current cycle after this SYNC
  };
  Tick on_sync(const protocol::sync::Sync& s) {
    if (!started_) {
      started_ = true;
      cycle_ = 0;
    } else {
      uint32_t delta = 1;
      if (s.has_counter && last_counter_ != 0) {
        delta = (s.counter + overflow_ - last_counter_) % overflow_;
        if (delta == 0) return Tick{false, cycle_};
      }
      cycle_ += delta;
    }
    last_counter_ = s.has_counter ? s.counter : 0;
    return Tick{true, cycle_};
  }

  bool started() const { return started_; }  // a SYNC has been seen
  uint32_t cycle() const { return cycle_; }
  uint8_t counter() const { return last_counter_; }  // s_k of the current cycle, 0: none

 private:
  uint32_t overflow_;
  bool started_ = false;
  uint8_t last_counter_ = 0;  // 0: the last SYNC had no counter (or none yet)
  uint32_t cycle_ = 0;
};

}  // namespace dservo::buslink
