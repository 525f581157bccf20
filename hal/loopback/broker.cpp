// The loopback bus broker: one epoll loop over non-blocking SOCK_SEQPACKET Unix sockets
// (Linux leaf: abstract namespace, epoll). The loop's steps live beside it (broker_impl.h).
#include <fcntl.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

#include "../posix/fd_wait.h"
#include "broker_impl.h"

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
  char buf[768];
  int n = std::snprintf(
      buf, sizeof(buf),
      "frames_in=%llu on_bus=%llu deliveries=%llu bits=%llu elapsed_s=%.3f "
      "load_bit_s=%.0f (%.1f%% of %u bit/s) rejected=%llu queue_overflow=%llu "
      "receiver_overflow=%llu injected drop=%llu corrupt=%llu duplicate=%llu delay=%llu",
      static_cast<unsigned long long>(s.frames_in),
      static_cast<unsigned long long>(s.frames_on_bus),
      static_cast<unsigned long long>(s.deliveries), static_cast<unsigned long long>(s.bits_on_bus),
      secs, load_bps, timing.nominal_bitrate ? 100.0 * load_bps / timing.nominal_bitrate : 0.0,
      timing.nominal_bitrate, static_cast<unsigned long long>(s.rejected),
      static_cast<unsigned long long>(s.queue_overflow),
      static_cast<unsigned long long>(s.receiver_overflow),
      static_cast<unsigned long long>(s.injected[0]),
      static_cast<unsigned long long>(s.injected[1]),
      static_cast<unsigned long long>(s.injected[2]),
      static_cast<unsigned long long>(s.injected[3]));
  if (s.waves > 0 && n > 0 && static_cast<std::size_t>(n) < sizeof(buf)) {
    // Virtual time: elapsed_s above is simulated time; the cycles are the SYNC producer's.
    std::snprintf(
        buf + n, sizeof(buf) - static_cast<std::size_t>(n),
        " virtual_time cycles=%llu max_cycle_bits=%llu max_cycle_busy_us=%.1f "
        "cycle_overruns=%llu waves=%llu settle_timeouts=%llu wall_s=%.3f",
        static_cast<unsigned long long>(s.cycles),
        static_cast<unsigned long long>(s.max_cycle_bits),
        static_cast<double>(s.max_cycle_busy_ns) * 1e-3,
        static_cast<unsigned long long>(s.cycle_overruns), static_cast<unsigned long long>(s.waves),
        static_cast<unsigned long long>(s.settle_timeouts), static_cast<double>(s.wall_ns) * 1e-9);
  }
  return buf;
}

LoopbackBroker::Impl::Impl(const BrokerConfig& c)
    : config(c),
      model(c.model),
      vbus(c.model, c.virtual_time),
      start_ns(detail::monotonic_now_ns()) {}

LoopbackBroker::Impl::~Impl() {
  for (Client& c : clients) {
    if (c.fd >= 0) ::close(c.fd);
  }
  if (listen_fd >= 0) ::close(listen_fd);
  if (wake[0] >= 0) ::close(wake[0]);
  if (wake[1] >= 0) ::close(wake[1]);
  if (epoll_fd >= 0) ::close(epoll_fd);
}

BusStats LoopbackBroker::Impl::merged() const {
  const TimeNs now = detail::monotonic_now_ns();
  BusStats s = virtual_time() ? vbus.stats() : model.stats();
  s.rejected = rejected;
  s.deliveries = deliveries;
  s.receiver_overflow = receiver_overflow;
  s.wall_ns = static_cast<std::uint64_t>(elapsed_ns(now, start_ns));
  if (!virtual_time()) s.elapsed_ns = s.wall_ns;
  s.nodes = 0;  // frame-carrying nodes only: statistics monitors do not count
  for (const Client& c : clients) {
    if (c.fd >= 0 && c.hello && !c.monitor) ++s.nodes;
  }
  return s;
}

namespace {

// epoll with a nanosecond timeout (the wall-clock model sleeps until a frame's end of
// transmission, 55 us and up). epoll_pwait2 needs Linux 5.11; where it is missing (older
// kernels, tools that do not know it) the epoll descriptor is waited on with ppoll and then
// read without waiting: the same result with one system call more.
int wait_events(int epoll_fd, epoll_event* events, int max, const timespec* timeout) {
  static bool have_pwait2 = true;
  if (have_pwait2) {
    const int n = ::epoll_pwait2(epoll_fd, events, max, timeout, nullptr);
    if (n >= 0 || errno != ENOSYS) return n;
    have_pwait2 = false;
  }
  pollfd p{epoll_fd, POLLIN, 0};
  const int ready = ::ppoll(&p, 1, timeout, nullptr);
  if (ready <= 0) return ready;
  return ::epoll_wait(epoll_fd, events, max, 0);
}

}  // namespace

LoopbackBroker::LoopbackBroker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LoopbackBroker::~LoopbackBroker() = default;

std::unique_ptr<LoopbackBroker> LoopbackBroker::create(const BrokerConfig& config,
                                                       std::string& error) {
  if (!loopback_name_valid(config.name)) {
    error = "loopback bus name '" + config.name + "': use 1..64 of [A-Za-z0-9._-]";
    return nullptr;
  }
  if (config.virtual_time.enabled && config.virtual_time.sync_period_ns <= 0) {
    error = "virtual time needs a SYNC period > 0";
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
  impl->epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
  epoll_event ev{};
  ev.events = EPOLLIN;
  ev.data.u64 = Impl::kListenEvent;
  bool ok =
      impl->epoll_fd >= 0 && ::epoll_ctl(impl->epoll_fd, EPOLL_CTL_ADD, impl->listen_fd, &ev) == 0;
  ev.data.u64 = Impl::kWakeEvent;
  ok = ok && ::epoll_ctl(impl->epoll_fd, EPOLL_CTL_ADD, impl->wake[0], &ev) == 0;
  if (!ok) {
    error = "epoll failed: " + std::string(std::strerror(errno));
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
  std::array<epoll_event, Impl::kMaxClients + 2> events{};
  std::array<bool, Impl::kMaxClients> readable{};
  while (!m.stopping.load()) {
    TimeNs now = detail::monotonic_now_ns();
    std::int64_t wait_ns =
        m.virtual_time() ? m.virtual_time_wait_ns(now) : m.wall_clock_wait_ns(now);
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
    const int ready = wait_events(m.epoll_fd, events.data(), static_cast<int>(events.size()),
                                  wait_ns >= 0 ? &ts : nullptr);
    if (ready < 0 && errno != EINTR) break;
    now = detail::monotonic_now_ns();
    readable.fill(false);
    bool accept = false;
    for (int i = 0; i < ready; ++i) {
      const std::uint64_t id = events[static_cast<std::size_t>(i)].data.u64;
      if (id == Impl::kWakeEvent) {
        char drain[16];
        while (::read(m.wake[0], drain, sizeof(drain)) > 0) {
        }
      } else if (id == Impl::kListenEvent) {
        accept = true;
      } else if (id < readable.size()) {
        readable[static_cast<std::size_t>(id)] = true;
      }
    }
    if (accept) m.accept_nodes();
    if (m.virtual_time()) {
      m.read_nodes(readable.data());
      m.virtual_time_pass(now);
    } else {
      m.read_nodes(nullptr);
      m.wall_clock_pass(now);
    }
    std::lock_guard<std::mutex> lock(m.snapshot_mutex);
    m.snapshot = m.merged();
  }
  std::lock_guard<std::mutex> lock(m.snapshot_mutex);
  m.snapshot = m.merged();
  return 0;
}

}  // namespace dservo::hal
