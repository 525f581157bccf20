// SocketCAN backend (Linux leaf): AF_CAN raw sockets, kernel filters, error frames, CAN FD.
#include "dservo/hal/socketcan.h"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "../posix/fd_wait.h"
#include "dservo/hal/bus_factory.h"

namespace dservo::hal {

// The HAL's error-class constants are defined to be Linux's; keep them honest.
static_assert(kCanErrBusOff == CAN_ERR_BUSOFF && kCanErrCtrl == CAN_ERR_CRTL &&
                  kCanErrCounters == CAN_ERR_CNT && kCanErrRestarted == CAN_ERR_RESTARTED,
              "error classes must match <linux/can/error.h>");
static_assert(kCanErrCtrlRxPassive == CAN_ERR_CRTL_RX_PASSIVE &&
                  kCanErrCtrlTxWarning == CAN_ERR_CRTL_TX_WARNING &&
                  kCanErrCtrlActive == CAN_ERR_CRTL_ACTIVE,
              "controller error bits must match <linux/can/error.h>");

namespace {

std::string help_create(const std::string& ifname) {
  if (ifname.rfind("vcan", 0) == 0) {
    return "create it with `sudo modprobe vcan && sudo ip link add dev " + ifname +
           " type vcan && sudo ip link set up " + ifname + "`";
  }
  return "check `ip link show` (is the driver loaded and the interface up? `sudo ip link set " +
         ifname + " up type can bitrate 1000000`)";
}

class SocketCanBus final : public CanBus {
 public:
  SocketCanBus(int fd, std::string name, const CanBusOptions& options)
      : fd_(fd), name_(std::move(name)), options_(options) {}
  ~SocketCanBus() override { ::close(fd_); }

  Status send(const CanFrame& frame, Timeout timeout) noexcept override {
    const Status s = check_frame(frame, options_.fd);
    if (s != Status::ok) {
      ++counters_.tx_rejected;
      return s;
    }
    if (state_ == CanBusState::bus_off) return Status::bus_off;
    canfd_frame out{};
    std::size_t size = CAN_MTU;
    out.can_id = frame.id;
    if ((frame.flags & kCanFlagIde) != 0) out.can_id |= CAN_EFF_FLAG;
    if ((frame.flags & kCanFlagRtr) != 0) out.can_id |= CAN_RTR_FLAG;
    out.len = frame.len;
    std::memcpy(out.data, frame.data.data(), frame.len);
    if ((frame.flags & kCanFlagFdf) != 0) {
      size = CANFD_MTU;
      out.flags = CANFD_FDF;
      if ((frame.flags & kCanFlagBrs) != 0) out.flags |= CANFD_BRS;
      if ((frame.flags & kCanFlagEsi) != 0) out.flags |= CANFD_ESI;
    }
    const detail::Deadline deadline(timeout);
    for (;;) {
      const ssize_t n = ::send(fd_, &out, size, MSG_DONTWAIT);
      if (n == static_cast<ssize_t>(size)) return Status::ok;
      if (n >= 0) return Status::io_error;
      const int e = errno;
      if (e == EINTR) continue;
      if (e == EAGAIN || e == EWOULDBLOCK) {
        short rev = 0;
        const Status w = detail::wait_fd(fd_, POLLOUT, deadline, rev);
        if (w != Status::ok) return w;
        continue;
      }
      if (e == ENOBUFS) {
        // The device queue is full; the socket still polls writable, so retry in small steps.
        if (deadline.remaining().is_no_wait()) return Status::timeout;
        timespec ts{0, 100000};
        nanosleep(&ts, nullptr);
        continue;
      }
      if (e == ENETDOWN) {
        state_ = CanBusState::stopped;
        return Status::disconnected;
      }
      return Status::io_error;
    }
  }

