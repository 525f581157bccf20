#include "dservo/hal/clock.h"

namespace dservo::hal {

void ManualClock::sleep_until(TimeNs deadline_ns) noexcept {
  TimeNs now = now_.load(std::memory_order_acquire);
  for (;;) {
    // A deadline already passed returns at once, as clock_nanosleep does: no latency added.
    if (time_reached(now, deadline_ns)) return;
    const TimeNs target = add_ns(deadline_ns, wake_latency_ns_.load(std::memory_order_acquire));
    if (now_.compare_exchange_weak(now, target, std::memory_order_acq_rel)) return;
  }
}

void ManualClock::advance_ns(std::int64_t delta_ns) noexcept {
  now_.fetch_add(static_cast<std::uint64_t>(delta_ns), std::memory_order_acq_rel);
}

}  // namespace dservo::hal
