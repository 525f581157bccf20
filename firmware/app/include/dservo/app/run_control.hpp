// What the process asks of a running loop: stop (SIGINT/SIGTERM), clear a latched fault
// (SIGUSR1), and how many cycles to run at most.
#pragma once

#include <atomic>
#include <cstdint>

namespace dservo::app {

struct RunControl {
  const std::atomic<bool>* stop = nullptr;   // set: leave the loop
  std::atomic<bool>* fault_reset = nullptr;  // set: the next step clears a latched fault
  long max_cycles = -1;                      // < 0: until stopped

  bool stopped() const { return stop != nullptr && stop->load(); }
  bool take_fault_reset() const { return fault_reset != nullptr && fault_reset->exchange(false); }
  bool cycles_done(uint64_t steps) const {
    return max_cycles >= 0 && steps >= static_cast<uint64_t>(max_cycles);
  }
};

}  // namespace dservo::app