  Status receive(CanFrame& frame, Timeout timeout) noexcept override {
    const detail::Deadline deadline(timeout);
    for (;;) {
      canfd_frame in{};
      iovec iov{&in, sizeof(in)};
      alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(std::uint32_t))];
      msghdr msg{};
      msg.msg_iov = &iov;
      msg.msg_iovlen = 1;
      msg.msg_control = control;
      msg.msg_controllen = sizeof(control);
      const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
      if (n < 0) {
        const int e = errno;
        if (e == EINTR) continue;
        if (e == EAGAIN || e == EWOULDBLOCK) {
          short rev = 0;
          const Status w = detail::wait_fd(fd_, POLLIN, deadline, rev);
          if (w != Status::ok) return w;
          continue;
        }
        if (e == ENETDOWN) {
          state_ = CanBusState::stopped;
          return Status::disconnected;
        }
        return Status::io_error;
      }
      for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
          std::uint32_t drops = 0;
          std::memcpy(&drops, CMSG_DATA(c), sizeof(drops));
          kernel_drops_ = drops;  // cumulative count kept by the kernel for this socket
        }
      }
      const bool fd_frame = n == static_cast<ssize_t>(CANFD_MTU);
      if ((!fd_frame && n != static_cast<ssize_t>(CAN_MTU)) || in.len > (fd_frame ? 64 : 8) ||
          !can_len_valid(in.len, fd_frame)) {
        ++counters_.rx_rejected;
        continue;
      }
      CanFrame f;
      f.timestamp_ns = detail::monotonic_now_ns();
      f.len = in.len;
      std::memcpy(f.data.data(), in.data, in.len);
      if ((in.can_id & CAN_ERR_FLAG) != 0) {
        f.id = in.can_id & CAN_ERR_MASK;
        f.flags = kCanFlagErr;
        apply_error_frame(f, state_, counters_);
        if (!options_.error_frames) continue;
        frame = f;
        return Status::ok;
      }
      if ((in.can_id & CAN_EFF_FLAG) != 0) {
        f.flags |= kCanFlagIde;
        f.id = in.can_id & CAN_EFF_MASK;
      } else {
        f.id = in.can_id & CAN_SFF_MASK;
      }
      if (fd_frame) {
        f.flags |= kCanFlagFdf;
        if ((in.flags & CANFD_BRS) != 0) f.flags |= kCanFlagBrs;
        if ((in.flags & CANFD_ESI) != 0) f.flags |= kCanFlagEsi;
      } else if ((in.can_id & CAN_RTR_FLAG) != 0) {
        f.flags |= kCanFlagRtr;
      }
      // A frame addressed to us (or sent by us) heals a passive/warning state only through the
      // controller's own error frames; we do not guess here.
      frame = f;
      return Status::ok;
    }
  }

  Status set_filters(const CanFilterTable& filters) noexcept override {
    can_filter table[kCanMaxFilters];
    std::size_t count = filters.size();
    if (count == 0) {  // SocketCAN with no filter receives nothing; ours accepts everything
      table[0].can_id = 0;
      table[0].can_mask = 0;
      count = 1;
    } else {
      for (std::size_t i = 0; i < count; ++i) {
        const CanFilter& f = filters[i];
        const bool ext = (f.flags & kCanFilterIde) != 0;
        table[i].can_id = f.id | (ext ? CAN_EFF_FLAG : 0u);
        table[i].can_mask = (f.mask & (ext ? CAN_EFF_MASK : CAN_SFF_MASK)) | CAN_EFF_FLAG;
      }
    }
    if (setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, table,
                   static_cast<socklen_t>(count * sizeof(can_filter))) != 0) {
      return Status::io_error;
    }
    return Status::ok;
  }

  CanBusState state() const noexcept override { return state_; }
  CanErrorCounters counters() const noexcept override {
    CanErrorCounters c = counters_;
    c.rx_dropped += kernel_drops_;
    return c;
  }
  bool fd_enabled() const noexcept override { return options_.fd; }
  const char* name() const noexcept override { return name_.c_str(); }

 private:
  int fd_;
  std::string name_;
  CanBusOptions options_;
  CanBusState state_ = CanBusState::error_active;
  CanErrorCounters counters_;
  std::uint32_t kernel_drops_ = 0;
};

}  // namespace

