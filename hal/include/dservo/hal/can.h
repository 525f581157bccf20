// The CAN bus interface of dservo, shaped like Zephyr's can.h (hal/README.md): a
// frame struct with flags, a fixed-size acceptance filter table, a bus-state enum, error
// counters, explicit timeouts and status returns.
//
// Contracts shared by every backend (socketcan, loopback, inproc):
//  * Every frame a node sends reaches every other node of the bus, all nodes seeing the same
//    global order; the sender gets its own frames back only if it opened the bus with
//    CanBusOptions::receive_own (SocketCAN's CAN_RAW_RECV_OWN_MSGS).
//  * Filters apply at the receiver. An empty filter table accepts every frame (SocketCAN's
//    default); otherwise a frame is received if any filter matches it.
//  * Error frames (kCanFlagErr) are received only with CanBusOptions::error_frames and are not
//    subject to the filter table; they update state() and counters() either way.
//  * send()/receive() never allocate, never throw, and are meant for one thread per endpoint.
//  * A frame that breaks CAN rules is rejected with Status::invalid_frame and counted, never
//    put on the bus; a malformed frame arriving from the bus is counted and dropped.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "dservo/hal/clock.h"
#include "dservo/hal/status.h"

namespace dservo::hal {

// ---- frame -----------------------------------------------------------------------------------

inline constexpr std::uint8_t kCanFlagIde = 0x01;  // 29-bit extended identifier
inline constexpr std::uint8_t kCanFlagRtr = 0x02;  // remote transmission request (classic only)
inline constexpr std::uint8_t kCanFlagFdf = 0x04;  // CAN FD frame
inline constexpr std::uint8_t kCanFlagBrs = 0x08;  // FD bit-rate switch (data phase faster)
inline constexpr std::uint8_t kCanFlagEsi = 0x10;  // FD error state indicator (sender passive)
inline constexpr std::uint8_t kCanFlagErr = 0x20;  // error frame: id holds the error class
inline constexpr std::uint8_t kCanFlagsAll = 0x3f;

inline constexpr std::uint32_t kCanStdIdMask = 0x7ffu;
inline constexpr std::uint32_t kCanExtIdMask = 0x1fffffffu;
inline constexpr std::size_t kCanMaxLen = 8;
inline constexpr std::size_t kCanFdMaxLen = 64;

struct CanFrame {
  std::uint32_t id = 0;    // 11 bits, or 29 with kCanFlagIde; error class bits for kCanFlagErr
  std::uint8_t flags = 0;  // kCanFlag* bits
  std::uint8_t len = 0;    // payload bytes: 0..8, or one of 12,16,20,24,32,48,64 for FD
  std::uint8_t reserved[2] = {0, 0};
  TimeNs timestamp_ns = 0;  // receive time on the backend's clock, 0 if the backend has none
  std::array<std::uint8_t, kCanFdMaxLen> data{};
};

// DLC <-> length (ISO 11898-1: DLC 9..15 mean 12,16,20,24,32,48,64 bytes in CAN FD).
std::uint8_t can_dlc_to_len(std::uint8_t dlc) noexcept;
// The smallest DLC whose length holds `len` bytes (len > 64 gives 15).
std::uint8_t can_len_to_dlc(std::size_t len) noexcept;
// True if `len` is a length a frame can have on the wire (FD lengths only with fd).
bool can_len_valid(std::size_t len, bool fd) noexcept;

// Checks a frame against the CAN rules: id range for its format, length, flags (BRS/ESI only
// with FDF, no RTR with FDF, FDF only if fd_allowed, no error frames from applications).
Status check_frame(const CanFrame& frame, bool fd_allowed) noexcept;

// ---- filters ---------------------------------------------------------------------------------

inline constexpr std::uint8_t kCanFilterIde = 0x01;  // the filter matches extended ids only
                                                     // (without it: standard ids only)
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;  // bits that must equal `id`; 0 matches every id of the format
  std::uint8_t flags = 0;  // kCanFilterIde
};

// True if `filter` accepts `frame` (never true for error frames).
bool can_filter_matches(const CanFilter& filter, const CanFrame& frame) noexcept;

inline constexpr std::size_t kCanMaxFilters = 16;

// A fixed-size table of acceptance filters: no allocation, copyable.
class CanFilterTable {
 public:
  // Status::no_space when full, Status::invalid_argument for an id/mask outside the format.
  Status add(const CanFilter& filter) noexcept;
  void clear() noexcept { count_ = 0; }
  std::size_t size() const noexcept { return count_; }
  const CanFilter& operator[](std::size_t i) const noexcept { return filters_[i]; }
  // Empty table: every data frame passes. Error frames never pass here (see file comment).
  bool accepts(const CanFrame& frame) const noexcept;

 private:
  std::array<CanFilter, kCanMaxFilters> filters_{};
  std::size_t count_ = 0;
};

// ---- bus state and errors --------------------------------------------------------------------

enum class CanBusState : std::uint8_t {
  error_active,
  error_warning,  // an error counter reached 96
  error_passive,  // an error counter reached 128
  bus_off,        // transmit error counter passed 255: the node takes no part in the bus
  stopped,        // the bus is closed or its peer went away
};
const char* to_string(CanBusState state) noexcept;

