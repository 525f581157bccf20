// The loopback bus broker: one poll loop over non-blocking SOCK_SEQPACKET Unix sockets
// (Linux leaf: abstract namespace, ppoll).
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <mutex>
#include <vector>

#include "../posix/fd_wait.h"
#include "dservo/hal/loopback.h"
#include "wire.h"

namespace dservo::hal {

namespace wire {
std::size_t make_address(const std::string& name, void* out) {
  auto* addr = static_cast<sockaddr_un*>(out);
  std::memset(addr, 0, sizeof(*addr));
  addr->sun_family = AF_UNIX;
  const std::string path = "dservo-canbus." + name;
  std::memcpy(addr->sun_path + 1, path.data(), path.size());  // sun_path[0] = 0: abstract
  return offsetof(sockaddr_un, sun_path) + 1 + path.size();
}
}  // namespace wire

bool loopback_name_valid(const std::string& name) noexcept {
  if (name.empty() || name.size() > 64) return false;
  for (const char c : name) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string format_stats(const BusStats& s, const TimingConfig& timing) {
  const double secs = static_cast<double>(s.elapsed_ns) * 1e-9;
  const double load_bps = secs > 0 ? static_cast<double>(s.bits_on_bus) / secs : 0.0;
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "frames_in=%llu on_bus=%llu deliveries=%llu bits=%llu elapsed_s=%.3f "
                "load_bit_s=%.0f (%.1f%% of %u bit/s) rejected=%llu queue_overflow=%llu "
                "receiver_overflow=%llu injected drop=%llu corrupt=%llu duplicate=%llu "
                "delay=%llu",
                static_cast<unsigned long long>(s.frames_in),
                static_cast<unsigned long long>(s.frames_on_bus),
                static_cast<unsigned long long>(s.deliveries),
                static_cast<unsigned long long>(s.bits_on_bus), secs, load_bps,
                timing.nominal_bitrate ? 100.0 * load_bps / timing.nominal_bitrate : 0.0,
                timing.nominal_bitrate, static_cast<unsigned long long>(s.rejected),
                static_cast<unsigned long long>(s.queue_overflow),
                static_cast<unsigned long long>(s.receiver_overflow),
                static_cast<unsigned long long>(s.injected[0]),
                static_cast<unsigned long long>(s.injected[1]),
                static_cast<unsigned long long>(s.injected[2]),
                static_cast<unsigned long long>(s.injected[3]));
  return buf;
}

struct LoopbackBroker::Impl {
  struct Client {
    int fd = -1;
    int tag = 0;
    bool hello = false;
    bool own = false;
    bool fd_frames = false;
    bool monitor = false;
    // The node's acceptance filters, applied here so that a node is not woken for frames it
    // would throw away (the node applies them again: same semantics either way).
    CanFilterTable filters;
  };
  static constexpr std::size_t kMaxClients = 64;
  static constexpr std::size_t kDeliveryBatch = 256;
  static constexpr std::size_t kReadBatch = 1024;
  struct Record {
    std::int64_t kernel_ns = 0;  // when the kernel queued it (CLOCK_REALTIME)
    std::uint64_t arrival = 0;
    std::size_t slot = 0;
    int tag = 0;
    std::size_t size = 0;
    std::uint8_t buf[wire::kMaxRecord + 16];
  };

  explicit Impl(const BrokerConfig& c) : config(c), model(c.model) {}
  ~Impl() {
    for (Client& c : clients) {
      if (c.fd >= 0) ::close(c.fd);
    }
    if (listen_fd >= 0) ::close(listen_fd);
    if (wake[0] >= 0) ::close(wake[0]);
    if (wake[1] >= 0) ::close(wake[1]);
  }

  BusStats merged() const {
    BusStats s = model.stats();
    s.rejected = rejected;
    s.deliveries = deliveries;
    s.receiver_overflow = receiver_overflow;
    s.elapsed_ns = static_cast<std::uint64_t>(elapsed_ns(detail::monotonic_now_ns(), start_ns));
    s.nodes = 0;  // frame-carrying nodes only: statistics monitors do not count
    for (const Client& c : clients) {
      if (c.fd >= 0 && c.hello && !c.monitor) ++s.nodes;
    }
    return s;
  }

  void drop_client(Client& c) {
    ::close(c.fd);
    c = Client{};
    --nodes;
    if (nodes == 0) last_left_ns = detail::monotonic_now_ns();
    if (config.verbose) std::fprintf(stderr, "dservo-canbus %s: node left\n", config.name.c_str());
  }

