// What the process asks of a running loop: stop (SIGINT/SIGTERM), clear a latched fault
// (SIGUSR1), and how many cycles to run at most.
#pragma once

#include <atomic>
#include <cstdint>

namespace dservo::app {

// Why a runner's loop ended: stopped (SIGINT/SIGTERM), the --cycles count, or a loss the joint
// faulted on (no SYNC for sync_lost periods of the wall clock; the bus went away).
enum class RunEnd : uint8_t { kStopped, kCycles, kSyncLost, kBusLost };
inline const char* to_string(RunEnd e) {
  switch (e) {
    case RunEnd::kStopped:
      return "stopped";
    case RunEnd::kCycles:
      return "cycles";
    case RunEnd::kSyncLost:
      return "sync_lost";
    case RunEnd::kBusLost:
      return "bus_lost";
  }
  return "?";
}
inline bool is_loss(RunEnd e) {
  return e == RunEnd::kSyncLost || e == RunEnd::kBusLost;
}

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
