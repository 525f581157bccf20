#include <cmath>

#include "dservo/hal/periodic_timer.h"
#include "schedulers.hpp"

namespace dservo::sim {

void run_realtime(Schedule& s) {
  s.recorder.begin_cycles();
  const auto period_us = static_cast<std::int64_t>(std::llround(s.period_s * 1e6));
  hal::PeriodicTimer timer(s.clock, period_us * 1000);
  timer.start_at(s.clock.now_ns());
  bool open_cycle = false;
  for (;;) {
    const hal::TimerTick tick = timer.wait();
    s.summary.deadline_misses += tick.missed;
    if (open_cycle) {
      // Close the cycle begun at the previous SYNC with the newest commands.
      for (std::size_t k = 0; k < s.core.drive_count(); ++k) {
        if (!s.core.cycle_ended(k)) ++s.summary.joints[k].late_commands;
      }
      finish_cycle(s);
      open_cycle = false;
    }
    if (s.core.cycle() >= s.cycles || s.stop != 0 || s.port.lost()) break;
    s.port.send(s.core.begin_cycle());
    open_cycle = true;
    for (;;) {
      const std::int64_t left = hal::elapsed_ns(timer.next_deadline_ns(), s.clock.now_ns());
      if (left <= 0 || s.stop != 0 || s.port.lost()) break;
      s.port.receive_one(left < kMaxReceiveWait_ns ? left : kMaxReceiveWait_ns);
    }
  }
}

}  // namespace dservo::sim
