// The broker reading its nodes: up to kReadBurst records per node with one recvmmsg, each with
// the kernel's receive time when the wall-clock model needs it (SO_TIMESTAMPNS).
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>

#include "broker_impl.h"

namespace dservo::hal {

namespace {
constexpr std::size_t kControlSize = CMSG_SPACE(sizeof(timespec));
}  // namespace

void LoopbackBroker::Impl::read_nodes(const bool* readable) {
  {
    timespec rt{};
    clock_gettime(CLOCK_REALTIME, &rt);  // the clock of SO_TIMESTAMPNS, for untimed records
    cutoff_realtime_ns = static_cast<std::int64_t>(rt.tv_sec) * 1000000000 + rt.tv_nsec;
  }
  const std::int64_t read_ns = cutoff_realtime_ns;
  batch_count = carry;
  std::array<mmsghdr, kReadBurst> msgs{};
  std::array<iovec, kReadBurst> iovs{};
  alignas(cmsghdr) unsigned char control[kReadBurst][kControlSize];
  const bool stamps = !virtual_time();
  for (std::size_t slot = 0; slot < clients.size(); ++slot) {
    Client& c = clients[slot];
    // Wall clock: every node is read, not just those poll flagged (nor only those known
    // before this pass): a record queued before the cutoff must be handled in this pass.
    if (c.fd < 0 || (readable != nullptr && !readable[slot])) continue;
    const std::size_t room = records.size() - batch_count;
    const std::size_t want = room < kReadBurst ? room : kReadBurst;
    if (want == 0) break;
    for (std::size_t i = 0; i < want; ++i) {
      Record& rec = records[batch_count + i];
      iovs[i] = iovec{rec.buf, sizeof(rec.buf)};
      msgs[i] = mmsghdr{};
      msgs[i].msg_hdr.msg_iov = &iovs[i];
      msgs[i].msg_hdr.msg_iovlen = 1;
      if (stamps) {
        msgs[i].msg_hdr.msg_control = control[i];
        msgs[i].msg_hdr.msg_controllen = kControlSize;
      }
    }
    const int n = ::recvmmsg(c.fd, msgs.data(), static_cast<unsigned>(want), MSG_DONTWAIT, nullptr);
    if (n <= 0) {
      if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) drop_client(c);
      continue;
    }
    bool closed = false;
    for (int i = 0; i < n && !closed; ++i) {
      Record& rec = records[batch_count];
      const auto u = static_cast<std::size_t>(i);
      if (msgs[u].msg_len == 0) {  // end of stream
        closed = true;
        continue;
      }
      rec.size = msgs[u].msg_len;
      rec.slot = slot;
      rec.tag = c.tag;
      rec.kernel_ns = read_ns;
      if (stamps) {
        for (cmsghdr* h = CMSG_FIRSTHDR(&msgs[u].msg_hdr); h != nullptr;
             h = CMSG_NXTHDR(&msgs[u].msg_hdr, h)) {
          if (h->cmsg_level == SOL_SOCKET && h->cmsg_type == SCM_TIMESTAMPNS) {
            timespec stamp{};
            std::memcpy(&stamp, CMSG_DATA(h), sizeof(stamp));
            rec.kernel_ns = static_cast<std::int64_t>(stamp.tv_sec) * 1000000000 + stamp.tv_nsec;
          }
        }
      }
      rec.arrival = arrivals++;
      ++batch_count;
    }
    if (closed) {
      drop_client(c);  // what it sent in this pass is skipped by tag, as before a recv of 0
      continue;
    }
    if (static_cast<std::size_t>(n) == want && stamps) {
      // This node may have more queued: nothing after its last record read is safe yet.
      const std::int64_t last = records[batch_count - 1].kernel_ns;
      if (last < cutoff_realtime_ns) cutoff_realtime_ns = last;
    }
  }
}

LoopbackBroker::Impl::Taken LoopbackBroker::Impl::take_record(Client& c, const Record& rec,
                                                              CanFrame& frame,
                                                              std::uint64_t& consumed) {
  const std::uint8_t type = wire::check_header(rec.buf, rec.size);
  const bool node = c.hello && !c.monitor;
  if (type == wire::kFrame && node) {
    if (wire::decode_frame(rec.buf, rec.size, frame) &&
        ((frame.flags & kCanFlagFdf) == 0 || c.fd_frames)) {
      return Taken::frame;
    }
  } else if (type == wire::kWait && node && virtual_time()) {
    if (wire::decode_wait(rec.buf, rec.size, consumed)) return Taken::wait;
  } else if (handle_control(c, rec.buf, rec.size)) {
    return Taken::control;
  }
  ++rejected;
  return Taken::rejected;
}

std::size_t LoopbackBroker::Impl::order_by_kernel_time() {
  // Handle records in the order the kernel queued them (SO_TIMESTAMPNS): two frames sent one
  // after the other by different nodes keep that order, as they would on a shared wire. Only
  // records queued before the pass began (the cutoff) are handled now: a later one could
  // still be overtaken by an earlier record of a node read before it, so it waits.
  for (std::size_t i = 0; i < batch_count; ++i) order[i] = i;
  std::sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(batch_count),
            [this](std::size_t x, std::size_t y) {
              const Record& a = records[x];
              const Record& b = records[y];
              return a.kernel_ns != b.kernel_ns ? a.kernel_ns < b.kernel_ns : a.arrival < b.arrival;
            });
  std::size_t now = 0, kept = 0;
  for (std::size_t i = 0; i < batch_count; ++i) {
    const std::size_t r = order[i];
    if (records[r].kernel_ns > cutoff_realtime_ns) {
      spare[kept++] = records[r];  // for the next pass, still in order
    } else {
      order[now++] = r;
    }
  }
  carry = kept;
  return now;
}

}  // namespace dservo::hal
