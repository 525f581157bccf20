// Opening a CAN bus from a spec string, for command lines (--bus SPEC) and runners.
//
//   socketcan:IFNAME[?opts]   a Linux SocketCAN interface (vcan0, can0, ...)
//   loopback:NAME[?opts]      the project's loopback bus, through a running `dservo-canbus NAME`
//   inproc:NAME[?opts]        an in-process bus (tests; endpoints of one process)
//
// opts, '&'-separated: own=1 (receive own frames), fd=1 (CAN FD), err=1 (deliver error
// frames), rxq=N (receive queue depth, inproc), wait_ms=N (loopback: wait up to N ms for the
// broker to appear). Unknown options are an error, so a typo is not silently ignored.
#pragma once

#include <string>
#include <string_view>

#include "dservo/hal/can.h"

namespace dservo::hal {

struct BusSpec {
  std::string backend;  // "socketcan", "loopback", "inproc"
  std::string name;     // interface or bus name
  CanBusOptions options;
  int wait_ms = 0;  // loopback only
};

bool parse_bus_spec(std::string_view spec, BusSpec& out, std::string& error);

// Never throws; on failure the result's error says what to do (see OpenResult).
OpenResult open_bus(std::string_view spec);

// Cheap probes for a runner choosing a default bus.
bool kernel_has_can() noexcept;                         // socket(AF_CAN, SOCK_RAW, CAN_RAW) works
bool interface_exists(std::string_view name) noexcept;  // a network interface of that name

}  // namespace dservo::hal
