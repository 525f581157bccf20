// Status codes of the hardware abstraction layer. Every call on the loop path returns one of
// these instead of throwing (hal/README.md).
#pragma once

#include <cstdint>

namespace dservo::hal {

enum class Status : std::uint8_t {
  ok = 0,
  timeout,           // nothing happened within the timeout (also: no frame on a 0 = poll call)
  invalid_frame,     // the frame breaks CAN rules (id range, length, flag combination)
  invalid_argument,  // a bad parameter other than a frame (spec string, filter, period)
  not_supported,     // e.g. a CAN FD frame on a bus opened without FD
  no_space,          // a fixed-size table is full (filter table)
  bus_off,           // the controller is bus-off: frames cannot be sent
  disconnected,      // the peer (loopback broker, inproc hub) went away
  no_device,         // the interface or bus does not exist
  io_error,          // an unexpected system error; the backend counts it
};

// A short, stable, lower-case name ("timeout"); never null.
const char* to_string(Status status) noexcept;

}  // namespace dservo::hal
