// The SocketCAN backend: AF_CAN raw sockets on a Linux interface (can0, vcan0, ...).
#pragma once

#include <string>

#include "dservo/hal/can.h"

namespace dservo::hal {

// Binds a raw socket to `ifname`. With options.fd the interface must have the CAN FD MTU (72);
// otherwise the open fails with a message saying so. Error frames are always subscribed to
// (CAN_RAW_ERR_FILTER) to keep state() and counters() current; they reach receive() only with
// options.error_frames. Messages name the remedy (no CAN in the kernel, no such interface).
OpenResult open_socketcan(const std::string& ifname, const CanBusOptions& options);

}  // namespace dservo::hal
