// Monotonic time for the HAL: a 64-bit nanosecond counter that is allowed to wrap.
//
// Contract: TimeNs values are only ever compared through elapsed_ns()/time_reached(), which
// take the difference modulo 2^64 and read it as signed. That is correct as long as the two
// instants are less than 2^63 ns (292 years) apart, whatever their absolute values, so a
// clock that starts just below the wrap point (as the tests do) behaves like any other.
#pragma once

#include <atomic>
#include <cstdint>

namespace dservo::hal {

using TimeNs = std::uint64_t;

// later - earlier in ns, wrap-safe (see the file comment). Negative if `later` is earlier.
constexpr std::int64_t elapsed_ns(TimeNs later, TimeNs earlier) noexcept {
  const std::uint64_t d = later - earlier;  // modulo 2^64, well defined
  // Two's-complement reinterpretation without relying on implementation-defined conversion.
  return d <= static_cast<std::uint64_t>(INT64_MAX) ? static_cast<std::int64_t>(d)
                                                    : -static_cast<std::int64_t>(~d) - 1;
}

// t + delta_ns modulo 2^64 (delta may be negative).
constexpr TimeNs add_ns(TimeNs t, std::int64_t delta_ns) noexcept {
  return t + static_cast<std::uint64_t>(delta_ns);
}

// True once `now` is at or after `deadline`.
constexpr bool time_reached(TimeNs now, TimeNs deadline) noexcept {
  return elapsed_ns(now, deadline) >= 0;
}

// A clock one can wait on. Implementations: PosixClock (CLOCK_MONOTONIC) and ManualClock.
class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimeNs now_ns() noexcept = 0;
  // Blocks until now_ns() has reached deadline_ns (returns at once if it already has).
  virtual void sleep_until(TimeNs deadline_ns) noexcept = 0;
};

// CLOCK_MONOTONIC; sleep_until is clock_nanosleep(TIMER_ABSTIME), restarted after signals.
class PosixClock final : public Clock {
 public:
  TimeNs now_ns() noexcept override;
  void sleep_until(TimeNs deadline_ns) noexcept override;
};

// A clock that moves only when told to: for tests of anything time-driven. sleep_until()
// jumps the clock to the deadline and then adds the configured wake-up latency, which is how
// a test produces late wake-ups and overruns without depending on the machine's timing.
// Thread-safe (atomic); with several threads waiting, each sleep just moves time forward.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(TimeNs start_ns = 0) noexcept : now_(start_ns) {}
  TimeNs now_ns() noexcept override { return now_.load(std::memory_order_acquire); }
  void sleep_until(TimeNs deadline_ns) noexcept override;
  void set_ns(TimeNs t) noexcept { now_.store(t, std::memory_order_release); }
  void advance_ns(std::int64_t delta_ns) noexcept;
  // Added to every later sleep_until() wake-up (>= 0).
  void set_wake_latency_ns(std::int64_t latency_ns) noexcept {
    wake_latency_ns_.store(latency_ns < 0 ? 0 : latency_ns, std::memory_order_release);
  }

 private:
  std::atomic<TimeNs> now_;
  std::atomic<std::int64_t> wake_latency_ns_{0};
};

}  // namespace dservo::hal
