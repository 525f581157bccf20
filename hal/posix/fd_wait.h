// Waiting on a file descriptor with an explicit HAL timeout (POSIX leaf, shared by the
// socketcan and loopback backends). Private to hal/.
#pragma once

#include <poll.h>

#include "dservo/hal/can.h"

namespace dservo::hal::detail {

// A deadline for a Timeout, taken once at the start of a call so that retries (EINTR, frames
// dropped by a filter) do not extend the wait.
struct Deadline {
  explicit Deadline(Timeout timeout) noexcept;
  Timeout timeout;
  TimeNs at_ns = 0;
  // Time left as a Timeout (forever stays forever; 0 once passed).
  Timeout remaining() const noexcept;
};

// ppoll() for `events` until the deadline. Returns Status::ok when ready (revents set),
// Status::timeout, or Status::io_error (errno kept).
Status wait_fd(int fd, short events, const Deadline& deadline, short& revents) noexcept;

TimeNs monotonic_now_ns() noexcept;

}  // namespace dservo::hal::detail