OpenResult open_socketcan(const std::string& ifname, const CanBusOptions& options) {
  OpenResult r;
  const std::string spec = "socketcan:" + ifname;
  auto fail = [&](Status s, std::string msg) {
    r.status = s;
    r.error = spec + ": " + std::move(msg);
    return std::move(r);
  };
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) {
    return fail(Status::invalid_argument, "bad interface name (expected e.g. socketcan:vcan0)");
  }
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd < 0) {
    const int e = errno;
    if (e == EAFNOSUPPORT) {
      return fail(
          Status::not_supported,
          "this kernel has no CAN (socket(AF_CAN) failed: " + std::string(std::strerror(e)) +
              "). Use the loopback bus: start `dservo-canbus NAME` and pass --bus "
              "loopback:NAME (or load the can and can_raw modules: sudo modprobe can_raw)");
    }
    return fail(Status::io_error, "socket(AF_CAN) failed: " + std::string(std::strerror(e)));
  }
  auto fail_close = [&](Status s, std::string msg) {
    ::close(fd);
    return fail(s, std::move(msg));
  };
  const unsigned index = if_nametoindex(ifname.c_str());
  if (index == 0) {
    return fail_close(Status::no_device, "no interface " + ifname + ": " + help_create(ifname));
  }
  ifreq ifr{};
  std::memcpy(ifr.ifr_name, ifname.c_str(), ifname.size() + 1);
  if (ioctl(fd, SIOCGIFMTU, &ifr) != 0) {
    return fail_close(Status::io_error,
                      "cannot read the MTU: " + std::string(std::strerror(errno)));
  }
  if (ifr.ifr_mtu != static_cast<int>(CAN_MTU) && ifr.ifr_mtu != static_cast<int>(CANFD_MTU)) {
    return fail_close(Status::not_supported,
                      ifname + " is not a CAN interface (MTU " + std::to_string(ifr.ifr_mtu) + ")");
  }
  const int one = 1;
  if (options.fd) {
    if (ifr.ifr_mtu != static_cast<int>(CANFD_MTU)) {
      return fail_close(Status::not_supported,
                        ifname + " has no CAN FD (MTU " + std::to_string(ifr.ifr_mtu) +
                            "): for vcan `sudo ip link set " + ifname +
                            " mtu 72`, for a controller `ip link set " + ifname +
                            " type can ... dbitrate N fd on`; or open without fd=1");
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one)) != 0) {
      return fail_close(Status::not_supported,
                        "CAN_RAW_FD_FRAMES refused: " + std::string(std::strerror(errno)));
    }
  }
  if (options.receive_own &&
      setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &one, sizeof(one)) != 0) {
    return fail_close(Status::io_error,
                      "CAN_RAW_RECV_OWN_MSGS refused: " + std::string(std::strerror(errno)));
  }
  const can_err_mask_t err_mask = CAN_ERR_MASK;
  if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof(err_mask)) != 0) {
    return fail_close(Status::io_error,
                      "CAN_RAW_ERR_FILTER refused: " + std::string(std::strerror(errno)));
  }
  // Best effort: the count of frames the kernel dropped for a full socket queue.
  (void)setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one));
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    return fail_close(Status::io_error, "bind failed: " + std::string(std::strerror(errno)) +
                                            " (is the interface up? `sudo ip link set " + ifname +
                                            " up`)");
  }
  r.bus = std::make_unique<SocketCanBus>(fd, spec, options);
  return r;
}

bool kernel_has_can() noexcept {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

bool interface_exists(std::string_view name) noexcept {
  char buf[IFNAMSIZ];
  if (name.empty() || name.size() >= sizeof(buf)) return false;
  std::memcpy(buf, name.data(), name.size());
  buf[name.size()] = '\0';
  return if_nametoindex(buf) != 0;
}

}  // namespace dservo::hal
