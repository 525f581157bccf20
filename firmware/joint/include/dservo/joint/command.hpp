// The command a joint sends its drive every cycle (RPDO1), as last decided: the controlword from
// the start-up sequence, the setpoint from the control step.
#pragma once

#include <cstdint>

#include "dservo/protocol/cia402.hpp"

namespace dservo::joint {

struct DriveCommand {
  uint16_t controlword = 0;
  int16_t setpoint_raw = 0;  // in the drive's voltage LSB (0x2012)
  double v_c_V = 0;          // the setpoint as quantised on the bus
  bool saturated = false;    // the control law's output was clipped

  // The zero command: the drive's power stage off ("disable voltage"), no setpoint. What a
  // joint sends whenever it may not drive its motor: start-up, fault, stop, leaving Operational.
  void zero() {
    controlword = protocol::cia402::cw::kCmdDisableVoltage;
    setpoint_raw = 0;
    v_c_V = 0;
  }
};

}  // namespace dservo::joint
