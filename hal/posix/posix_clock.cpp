// CLOCK_MONOTONIC clock and absolute sleeps (POSIX leaf).
#include <cerrno>
#include <ctime>

#include "dservo/hal/clock.h"

namespace dservo::hal {

namespace {
constexpr std::uint64_t kNsPerS = 1000000000u;
}

TimeNs PosixClock::now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * kNsPerS + static_cast<std::uint64_t>(ts.tv_nsec);
}

void PosixClock::sleep_until(TimeNs deadline_ns) noexcept {
  // CLOCK_MONOTONIC starts near boot and would need centuries to reach 2^63 ns, so the
  // conversion to timespec is exact for every deadline this clock hands out.
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(deadline_ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(deadline_ns % kNsPerS);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace dservo::hal
