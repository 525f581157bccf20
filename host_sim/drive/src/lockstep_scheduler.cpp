#include "schedulers.hpp"

namespace dservo::sim {

void run_lockstep(Schedule& s, double cycle_deadline_ms) {
  s.recorder.begin_cycles();
  const auto deadline_ns = static_cast<std::int64_t>(cycle_deadline_ms * 1e6);
  while (s.core.cycle() < s.cycles && s.stop == 0 && !s.port.lost()) {
    s.port.send(s.core.begin_cycle());
    const hal::TimeNs start = s.clock.now_ns();
    for (;;) {
      if (s.core.cycle_complete() || s.stop != 0 || s.port.lost()) break;
      const std::int64_t left = deadline_ns - hal::elapsed_ns(s.clock.now_ns(), start);
      if (left <= 0) break;
      s.port.receive_one(left < kMaxReceiveWait_ns ? left : kMaxReceiveWait_ns);
    }
    if (s.stop != 0) break;  // the interrupted cycle is not advanced
    for (std::size_t k = 0; k < s.core.drive_count(); ++k) {
      if (!s.core.cycle_ended(k)) ++s.summary.joints[k].missed_cycles;
    }
    finish_cycle(s);
  }
}

}  // namespace dservo::sim
