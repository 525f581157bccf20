// The one bridge between the protocol's frame (protocol::Frame) and the HAL's (hal::CanFrame),
// with the one acceptance rule of the bus: only classic base-format data frames of at most 8
// bytes are protocol frames. Anything else that arrives (an extended identifier, a remote
// request, a CAN FD frame, an error frame, a base identifier above 0x7FF, more than 8 bytes) is
// rejected and counted, never handed on. The thin hal adapter of buslink: everything else of
// buslink is pure and does not know the HAL.
#pragma once

#include <cstddef>
#include <cstdint>

#include "dservo/buslink/filters.hpp"
#include "dservo/hal/can.h"
#include "dservo/protocol/frame.hpp"

namespace dservo::buslink {

enum class FrameCheck : uint8_t {
  kOk,
  kExtended,  // 29-bit identifier
  kRemote,    // remote transmission request
  kFd,        // CAN FD frame
  kError,     // error frame
  kBadId,     // base-format identifier above 0x7FF
  kTooLong,   // more than 8 data bytes
};
// The acceptance rule (the first reason that applies, in the order of FrameCheck).
FrameCheck check_protocol_frame(const hal::CanFrame& h);

// hal -> protocol. False (and `out` untouched) unless check_protocol_frame(h) is kOk.
bool to_protocol(const hal::CanFrame& h, protocol::Frame& out);
// protocol -> hal. False (and `out` untouched) for a frame the protocol never makes: an id above
// 0x7FF or more than 8 bytes.
bool to_hal(const protocol::Frame& f, hal::CanFrame& out);

// Frames the rule rejected, by reason; saturating.
struct BridgeCounters {
  uint64_t rejected = 0;  // all of the below
  uint64_t extended = 0, remote = 0, fd = 0, error = 0, bad_id = 0, too_long = 0;
};

// The end-of-run line about the frames the rule rejected, e.g. "3 frames on the bus were not
// protocol frames and were not acted on (extended 2, remote 1)", into buf; its length, 0 (and
// nothing written) when none were rejected.
std::size_t describe(const BridgeCounters& c, char* buf, std::size_t size);

// to_protocol with counting: one per receiving endpoint.
class FrameBridge {
 public:
  bool to_protocol(const hal::CanFrame& h, protocol::Frame& out);
  const BridgeCounters& counters() const { return counters_; }

 private:
  BridgeCounters counters_{};
};

// The filter table accepting exactly the ids of `ids` (base format). hal::Status::no_space if
// the table cannot hold them.
hal::Status filter_table(const CobIdList& ids, hal::CanFilterTable& out);

}  // namespace dservo::buslink
