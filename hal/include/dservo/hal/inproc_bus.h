// The in-process bus: several CanBus endpoints in one process sharing a named hub, with the
// same semantics as the other backends (global order, own frames on request, receiver-side
// filters). For unit tests: deterministic, thread-safe. One mutex per hub orders the frames;
// that lock is acceptable here because this backend never runs a real control loop.
#pragma once

#include <string>

#include "dservo/hal/can.h"

namespace dservo::hal {

// Opens an endpoint on hub `name` (created on first use, destroyed with its last endpoint).
// Allocates the receive queue (options.rx_queue_frames) here, never later; a full queue drops
// the newest frame and counts it in rx_dropped. send() never blocks.
OpenResult open_inproc(const std::string& name, const CanBusOptions& options);

}  // namespace dservo::hal
