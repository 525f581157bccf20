// Real-time set-up (Linux leaf: sched_setscheduler, mlockall, sched_setaffinity).
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>

#include "dservo/hal/realtime.h"

namespace dservo::hal {

namespace {

std::string errno_text(int e) {
  return std::string(std::strerror(e));
}

// Touching the stack after mlockall makes its pages resident now rather than on the first
// deep call inside the loop.
void prefault_stack(std::size_t bytes) {
  constexpr std::size_t kChunk = 4096;
  unsigned char buf[kChunk];
  volatile unsigned char* p = buf;
  for (std::size_t i = 0; i < kChunk; i += 64) p[i] = 0;
  if (bytes > kChunk) prefault_stack(bytes - kChunk);
}

}  // namespace

std::string RtReport::summary() const {
  std::string s;
  for (const RtItemReport* item : {&fifo, &memory_lock, &affinity}) {
    if (!item->requested) continue;
    s += item->message;
    s += '\n';
  }
  if (s.empty()) s = "real-time set-up: nothing requested\n";
  return s;
}

RtReport setup_realtime(const RtConfig& config) {
  RtReport r;
  if (config.lock_memory) {
    r.memory_lock.requested = true;
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.memory_lock.message = "mlockall(MCL_CURRENT|MCL_FUTURE): ok";
      if (config.prefault_stack_bytes > 0) prefault_stack(config.prefault_stack_bytes);
    } else {
      const int e = errno;
      r.memory_lock.ok = false;
      r.memory_lock.error_number = e;
      r.memory_lock.message = "mlockall refused (" + errno_text(e) + ")";
      if (e == EPERM || e == ENOMEM) {
        r.memory_lock.message +=
            ": needs CAP_IPC_LOCK or a locked-memory limit large enough for the process "
            "(ulimit -l unlimited, or memlock in /etc/security/limits.conf)";
      }
    }
  }
  if (config.cpu_count > 0) {
    r.affinity.requested = true;
    cpu_set_t set;
    CPU_ZERO(&set);
    std::string list;
    bool bad = false;
    for (std::size_t i = 0; i < config.cpu_count && i < config.cpus.size(); ++i) {
      const int cpu = config.cpus[i];
      if (cpu < 0 || cpu >= CPU_SETSIZE) {
        bad = true;
        continue;
      }
      CPU_SET(static_cast<std::size_t>(cpu), &set);
      list += (list.empty() ? "" : ",") + std::to_string(cpu);
    }
    if (bad || list.empty()) {
      r.affinity.ok = false;
      r.affinity.error_number = EINVAL;
      r.affinity.message = "CPU affinity: invalid CPU number in the list";
    } else if (sched_setaffinity(0, sizeof(set), &set) == 0) {
      r.affinity.message = "CPU affinity {" + list + "}: ok";
    } else {
      const int e = errno;
      r.affinity.ok = false;
      r.affinity.error_number = e;
      r.affinity.message = "CPU affinity {" + list + "} refused (" + errno_text(e) + ")";
      if (e == EINVAL) {
        r.affinity.message +=
            ": none of these CPUs is online or allowed (see nproc, taskset -p $$)";
      }
    }
  }
  if (config.fifo_priority != 0) {
    r.fifo.requested = true;
    const int lo = sched_get_priority_min(SCHED_FIFO);
    const int hi = sched_get_priority_max(SCHED_FIFO);
    const std::string prio = std::to_string(config.fifo_priority);
    if (config.fifo_priority < lo || config.fifo_priority > hi) {
      r.fifo.ok = false;
      r.fifo.error_number = EINVAL;
      r.fifo.message = "SCHED_FIFO priority " + prio + " out of range " + std::to_string(lo) +
                       ".." + std::to_string(hi);
    } else {
      sched_param sp{};
      sp.sched_priority = config.fifo_priority;
      if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) {
        r.fifo.message = "SCHED_FIFO priority " + prio + ": ok";
      } else {
        const int e = errno;
        r.fifo.ok = false;
        r.fifo.error_number = e;
        r.fifo.message = "SCHED_FIFO priority " + prio + " refused (" + errno_text(e) + ")";
        if (e == EPERM) {
          rlimit rl{};
          getrlimit(RLIMIT_RTPRIO, &rl);
          r.fifo.message += ": needs CAP_SYS_NICE or an rtprio limit (ulimit -r, now " +
                            std::to_string(rl.rlim_cur) + ") of at least " + prio +
                            "; the loop runs at normal priority";
        }
      }
    }
  }
  return r;
}

bool parse_cpu_list(const std::string& text, RtConfig& config, std::string& error) {
  config.cpu_count = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find(',', pos);
    if (end == std::string::npos) end = text.size();
    const std::string item = text.substr(pos, end - pos);
    char* rest = nullptr;
    const long a = std::strtol(item.c_str(), &rest, 10);
    long b = a;
    if (rest == item.c_str()) {
      error = "bad CPU list '" + text + "' (expected e.g. 0,2-3)";
      return false;
    }
    if (*rest == '-') {
      const char* start = rest + 1;
      b = std::strtol(start, &rest, 10);
      if (rest == start) {
        error = "bad CPU range '" + item + "'";
        return false;
      }
    }
    if (*rest != '\0' || a < 0 || b < a || b >= CPU_SETSIZE) {
      error = "bad CPU list item '" + item + "'";
      return false;
    }
    for (long c = a; c <= b; ++c) {
      if (config.cpu_count == config.cpus.size()) {
        error = "too many CPUs in '" + text + "' (at most 16)";
        return false;
      }
      config.cpus[config.cpu_count++] = static_cast<int>(c);
    }
    pos = end + 1;
  }
  if (config.cpu_count == 0) {
    error = "empty CPU list";
    return false;
  }
  return true;
}

}  // namespace dservo::hal
