// A node on the loopback bus (Linux leaf): one SOCK_SEQPACKET connection to the broker.
//
// Batching: receive() reads up to kRxBatch records with one recvmmsg and serves the next calls
// from them. On a broker in virtual time (lockstep), the node also
//  * reports when it blocks: before receive() waits for more, a wait record says how many
//    frames the node has read in all (the broker's bus waits for every node's report before it
//    arbitrates the next wave: VirtualTimeBus), and
//  * holds what it sends until then: frames sent while the node reacts go out together with
//    that report in one sendmmsg (or at a receive() that polls and finds nothing, when kTxHold
//    frames are held, at a send() once the oldest has waited kHoldMaxNs of wall time, at
//    set_filters() and at close). On virtual time nothing is lost by the wait: the bus does
//    not move before the report anyway.
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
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

// Connects and says hello; -1 and a message on failure. ack_flags: the broker's kAck* bits.
int connect_broker(const std::string& name, std::uint32_t hello_flags, int wait_ms,
                   std::string& error, Status& status, std::uint32_t& ack_flags) {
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
      std::size_t got = 0;
      if (::send(fd, hello, sizeof(hello), MSG_NOSIGNAL) == static_cast<ssize_t>(sizeof(hello)) &&
          (got = await_record(fd, wire::kHelloAck, ack, sizeof(ack), Timeout::from_ms(2000))) ==
              wire::kHelloAckSize) {
        std::memcpy(&ack_flags, ack + wire::kHeaderSize + 12, 4);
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
  static constexpr std::size_t kRxBatch = 32;
  static constexpr std::size_t kTxHold = 32;
  static constexpr std::int64_t kHoldMaxNs = 10'000'000;
  // How long a flush of held frames may wait for room in the socket.
  static constexpr Timeout kFlushTimeout = Timeout::from_ms(100);

  LoopbackNode(int fd, std::string name, const CanBusOptions& options, bool virtual_time)
      : fd_(fd), name_(std::move(name)), options_(options), virtual_time_(virtual_time) {
    const int rcvbuf = 1 << 20;
    (void)setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    for (std::size_t i = 0; i < kRxBatch; ++i) {
      rx_iov_[i] = iovec{rx_[i].data(), rx_[i].size()};
      rx_msg_[i].msg_hdr.msg_iov = &rx_iov_[i];
      rx_msg_[i].msg_hdr.msg_iovlen = 1;
    }
  }
  ~LoopbackNode() override {
    if (tx_count_ > 0 && state_ != CanBusState::stopped) {
      (void)flush_tx(detail::Deadline(kFlushTimeout));
    }
    ::close(fd_);
  }

  Status send(const CanFrame& frame, Timeout timeout) noexcept override {
    const Status s = check_frame(frame, options_.fd);
    if (s != Status::ok) {
      ++counters_.tx_rejected;
      return s;
    }
    if (state_ == CanBusState::stopped) return Status::disconnected;
    CanFrame f = frame;
    f.timestamp_ns = 0;
    if (virtual_time_) {
      const TimeNs now = detail::monotonic_now_ns();
      if (tx_count_ > 0 && elapsed_ns(now, tx_first_ns_) > kHoldMaxNs) {
        const Status st = flush_tx(detail::Deadline(timeout));
        if (st != Status::ok) return st;
      }
      if (tx_count_ == kTxHold) {
        const Status st = flush_tx(detail::Deadline(timeout));
        if (st != Status::ok) return st;
      }
      if (tx_count_ == 0) tx_first_ns_ = now;
      tx_size_[tx_count_] =
          static_cast<std::uint16_t>(wire::encode_frame(f, tx_[tx_count_].data()));
      ++tx_count_;
      sent_since_wait_ = true;
      return Status::ok;
    }
    std::uint8_t buf[wire::kMaxFrameRecord];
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
    for (;;) {
      if (take_buffered(frame)) return Status::ok;
      // A read that came back short emptied the socket; the broker writes a wave of frames at
      // once, so then the socket is most likely still empty: straight to the wait (which
      // returns at once if not). Polling (no_wait) reads again.
      if (!drained_ || timeout.is_no_wait()) {
        const Status r = refill();
        if (r == Status::ok) continue;
        if (r != Status::timeout) return r;
        if (timeout.is_no_wait()) {
          // Not blocking: the caller may still react, so no report; what it sent goes.
          if (tx_count_ > 0) (void)flush_tx(detail::Deadline(kFlushTimeout));
          return Status::timeout;
        }
      }
      if (virtual_time_ && (consumed_ != reported_ || sent_since_wait_)) {
        const Status w = report_wait();
        if (w != Status::ok) return w;
      }
      short rev = 0;
      const Status w = detail::wait_fd(fd_, POLLIN, deadline, rev);
      if (w != Status::ok) return w;
      drained_ = false;
    }
  }

  Status set_filters(const CanFilterTable& filters) noexcept override {
    if (tx_count_ > 0) (void)flush_tx(detail::Deadline(kFlushTimeout));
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
  using Record = std::array<std::uint8_t, wire::kMaxRecord + 16>;

  // The next accepted frame from the records already read; false when they are used up.
  bool take_buffered(CanFrame& frame) noexcept {
    while (rx_next_ < rx_count_) {
      const std::size_t i = rx_next_++;
      const std::uint8_t* buf = rx_[i].data();
      const std::size_t size = rx_len_[i];
      const std::uint8_t type = wire::check_header(buf, size);
      if (type == wire::kHelloAck || type == wire::kStatsReply) continue;  // not bus traffic
      ++consumed_;  // every frame record the broker handed over, taken or not
      CanFrame f;
      if (type != wire::kFrame || !wire::decode_frame(buf, size, f) ||
          ((f.flags & kCanFlagFdf) != 0 && !options_.fd)) {
        ++counters_.rx_rejected;
        continue;
      }
      if (!filters_.accepts(f)) continue;
      frame = f;
      return true;
    }
    return false;
  }

  // Reads what is queued (no waiting): ok if records came, timeout if none, disconnected.
  Status refill() noexcept {
    rx_count_ = rx_next_ = 0;
    for (;;) {
      const int n = ::recvmmsg(fd_, rx_msg_.data(), kRxBatch, MSG_DONTWAIT, nullptr);
      if (n > 0) {
        // A zero-length message is the end of the stream: keep what came before it; the
        // next refill meets the end again.
        std::size_t got = 0;
        while (got < static_cast<std::size_t>(n) && rx_msg_[got].msg_len > 0) {
          rx_len_[got] = rx_msg_[got].msg_len;
          ++got;
        }
        rx_count_ = got;
        drained_ = static_cast<std::size_t>(n) < kRxBatch;
        if (got > 0) return Status::ok;
      } else if (n < 0 && errno == EINTR) {
        continue;
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        drained_ = true;
        return Status::timeout;
      }
      state_ = CanBusState::stopped;
      return Status::disconnected;
    }
  }

  // Held frames and a wait record, in one sendmmsg.
  Status report_wait() noexcept {
    const std::uint64_t consumed = consumed_;
    tx_size_[tx_count_] =
        static_cast<std::uint16_t>(wire::encode_wait(consumed, tx_[tx_count_].data()));
    ++tx_count_;
    const Status s = flush_tx(detail::Deadline(kFlushTimeout));
    if (s == Status::ok) {
      reported_ = consumed;
      sent_since_wait_ = false;
    }
    return s;
  }

  Status flush_tx(const detail::Deadline& deadline) noexcept {
    std::array<mmsghdr, kTxHold + 1> msgs{};
    std::array<iovec, kTxHold + 1> iovs{};
    for (std::size_t i = 0; i < tx_count_; ++i) {
      iovs[i] = iovec{tx_[i].data(), tx_size_[i]};
      msgs[i].msg_hdr.msg_iov = &iovs[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
    }
    std::size_t sent = 0;
    while (sent < tx_count_) {
      const int n = ::sendmmsg(fd_, msgs.data() + sent, static_cast<unsigned>(tx_count_ - sent),
                               MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n > 0) {
        sent += static_cast<std::size_t>(n);
        continue;
      }
      const int e = n < 0 ? errno : EIO;
      if (e == EINTR) continue;
      if (e == EAGAIN || e == EWOULDBLOCK) {
        short rev = 0;
        const Status w = detail::wait_fd(fd_, POLLOUT, deadline, rev);
        if (w == Status::ok) continue;
        // Keep what did not go (in order) for the next try.
        std::memmove(tx_.data(), tx_.data() + sent, (tx_count_ - sent) * sizeof(Record));
        std::memmove(tx_size_.data(), tx_size_.data() + sent,
                     (tx_count_ - sent) * sizeof(std::uint16_t));
        tx_count_ -= sent;
        return w;
      }
      state_ = CanBusState::stopped;
      tx_count_ = 0;
      return Status::disconnected;
    }
    tx_count_ = 0;
    return Status::ok;
  }

  int fd_;
  std::string name_;
  CanBusOptions options_;
  bool virtual_time_;
  CanFilterTable filters_;
  CanBusState state_ = CanBusState::error_active;
  CanErrorCounters counters_;
  // receive batch
  std::array<Record, kRxBatch> rx_{};
  std::array<std::size_t, kRxBatch> rx_len_{};
  std::array<iovec, kRxBatch> rx_iov_{};
  std::array<mmsghdr, kRxBatch> rx_msg_{};
  std::size_t rx_count_ = 0, rx_next_ = 0;
  bool drained_ = false;  // the last read found the socket empty after what it took
  // virtual time
  std::uint64_t consumed_ = 0;  // frame records read from the broker in all
  std::uint64_t reported_ = 0;  // consumed_ at the last wait report (the broker starts at 0)
  bool sent_since_wait_ = false;
  std::array<Record, kTxHold + 1> tx_{};  // held frames, plus room for the wait record
  std::array<std::uint16_t, kTxHold + 1> tx_size_{};
  std::size_t tx_count_ = 0;
  TimeNs tx_first_ns_ = 0;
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
  std::uint32_t ack = 0;
  const int fd = connect_broker(name, flags, wait_ms, error, status, ack);
  if (fd < 0) {
    r.status = status;
    r.error = "loopback:" + name + ": " + error;
    return r;
  }
  r.bus = std::make_unique<LoopbackNode>(fd, "loopback:" + name, options,
                                         (ack & wire::kAckVirtualTime) != 0);
  return r;
}

Status query_loopback_stats(const std::string& name, BusStats& out, Timeout timeout) noexcept {
  if (!loopback_name_valid(name)) return Status::invalid_argument;
  std::string error;
  Status status = Status::ok;
  std::uint32_t ack = 0;
  const int fd = connect_broker(name, wire::kHelloMonitor, 0, error, status, ack);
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