struct CanErrorCounters {
  std::uint8_t tx_errors = 0;      // transmit error counter (TEC), from the controller
  std::uint8_t rx_errors = 0;      // receive error counter (REC), from the controller
  std::uint64_t rx_dropped = 0;    // frames lost because the receive queue was full
  std::uint64_t rx_rejected = 0;   // malformed frames from the bus, counted and discarded
  std::uint64_t tx_rejected = 0;   // frames refused by send() (invalid_frame/not_supported)
  std::uint64_t error_frames = 0;  // error frames seen (whether delivered or not)
};

// Error classes carried in CanFrame::id of an error frame. The bit layout is the one of
// Linux's <linux/can/error.h>, so the socketcan backend passes them through unchanged; data[]
// holds the details in the same layout (data[1]: controller state, data[6]/[7]: TEC/REC).
inline constexpr std::uint32_t kCanErrTxTimeout = 0x001;
inline constexpr std::uint32_t kCanErrLostArb = 0x002;
inline constexpr std::uint32_t kCanErrCtrl = 0x004;
inline constexpr std::uint32_t kCanErrProt = 0x008;
inline constexpr std::uint32_t kCanErrTrx = 0x010;
inline constexpr std::uint32_t kCanErrAck = 0x020;
inline constexpr std::uint32_t kCanErrBusOff = 0x040;
inline constexpr std::uint32_t kCanErrBusError = 0x080;
inline constexpr std::uint32_t kCanErrRestarted = 0x100;
inline constexpr std::uint32_t kCanErrCounters = 0x200;
// data[1] bits for kCanErrCtrl
inline constexpr std::uint8_t kCanErrCtrlRxOverflow = 0x01;
inline constexpr std::uint8_t kCanErrCtrlTxOverflow = 0x02;
inline constexpr std::uint8_t kCanErrCtrlRxWarning = 0x04;
inline constexpr std::uint8_t kCanErrCtrlTxWarning = 0x08;
inline constexpr std::uint8_t kCanErrCtrlRxPassive = 0x10;
inline constexpr std::uint8_t kCanErrCtrlTxPassive = 0x20;
inline constexpr std::uint8_t kCanErrCtrlActive = 0x40;

// Folds one error frame into a bus state and counters: the pure part of error handling,
// shared by the backends and tested on its own. Non-error frames leave both unchanged.
void apply_error_frame(const CanFrame& frame, CanBusState& state,
                       CanErrorCounters& counters) noexcept;

// ---- timeouts --------------------------------------------------------------------------------

// An explicit timeout: no_wait() polls, forever() blocks, anything else waits up to ns.
struct Timeout {
  std::int64_t ns = 0;  // < 0 means forever
  static constexpr Timeout no_wait() noexcept { return Timeout{0}; }
  static constexpr Timeout forever() noexcept { return Timeout{-1}; }
  static constexpr Timeout from_ns(std::int64_t v) noexcept { return Timeout{v < 0 ? 0 : v}; }
  static constexpr Timeout from_us(std::int64_t v) noexcept { return from_ns(v * 1000); }
  static constexpr Timeout from_ms(std::int64_t v) noexcept { return from_ns(v * 1000000); }
  constexpr bool is_forever() const noexcept { return ns < 0; }
  constexpr bool is_no_wait() const noexcept { return ns == 0; }
};

// ---- the bus ---------------------------------------------------------------------------------

struct CanBusOptions {
  bool receive_own = false;           // also receive the frames this endpoint sent
  bool fd = false;                    // enable CAN FD frames (fails to open where unsupported)
  bool error_frames = false;          // deliver error frames to receive()
  std::size_t rx_queue_frames = 256;  // receive queue depth (inproc; socket buffers elsewhere)
};

class CanBus {
 public:
  virtual ~CanBus() = default;
  // Queues one frame for transmission; waits up to `timeout` for room in the transmit queue.
  // Status::timeout if there was none, bus_off, disconnected, invalid_frame, not_supported.
  virtual Status send(const CanFrame& frame, Timeout timeout) noexcept = 0;
  // Takes the next accepted frame; Status::timeout if none arrived within `timeout`.
  virtual Status receive(CanFrame& frame, Timeout timeout) noexcept = 0;
  // Replaces the filter table (a slow-path call; the backend copies the table).
  virtual Status set_filters(const CanFilterTable& filters) noexcept = 0;
  virtual CanBusState state() const noexcept = 0;
  virtual CanErrorCounters counters() const noexcept = 0;
  virtual bool fd_enabled() const noexcept = 0;
  // The spec the bus was opened with, e.g. "socketcan:vcan0".
  virtual const char* name() const noexcept = 0;
};

// What open_bus() and the backends' open functions return. On failure `bus` is null and
// `error` says what went wrong and what to do about it.
struct OpenResult {
  std::unique_ptr<CanBus> bus;
  Status status = Status::ok;
  std::string error;
  explicit operator bool() const noexcept { return bus != nullptr; }
};

}  // namespace dservo::hal
