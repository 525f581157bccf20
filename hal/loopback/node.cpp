// A node on the loopback bus (Linux leaf): one SOCK_SEQPACKET connection to the broker.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "../posix/fd_wait.h"
#include "dservo/hal/loopback.h"
#include "wire.h"

namespace dservo::hal {

namespace {

// Waits for one record of `type` (others are skipped); returns its size or 0.
std::size_t await_record(int fd, std::uint8_t type, std::uint8_t* buf, std::size_t cap,
                         Timeout timeout) {
  const detail::Deadline deadline(timeout);
  for (;;) {
    const ssize_t n = ::recv(fd, buf, cap, MSG_DONTWAIT);
    if (n > 0) {
      if (wire::check_header(buf, static_cast<std::size_t>(n)) == type) {
        return static_cast<std::size_t>(n);
      }
      continue;
    }
    if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) return 0;
    short rev = 0;
    if (detail::wait_fd(fd, POLLIN, deadline, rev) != Status::ok) return 0;
  }
}

// Connects and says hello; -1 and a message on failure.
int connect_broker(const std::string& name, std::uint32_t hello_flags, int wait_ms,
                   std::string& error, Status& status) {
  sockaddr_un addr{};
  const std::size_t len = wire::make_address(name, &addr);
  const TimeNs give_up = add_ns(detail::monotonic_now_ns(), std::int64_t{wait_ms} * 1000000);
  for (;;) {
    const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0);
    if (fd < 0) {
      error = "socket(AF_UNIX) failed: " + std::string(std::strerror(errno));
      status = Status::io_error;
      return -1;
    }
    if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), static_cast<socklen_t>(len)) == 0) {
      std::uint8_t hello[wire::kHeaderSize + 4];
      wire::put_header(hello, sizeof(hello), wire::kHello);
      std::memcpy(hello + wire::kHeaderSize, &hello_flags, 4);
      std::uint8_t ack[wire::kMaxRecord];
      if (::send(fd, hello, sizeof(hello), MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof(hello)) &&
          await_record(fd, wire::kHelloAck, ack, sizeof(ack), Timeout::from_ms(2000)) > 0) {
        return fd;
      }
      ::close(fd);
      error = "the broker of loopback bus '" + name +
              "' did not answer (is it a dservo-canbus of the same version?)";
      status = Status::io_error;
      return -1;
    }
    const int e = errno;
    ::close(fd);
    if ((e == ECONNREFUSED || e == ENOENT) && !time_reached(detail::monotonic_now_ns(), give_up)) {
      timespec ts{0, 10000000};  // the broker may be starting: retry every 10 ms
      nanosleep(&ts, nullptr);
      continue;
    }
    if (e == ECONNREFUSED || e == ENOENT) {
      error = "no loopback bus '" + name +
              "': no dservo-canbus is serving it. Start one with `dservo-canbus " + name +
              " &` (add wait_ms=N to the spec to wait for it)";
      status = Status::no_device;
    } else {
      error = "connect to loopback bus '" + name + "' failed: " + std::strerror(e);
      status = Status::io_error;
    }
    return -1;
  }
}

class LoopbackNode final : public CanBus {
 public:
  LoopbackNode(int fd, std::string name, const CanBusOptions& options)
      : fd_(fd), name_(std::move(name)), options_(options) {
    // Non-blocking from here on: every wait goes through ppoll with the caller's timeout.
    const int rcvbuf = 1 << 20;
    (void)setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
  }
  ~LoopbackNode() override { ::close(fd_); }

  Status send(const CanFrame& frame, Timeout timeout) noexcept override {
    const Status s = check_frame(frame, options_.fd);
    if (s != Status::ok) {
      ++counters_.tx_rejected;
      return s;
    }
    if (state_ == CanBusState::stopped) return Status::disconnected;
    std::uint8_t buf[wire::kMaxFrameRecord];
    CanFrame f = frame;
    f.timestamp_ns = 0;
    const std::size_t size = wire::encode_frame(f, buf);
    const detail::Deadline deadline(timeout);
    for (;;) {
      const ssize_t n = ::send(fd_, buf, size, MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n == static_cast<ssize_t>(size)) return Status::ok;
      const int e = n < 0 ? errno : EIO;
      if (e == EINTR) continue;
      if (e == EAGAIN || e == EWOULDBLOCK) {
        short rev = 0;
        const Status w = detail::wait_fd(fd_, POLLOUT, deadline, rev);
        if (w != Status::ok) return w;
        continue;
      }
      state_ = CanBusState::stopped;
      return Status::disconnected;
    }
  }

