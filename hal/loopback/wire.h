// The loopback bus wire format (private to hal/). One SOCK_SEQPACKET message is one record:
//   header: u16 length (whole record, bytes) | u8 type | u8 version
//   frame body: u32 id | u8 flags | u8 len | u16 reserved | u64 timestamp_ns | len data bytes
//   hello: u32 flags (kHello*); hello ack: u32 timing on | u32 nominal | u32 data | u32 kAck*
//   wait (virtual time, node to broker): u64 frames the node has read in all; it is about to
//     block in receive() and has reacted to all of them (see VirtualTimeBus)
// Several records may be sent or read with one sendmmsg/recvmmsg; each is still its own
// message.
// Host byte order: both ends are on the same machine. Every record is checked against its
// length and the CAN rules before use; a bad one is counted and discarded.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "dservo/hal/can.h"
#include "dservo/hal/loopback.h"

namespace dservo::hal::wire {

inline constexpr std::uint8_t kVersion = 2;
enum Type : std::uint8_t {
  kHello = 1,
  kHelloAck = 2,
  kFrame = 3,
  kStatsRequest = 4,
  kStatsReply = 5,
  kFilters = 6,  // a node's acceptance filters, applied by the broker before it delivers
  kWait = 7      // virtual time: the node has read everything and blocks
};

inline constexpr std::uint32_t kHelloOwn = 0x1;        // deliver my own frames back to me
inline constexpr std::uint32_t kHelloFd = 0x2;         // I take CAN FD frames
inline constexpr std::uint32_t kHelloMonitor = 0x4;    // statistics only, no frames
inline constexpr std::uint32_t kAckVirtualTime = 0x1;  // the bus runs on virtual time: report
                                                       // waits, and sends may be held until then
inline constexpr std::size_t kHelloAckSize = 4 + 16;
inline constexpr std::size_t kWaitSize = 4 + 8;

inline constexpr std::size_t kHeaderSize = 4;
inline constexpr std::size_t kFrameFixedSize = 16;
inline constexpr std::size_t kMaxFrameRecord = kHeaderSize + kFrameFixedSize + kCanFdMaxLen;
inline constexpr std::size_t kStatsFields = 18 + kFaultKinds;
inline constexpr std::size_t kStatsRecord = kHeaderSize + 8 * kStatsFields;
inline constexpr std::size_t kFilterEntrySize = 12;
inline constexpr std::size_t kMaxFiltersRecord =
    kHeaderSize + 4 + kCanMaxFilters * kFilterEntrySize;
inline constexpr std::size_t kMaxRecord =
    (kStatsRecord > kMaxFrameRecord ? kStatsRecord : kMaxFrameRecord) > kMaxFiltersRecord
        ? (kStatsRecord > kMaxFrameRecord ? kStatsRecord : kMaxFrameRecord)
        : kMaxFiltersRecord;

inline void put_header(std::uint8_t* buf, std::size_t length, std::uint8_t type) {
  const auto len16 = static_cast<std::uint16_t>(length);
  std::memcpy(buf, &len16, 2);
  buf[2] = type;
  buf[3] = kVersion;
}

// Checks the header against the received size; returns the type or 0 if the record is bad.
inline std::uint8_t check_header(const std::uint8_t* buf, std::size_t n) {
  if (n < kHeaderSize) return 0;
  std::uint16_t len16 = 0;
  std::memcpy(&len16, buf, 2);
  if (len16 != n || buf[3] != kVersion) return 0;
  return buf[2];
}

inline std::size_t encode_frame(const CanFrame& f, std::uint8_t* buf) {
  const std::size_t size = kHeaderSize + kFrameFixedSize + f.len;
  put_header(buf, size, kFrame);
  std::uint8_t* p = buf + kHeaderSize;
  std::memcpy(p, &f.id, 4);
  p[4] = f.flags;
  p[5] = f.len;
  p[6] = p[7] = 0;
  std::memcpy(p + 8, &f.timestamp_ns, 8);
  std::memcpy(p + 16, f.data.data(), f.len);
  return size;
}

// False for anything that is not a well-formed data/remote frame.
inline bool decode_frame(const std::uint8_t* buf, std::size_t n, CanFrame& f) {
  if (n < kHeaderSize + kFrameFixedSize) return false;
  const std::uint8_t* p = buf + kHeaderSize;
  CanFrame out;
  std::memcpy(&out.id, p, 4);
  out.flags = p[4];
  out.len = p[5];
  std::memcpy(&out.timestamp_ns, p + 8, 8);
  if (n != kHeaderSize + kFrameFixedSize + out.len || out.len > kCanFdMaxLen) return false;
  std::memcpy(out.data.data(), p + 16, out.len);
  if (check_frame(out, true) != Status::ok) return false;
  f = out;
  return true;
}

inline std::size_t encode_stats(const BusStats& s, std::uint8_t* buf) {
  std::uint64_t v[kStatsFields] = {s.frames_in,      s.frames_on_bus,
                                   s.bits_on_bus,    s.busy_ns,
                                   s.queue_overflow, s.rejected,
                                   s.deliveries,     s.receiver_overflow,
                                   s.elapsed_ns,     s.nodes,
                                   s.cycles,         s.cycle_overruns,
                                   s.max_cycle_bits, s.max_cycle_busy_ns,
                                   s.waves,          s.settle_timeouts,
                                   s.wall_ns,        0};
  for (std::size_t k = 0; k < kFaultKinds; ++k) v[18 + k] = s.injected[k];
  put_header(buf, kStatsRecord, kStatsReply);
  std::memcpy(buf + kHeaderSize, v, sizeof(v));
  return kStatsRecord;
}

inline bool decode_stats(const std::uint8_t* buf, std::size_t n, BusStats& s) {
  if (n != kStatsRecord) return false;
  std::uint64_t v[kStatsFields];
  std::memcpy(v, buf + kHeaderSize, sizeof(v));
  s.frames_in = v[0];
  s.frames_on_bus = v[1];
  s.bits_on_bus = v[2];
  s.busy_ns = v[3];
  s.queue_overflow = v[4];
  s.rejected = v[5];
  s.deliveries = v[6];
  s.receiver_overflow = v[7];
  s.elapsed_ns = v[8];
  s.nodes = static_cast<std::uint32_t>(v[9]);
  s.cycles = v[10];
  s.cycle_overruns = v[11];
  s.max_cycle_bits = v[12];
  s.max_cycle_busy_ns = v[13];
  s.waves = v[14];
  s.settle_timeouts = v[15];
  s.wall_ns = v[16];
  for (std::size_t k = 0; k < kFaultKinds; ++k) s.injected[k] = v[18 + k];
  return true;
}

inline std::size_t encode_wait(std::uint64_t consumed, std::uint8_t* buf) {
  put_header(buf, kWaitSize, kWait);
  std::memcpy(buf + kHeaderSize, &consumed, 8);
  return kWaitSize;
}

inline bool decode_wait(const std::uint8_t* buf, std::size_t n, std::uint64_t& consumed) {
  if (n != kWaitSize) return false;
  std::memcpy(&consumed, buf + kHeaderSize, 8);
  return true;
}

// "@dservo-canbus.NAME" in the abstract namespace; returns the address length.
std::size_t make_address(const std::string& name, void* sockaddr_un_out);

inline std::size_t encode_filters(const CanFilterTable& t, std::uint8_t* buf) {
  const std::size_t size = kHeaderSize + 4 + t.size() * kFilterEntrySize;
  put_header(buf, size, kFilters);
  const auto count = static_cast<std::uint32_t>(t.size());
  std::memcpy(buf + kHeaderSize, &count, 4);
  for (std::size_t i = 0; i < t.size(); ++i) {
    std::uint8_t* p = buf + kHeaderSize + 4 + i * kFilterEntrySize;
    std::memcpy(p, &t[i].id, 4);
    std::memcpy(p + 4, &t[i].mask, 4);
    p[8] = t[i].flags;
    p[9] = p[10] = p[11] = 0;
  }
  return size;
}

inline bool decode_filters(const std::uint8_t* buf, std::size_t n, CanFilterTable& t) {
  if (n < kHeaderSize + 4) return false;
  std::uint32_t count = 0;
  std::memcpy(&count, buf + kHeaderSize, 4);
  if (count > kCanMaxFilters || n != kHeaderSize + 4 + count * kFilterEntrySize) return false;
  CanFilterTable out;
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint8_t* p = buf + kHeaderSize + 4 + i * kFilterEntrySize;
    CanFilter f;
    std::memcpy(&f.id, p, 4);
    std::memcpy(&f.mask, p + 4, 4);
    f.flags = p[8];
    if (out.add(f) != Status::ok) return false;
  }
  t = out;
  return true;
}

}  // namespace dservo::hal::wire
