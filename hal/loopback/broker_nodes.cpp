// The broker's nodes: accepting connections, the control records (hello, filters, statistics)
// and nodes leaving.
#include <sys/epoll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>

#include "../posix/fd_wait.h"
#include "broker_impl.h"

namespace dservo::hal {

void LoopbackBroker::Impl::accept_nodes() {
  for (;;) {
    const int cfd = ::accept4(listen_fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (cfd < 0) return;
    Client* slot = nullptr;
    for (Client& c : clients) {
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
    (void)setsockopt(cfd, SOL_SOCKET, SO_SNDBUF, &sndbuf, sizeof(sndbuf));
    if (!virtual_time()) {
      // The wall-clock model orders records from different nodes by when the kernel queued
      // them; in virtual time the order comes from arbitration alone.
      const int on = 1;
      (void)setsockopt(cfd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on));
    }
    epoll_event ev{};
    ev.events = EPOLLIN;
    ev.data.u64 = static_cast<std::uint64_t>(slot - clients.data());
    if (::epoll_ctl(epoll_fd, EPOLL_CTL_ADD, cfd, &ev) != 0) {
      ::close(cfd);
      continue;
    }
    *slot = Client{};
    slot->fd = cfd;
    slot->tag = next_tag++;
    outboxes[static_cast<std::size_t>(slot - clients.data())].count = 0;
    ++nodes;
    had_node = true;
    if (config.verbose)
      std::fprintf(stderr, "dservo-canbus %s: node joined\n", config.name.c_str());
  }
}

void LoopbackBroker::Impl::drop_client(Client& c) {
  if (c.hello && !c.monitor) vbus.node_left(c.tag);
  outboxes[static_cast<std::size_t>(&c - clients.data())].count = 0;
  ::close(c.fd);
  c = Client{};
  --nodes;
  if (nodes == 0) last_left_ns = detail::monotonic_now_ns();
  if (config.verbose) std::fprintf(stderr, "dservo-canbus %s: node left\n", config.name.c_str());
}

bool LoopbackBroker::Impl::handle_control(Client& c, const std::uint8_t* buf, std::size_t n) {
  const std::uint8_t type = wire::check_header(buf, n);
  if (type == wire::kHello && n == wire::kHeaderSize + 4) {
    std::uint32_t flags = 0;
    std::memcpy(&flags, buf + wire::kHeaderSize, 4);
    c.hello = true;
    c.own = (flags & wire::kHelloOwn) != 0;
    c.fd_frames = (flags & wire::kHelloFd) != 0;
    c.monitor = (flags & wire::kHelloMonitor) != 0;
    if (!c.monitor) vbus.node_joined(c.tag);
    std::uint8_t ack[wire::kHelloAckSize];
    wire::put_header(ack, sizeof(ack), wire::kHelloAck);
    const std::uint32_t v[4] = {
        config.model.timing.enabled ? 1u : 0u, config.model.timing.nominal_bitrate,
        config.model.timing.data_bitrate, virtual_time() ? wire::kAckVirtualTime : 0u};
    std::memcpy(ack + wire::kHeaderSize, v, sizeof(v));
    (void)::send(c.fd, ack, sizeof(ack), MSG_DONTWAIT | MSG_NOSIGNAL);
    return true;
  }
  if (type == wire::kFilters && c.hello) {
    if (!wire::decode_filters(buf, n, c.filters)) ++rejected;
    return true;
  }
  if (type == wire::kStatsRequest && n == wire::kHeaderSize) {
    std::uint8_t out[wire::kStatsRecord];
    wire::encode_stats(merged(), out);
    (void)::send(c.fd, out, sizeof(out), MSG_DONTWAIT | MSG_NOSIGNAL);
    return true;
  }
  return false;
}

}  // namespace dservo::hal