  Status receive(CanFrame& frame, Timeout timeout) noexcept override {
    if (state_ == CanBusState::stopped) return Status::disconnected;
    const detail::Deadline deadline(timeout);
    std::uint8_t buf[wire::kMaxRecord + 16];
    for (;;) {
      const ssize_t n = ::recv(fd_, buf, sizeof(buf), MSG_DONTWAIT);
      if (n > 0) {
        const auto size = static_cast<std::size_t>(n);
        CanFrame f;
        if (wire::check_header(buf, size) != wire::kFrame || !wire::decode_frame(buf, size, f) ||
            ((f.flags & kCanFlagFdf) != 0 && !options_.fd)) {
          ++counters_.rx_rejected;
          continue;
        }
        if (!filters_.accepts(f)) continue;
        frame = f;
        return Status::ok;
      }
      const int e = n == 0 ? EPIPE : errno;
      if (e == EINTR) continue;
      if (e == EAGAIN || e == EWOULDBLOCK) {
        short rev = 0;
        const Status w = detail::wait_fd(fd_, POLLIN, deadline, rev);
        if (w != Status::ok) return w;
        continue;
      }
      state_ = CanBusState::stopped;
      return Status::disconnected;
    }
  }

  Status set_filters(const CanFilterTable& filters) noexcept override {
    filters_ = filters;
    // Tell the broker too, so it does not wake this node for frames the table drops.
    std::uint8_t buf[wire::kMaxFiltersRecord];
    const std::size_t size = wire::encode_filters(filters, buf);
    const ssize_t n = ::send(fd_, buf, size, MSG_NOSIGNAL);
    return n == static_cast<ssize_t>(size) ? Status::ok : Status::io_error;
  }
  CanBusState state() const noexcept override { return state_; }
  CanErrorCounters counters() const noexcept override { return counters_; }
  bool fd_enabled() const noexcept override { return options_.fd; }
  const char* name() const noexcept override { return name_.c_str(); }

 private:
  int fd_;
  std::string name_;
  CanBusOptions options_;
  CanFilterTable filters_;
  CanBusState state_ = CanBusState::error_active;
  CanErrorCounters counters_;
};

}  // namespace

OpenResult open_loopback(const std::string& name, const CanBusOptions& options, int wait_ms) {
  OpenResult r;
  if (!loopback_name_valid(name)) {
    r.status = Status::invalid_argument;
    r.error = "loopback:" + name + ": bad bus name (use 1..64 of [A-Za-z0-9._-])";
    return r;
  }
  std::uint32_t flags = 0;
  if (options.receive_own) flags |= wire::kHelloOwn;
  if (options.fd) flags |= wire::kHelloFd;
  std::string error;
  Status status = Status::ok;
  const int fd = connect_broker(name, flags, wait_ms, error, status);
  if (fd < 0) {
    r.status = status;
    r.error = "loopback:" + name + ": " + error;
    return r;
  }
  r.bus = std::make_unique<LoopbackNode>(fd, "loopback:" + name, options);
  return r;
}

Status query_loopback_stats(const std::string& name, BusStats& out, Timeout timeout) noexcept {
  if (!loopback_name_valid(name)) return Status::invalid_argument;
  std::string error;
  Status status = Status::ok;
  const int fd = connect_broker(name, wire::kHelloMonitor, 0, error, status);
  if (fd < 0) return status;
  std::uint8_t req[wire::kHeaderSize];
  wire::put_header(req, sizeof(req), wire::kStatsRequest);
  std::uint8_t buf[wire::kMaxRecord + 16];
  Status result = Status::io_error;
  if (::send(fd, req, sizeof(req), MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof(req))) {
    const std::size_t n = await_record(fd, wire::kStatsReply, buf, sizeof(buf), timeout);
    result = n > 0 && wire::decode_stats(buf, n, out) ? Status::ok : Status::timeout;
  }
  ::close(fd);
  return result;
}

}  // namespace dservo::hal
