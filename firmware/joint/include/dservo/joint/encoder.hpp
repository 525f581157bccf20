// The motor encoder as the joint reads it: raw feedback fields to motor-side radians
// (theta = k_r q, the loops' quantity) and to joint-side radians. The one place of these
// conversions, so that every use rounds the same way.
#pragma once

#include <cstdint>

#include "dservo/protocol/arith.hpp"
#include "dservo/protocol/cyclic.hpp"

namespace dservo::joint {

struct Encoder {
  double rad_per_count = 0;  // 2 pi / counts per motor revolution
  double k_r = 1;            // gear ratio: theta = k_r q

  static Encoder make(uint32_t counts_per_rev, double k_r) {
    return Encoder{protocol::kTwoPi / static_cast<double>(counts_per_rev), k_r};
  }
  // Position 0x6064 (counts) -> theta [rad].
  double motor_rad(int32_t counts) const { return static_cast<double>(counts) * rad_per_count; }
  // Velocity field of TPDO1 (1/64 count per ms) -> theta' [rad/s].
  double motor_rad_s(int16_t velocity_raw) const {
    return static_cast<double>(protocol::velocity_from_raw(velocity_raw)) * rad_per_count;
  }
  double joint_rad(int32_t counts) const { return motor_rad(counts) / k_r; }
  double joint_rad_s(int16_t velocity_raw) const { return motor_rad_s(velocity_raw) / k_r; }
};

}  // namespace dservo::joint
