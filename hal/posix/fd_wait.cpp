#include "fd_wait.h"

#include <cerrno>
#include <ctime>

namespace dservo::hal::detail {

TimeNs monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1000000000u + static_cast<TimeNs>(ts.tv_nsec);
}

Deadline::Deadline(Timeout t) noexcept : timeout(t) {
  if (!t.is_forever() && !t.is_no_wait()) at_ns = add_ns(monotonic_now_ns(), t.ns);
}

Timeout Deadline::remaining() const noexcept {
  if (timeout.is_forever() || timeout.is_no_wait()) return timeout;
  const std::int64_t left = elapsed_ns(at_ns, monotonic_now_ns());
  return Timeout::from_ns(left > 0 ? left : 0);
}

Status wait_fd(int fd, short events, const Deadline& deadline, short& revents) noexcept {
  for (;;) {
    pollfd p{fd, events, 0};
    const Timeout left = deadline.remaining();
    timespec ts{};
    timespec* tsp = nullptr;
    if (!left.is_forever()) {
      ts.tv_sec = static_cast<time_t>(left.ns / 1000000000);
      ts.tv_nsec = static_cast<long>(left.ns % 1000000000);
      tsp = &ts;
    }
    const int n = ppoll(&p, 1, tsp, nullptr);
    if (n > 0) {
      revents = p.revents;
      return Status::ok;
    }
    if (n == 0) return Status::timeout;
    if (errno != EINTR) return Status::io_error;
  }
}

}  // namespace dservo::hal::detail