  void handle(Client& c, const std::uint8_t* buf, std::size_t n, TimeNs now) {
    const std::uint8_t type = wire::check_header(buf, n);
    if (type == wire::kFrame && c.hello && !c.monitor) {
      CanFrame f;
      if (!wire::decode_frame(buf, n, f) || ((f.flags & kCanFlagFdf) != 0 && !c.fd_frames)) {
        ++rejected;
        return;
      }
      model.submit(f, c.tag, now);
      return;
    }
    if (type == wire::kHello && n == wire::kHeaderSize + 4) {
      std::uint32_t flags = 0;
      std::memcpy(&flags, buf + wire::kHeaderSize, 4);
      c.hello = true;
      c.own = (flags & wire::kHelloOwn) != 0;
      c.fd_frames = (flags & wire::kHelloFd) != 0;
      c.monitor = (flags & wire::kHelloMonitor) != 0;
      std::uint8_t ack[wire::kHeaderSize + 12];
      wire::put_header(ack, sizeof(ack), wire::kHelloAck);
      const std::uint32_t v[3] = {config.model.timing.enabled ? 1u : 0u,
                                  config.model.timing.nominal_bitrate,
                                  config.model.timing.data_bitrate};
      std::memcpy(ack + wire::kHeaderSize, v, sizeof(v));
      (void)::send(c.fd, ack, sizeof(ack), MSG_DONTWAIT | MSG_NOSIGNAL);
      return;
    }
    if (type == wire::kFilters && c.hello) {
      if (!wire::decode_filters(buf, n, c.filters)) ++rejected;
      return;
    }
    if (type == wire::kStatsRequest && n == wire::kHeaderSize) {
      std::uint8_t out[wire::kStatsRecord];
      wire::encode_stats(merged(), out);
      (void)::send(c.fd, out, sizeof(out), MSG_DONTWAIT | MSG_NOSIGNAL);
      return;
    }
    ++rejected;
  }

  void fan_out(const BusDelivery& d) {
    std::uint8_t buf[wire::kMaxFrameRecord];
    CanFrame f = d.frame;
    f.timestamp_ns = d.on_bus_ns;
    const std::size_t size = wire::encode_frame(f, buf);
    const bool is_fd = (f.flags & kCanFlagFdf) != 0;
    for (Client& c : clients) {
      if (c.fd < 0 || !c.hello || c.monitor) continue;
      if (c.tag == d.source && !c.own) continue;
      if (is_fd && !c.fd_frames) continue;
      if (!c.filters.accepts(f)) continue;
      const ssize_t n = ::send(c.fd, buf, size, MSG_DONTWAIT | MSG_NOSIGNAL);
      if (n == static_cast<ssize_t>(size)) {
        ++deliveries;
      } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) {
        ++receiver_overflow;  // the node does not keep up: like a full socket receive queue
      } else {
        drop_client(c);
      }
    }
  }

  BrokerConfig config;
  BusModel model;
  int listen_fd = -1;
  int wake[2] = {-1, -1};
  std::atomic<bool> stopping{false};
  std::vector<Client> clients = std::vector<Client>(kMaxClients);
  std::vector<BusDelivery> batch = std::vector<BusDelivery>(kDeliveryBatch);
  std::vector<Record> records = std::vector<Record>(kReadBatch);
  std::vector<Record> spare = std::vector<Record>(kReadBatch);
  std::vector<std::size_t> order = std::vector<std::size_t>(kReadBatch);
  std::size_t carry = 0;  // records read but kept for the next pass
  std::uint64_t arrivals = 0;
  std::size_t batch_count = 0;
  std::int64_t read_realtime_ns = 0;
  int next_tag = 1;
  std::uint32_t nodes = 0;
  bool had_node = false;
  TimeNs last_left_ns = 0;
  TimeNs start_ns = detail::monotonic_now_ns();
  std::uint64_t rejected = 0, deliveries = 0, receiver_overflow = 0;
  mutable std::mutex snapshot_mutex;
  BusStats snapshot;
};

LoopbackBroker::LoopbackBroker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LoopbackBroker::~LoopbackBroker() = default;

