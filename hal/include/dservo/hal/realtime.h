// Real-time set-up of a process, as one explicit call: SCHED_FIFO priority, locked memory and
// CPU affinity, each optional. Nothing aborts: each request reports whether it worked and, if
// not, why and what to do. A slow-path call (it allocates its messages).
#pragma once

#include <array>
#include <cstddef>
#include <string>

namespace dservo::hal {

struct RtConfig {
  int fifo_priority = 0;                 // 1..99 requests SCHED_FIFO; 0 leaves the scheduler alone
  bool lock_memory = false;              // mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_stack_bytes = 0;  // touch this much stack after locking (no page faults)
  std::array<int, 16> cpus{};            // CPUs to run on (the first cpu_count entries)
  std::size_t cpu_count = 0;             // 0 leaves the affinity alone
};

struct RtItemReport {
  bool requested = false;
  bool ok = true;        // true if not requested
  int error_number = 0;  // errno of the refusal
  std::string message;   // "SCHED_FIFO priority 80: ok" or the reason and the remedy
};

struct RtReport {
  RtItemReport fifo;
  RtItemReport memory_lock;
  RtItemReport affinity;
  bool all_ok() const noexcept { return fifo.ok && memory_lock.ok && affinity.ok; }
  // One line per requested item.
  std::string summary() const;
};

RtReport setup_realtime(const RtConfig& config);

// Parses "0,2-3" into config.cpus/cpu_count; false (and a message) on a bad list.
bool parse_cpu_list(const std::string& text, RtConfig& config, std::string& error);

}  // namespace dservo::hal
