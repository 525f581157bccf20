// The broker handing frames over: routing by the receivers' options and filters into one
// outbox per receiver, written with one sendmmsg each (a wave of virtual time is one write per
// node). A receiver that does not keep up loses copies (receiver_overflow); the broker never
// blocks on it.
//
// In virtual time a node's own frames (own=1) are not written on their own: they wait in its
// outbox, in bus order, for the next frame of another node to that receiver, or for the bus to
// fall quiet (every node settled, nothing left to carry). A node that asked for its own frames
// is thus not woken for them while the others still react, which in lockstep spares the SYNC
// producer one wake-up per cycle; what it reads, and in which order, is the same.
#include <sys/socket.h>

#include <cerrno>
#include <cstring>

#include "broker_impl.h"

namespace dservo::hal {

namespace {

// Writes one outbox; returns how many records the socket took, -1 if the node is gone.
int write_outbox(int fd, LoopbackBroker::Impl::Outbox& box) {
  constexpr std::size_t kMax = LoopbackBroker::Impl::kOutbox;
  std::array<mmsghdr, kMax> msgs{};
  std::array<iovec, kMax> iovs{};
  for (std::size_t i = 0; i < box.count; ++i) {
    iovs[i] = iovec{box.records[i].data(), box.sizes[i]};
    msgs[i].msg_hdr.msg_iov = &iovs[i];
    msgs[i].msg_hdr.msg_iovlen = 1;
  }
  std::size_t sent = 0;
  while (sent < box.count) {
    const int n = ::sendmmsg(fd, msgs.data() + sent, static_cast<unsigned>(box.count - sent),
                             MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == ENOBUFS)) break;
    return -1;
  }
  return static_cast<int>(sent);
}

}  // namespace

void LoopbackBroker::Impl::route(const BusDelivery& d) {
  CanFrame f = d.frame;
  f.timestamp_ns = d.on_bus_ns;
  std::uint8_t buf[wire::kMaxFrameRecord];
  const std::size_t size = wire::encode_frame(f, buf);
  const bool is_fd = (f.flags & kCanFlagFdf) != 0;
  for (std::size_t slot = 0; slot < clients.size(); ++slot) {
    Client& c = clients[slot];
    if (c.fd < 0 || !c.hello || c.monitor) continue;
    if (c.tag == d.source && !c.own) continue;
    if (is_fd && !c.fd_frames) continue;
    if (!c.filters.accepts(f)) continue;
    Outbox& box = outboxes[slot];
    if (box.count == kOutbox) flush_box(slot);
    if (c.fd < 0) continue;  // the flush found it gone
    std::memcpy(box.records[box.count].data(), buf, size);
    box.sizes[box.count] = static_cast<std::uint16_t>(size);
    ++box.count;
    if (c.tag != d.source) box.others = true;
  }
}

void LoopbackBroker::Impl::flush_box(std::size_t slot) {
  Outbox& box = outboxes[slot];
  Client& c = clients[slot];
  if (box.count == 0) return;
  if (c.fd < 0) {
    box.count = 0;
    box.others = false;
    return;
  }
  const int sent = write_outbox(c.fd, box);
  const std::size_t count = box.count;
  box.count = 0;
  box.others = false;
  if (sent < 0) {
    drop_client(c);
    return;
  }
  const auto ok = static_cast<std::size_t>(sent);
  deliveries += ok;
  receiver_overflow += count - ok;  // like a full socket receive queue
  if (virtual_time()) vbus.delivered(c.tag, ok);
}

void LoopbackBroker::Impl::flush(bool all) {
  for (std::size_t slot = 0; slot < clients.size(); ++slot) {
    const Outbox& box = outboxes[slot];
    if (box.count == 0) continue;
    if (virtual_time() && !all && !box.others) continue;  // only its own frames: they wait
    flush_box(slot);
  }
}

}  // namespace dservo::hal