std::unique_ptr<LoopbackBroker> LoopbackBroker::create(const BrokerConfig& config,
                                                       std::string& error) {
  if (!loopback_name_valid(config.name)) {
    error = "loopback bus name '" + config.name + "': use 1..64 of [A-Za-z0-9._-]";
    return nullptr;
  }
  auto impl = std::make_unique<Impl>(config);
  impl->listen_fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (impl->listen_fd < 0) {
    error = "socket(AF_UNIX) failed: " + std::string(std::strerror(errno));
    return nullptr;
  }
  sockaddr_un addr{};
  const std::size_t len = wire::make_address(config.name, &addr);
  if (::bind(impl->listen_fd, reinterpret_cast<sockaddr*>(&addr), static_cast<socklen_t>(len)) !=
      0) {
    const int e = errno;
    error = e == EADDRINUSE ? "loopback bus '" + config.name +
                                  "' is already served by another dservo-canbus (pick another "
                                  "name, or stop that one)"
                            : "bind failed: " + std::string(std::strerror(e));
    return nullptr;
  }
  if (::listen(impl->listen_fd, 64) != 0 || ::pipe2(impl->wake, O_NONBLOCK | O_CLOEXEC) != 0) {
    error = "listen failed: " + std::string(std::strerror(errno));
    return nullptr;
  }
  return std::unique_ptr<LoopbackBroker>(new LoopbackBroker(std::move(impl)));
}

void LoopbackBroker::stop() noexcept {
  impl_->stopping.store(true);
  const char c = 1;
  (void)!::write(impl_->wake[1], &c, 1);  // async-signal-safe wake-up of ppoll
}

BusStats LoopbackBroker::stats() const {
  std::lock_guard<std::mutex> lock(impl_->snapshot_mutex);
  return impl_->snapshot;
}

std::string LoopbackBroker::stats_line() const {
  return format_stats(stats(), impl_->config.model.timing);
}

int LoopbackBroker::run() {
  Impl& m = *impl_;
  std::vector<pollfd> fds(2 + Impl::kMaxClients);
  std::vector<std::size_t> owner(fds.size());
  while (!m.stopping.load()) {
    std::size_t nfds = 0;
    fds[nfds++] = pollfd{m.listen_fd, POLLIN, 0};
    fds[nfds++] = pollfd{m.wake[0], POLLIN, 0};
    for (std::size_t i = 0; i < m.clients.size(); ++i) {
      if (m.clients[i].fd < 0) continue;
      owner[nfds] = i;
      fds[nfds++] = pollfd{m.clients[i].fd, POLLIN, 0};
    }
    TimeNs now = detail::monotonic_now_ns();
    std::int64_t wait_ns = -1;
    TimeNs event = 0;
    if (m.model.next_event(event)) {
      wait_ns = elapsed_ns(event, now);
      if (wait_ns < 0) wait_ns = 0;
    }
    if (m.carry > 0) wait_ns = 0;
    if (m.config.idle_exit_ms >= 0 && m.had_node && m.nodes == 0) {
      const std::int64_t left = static_cast<std::int64_t>(m.config.idle_exit_ms) * 1000000 -
                                elapsed_ns(now, m.last_left_ns);
      if (left <= 0) break;
      if (wait_ns < 0 || left < wait_ns) wait_ns = left;
    }
    timespec ts{};
    if (wait_ns >= 0) {
      ts.tv_sec = static_cast<time_t>(wait_ns / 1000000000);
      ts.tv_nsec = static_cast<long>(wait_ns % 1000000000);
    }
    const int ready = ::ppoll(fds.data(), nfds, wait_ns >= 0 ? &ts : nullptr, nullptr);
    if (ready < 0 && errno != EINTR) break;
    now = detail::monotonic_now_ns();
    {
      timespec rt{};
      clock_gettime(CLOCK_REALTIME, &rt);  // the clock of SO_TIMESTAMPNS, for untimed records
      m.read_realtime_ns = static_cast<std::int64_t>(rt.tv_sec) * 1000000000 + rt.tv_nsec;
    }
    if (ready > 0) {
      if ((fds[1].revents & POLLIN) != 0) {
        char drain[16];
        while (::read(m.wake[0], drain, sizeof(drain)) > 0) {
        }
      }
      if ((fds[0].revents & POLLIN) != 0) {
        for (;;) {
          const int cfd = ::accept4(m.listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
          if (cfd < 0) break;
          Impl::Client* slot = nullptr;
          for (Impl::Client& c : m.clients) {
            if (c.fd < 0) {
              slot = &c;
              break;
            }
          }
          if (slot == nullptr) {  // table full: refuse rather than grow
            ::close(cfd);
            continue;
          }
          const int sndbuf = 1 << 20;
          const int on = 1;
          (void)setsockopt(cfd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof(sndbuf));
          (void)setsockopt(cfd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on));
          *slot = Impl::Client{};
          slot->fd = cfd;
          slot->tag = m.next_tag++;
          ++m.nodes;
          m.had_node = true;
          if (m.config.verbose) {
            std::fprintf(stderr, "dservo-canbus %s: node joined\n", m.config.name.c_str());
          }
        }
      }
    }
    {
      // Gather what every node has queued, then handle it in the order the kernel queued it
      // (SO_TIMESTAMPNS): two frames sent one after the other by different nodes keep that
      // order, as they would on a shared wire. Only records queued before the pass began
      // (cutoff) are handled now: a later one could still be overtaken by an earlier record of
      // a node read before it, so it waits for the next pass.
      std::int64_t cutoff = m.read_realtime_ns;
      m.batch_count = m.carry;
      for (std::size_t slot = 0; slot < m.clients.size(); ++slot) {
        Impl::Client& c = m.clients[slot];
        // Every node is read, not just those ppoll flagged (nor only those known before this
        // pass): a record queued before the cutoff must be handled in this pass.
        if (c.fd < 0) continue;
        // Bounded per node, so one chatty node cannot starve the others.
        int burst = 0;
        for (; burst < 64 && m.batch_count < m.records.size(); ++burst) {
          Impl::Record& rec = m.records[m.batch_count];
          iovec iov{rec.buf, sizeof(rec.buf)};
          alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(timespec))];
          msghdr msg{};
          msg.msg_iov = &iov;
          msg.msg_iovlen = 1;
          msg.msg_control = control;
          msg.msg_controllen = sizeof(control);
          const ssize_t n = ::recvmsg(c.fd, &msg, MSG_DONTWAIT);
          if (n > 0) {
            rec.size = static_cast<std::size_t>(n);
            rec.slot = slot;
            rec.tag = c.tag;
            rec.kernel_ns = m.read_realtime_ns;
            for (cmsghdr* h = CMSG_FIRSTHDR(&msg); h != nullptr; h = CMSG_NXTHDR(&msg, h)) {
              if (h->cmsg_level == SOL_SOCKET && h->cmsg_type == SCM_TIMESTAMPNS) {
                timespec stamp{};
                std::memcpy(&stamp, CMSG_DATA(h), sizeof(stamp));
                rec.kernel_ns =
                    static_cast<std::int64_t>(stamp.tv_sec) * 1000000000 + stamp.tv_nsec;
              }
            }
            rec.arrival = m.arrivals++;
            ++m.batch_count;
            continue;
          }
          if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
            m.drop_client(c);
          }
          break;
        }
        if (burst == 64 || m.batch_count == m.records.size()) {
          // This node has more queued: nothing after its last record read is safe yet.
          const std::int64_t last = m.records[m.batch_count - 1].kernel_ns;
          if (last < cutoff) cutoff = last;
        }
      }
      for (std::size_t i = 0; i < m.batch_count; ++i) m.order[i] = i;
      std::sort(m.order.begin(), m.order.begin() + static_cast<std::ptrdiff_t>(m.batch_count),
                [&m](std::size_t x, std::size_t y) {
                  const Impl::Record& a = m.records[x];
                  const Impl::Record& b = m.records[y];
                  return a.kernel_ns != b.kernel_ns ? a.kernel_ns < b.kernel_ns
                                                    : a.arrival < b.arrival;
                });
      std::size_t kept = 0;
      for (std::size_t i = 0; i < m.batch_count; ++i) {
        const Impl::Record& rec = m.records[m.order[i]];
        if (rec.kernel_ns > cutoff) {
          m.spare[kept++] = rec;  // for the next pass, still in order
          continue;
        }
        Impl::Client& c = m.clients[rec.slot];
        if (c.fd < 0 || c.tag != rec.tag) continue;  // the node left meanwhile
        m.handle(c, rec.buf, rec.size, now);
      }
      m.records.swap(m.spare);
      m.carry = kept;
    }
    for (;;) {
      const std::size_t n = m.model.advance(now, m.batch.data(), m.batch.size());
      for (std::size_t i = 0; i < n; ++i) m.fan_out(m.batch[i]);
      if (n < m.batch.size()) break;
    }
    std::lock_guard<std::mutex> lock(m.snapshot_mutex);
    m.snapshot = m.merged();
  }
  std::lock_guard<std::mutex> lock(m.snapshot_mutex);
  m.snapshot = m.merged();
  return 0;
}

}  // namespace dservo::hal
