// Small arithmetic both ends of the bus share: the saturating add of every counter a node
// reports (counters stop at UINT32_MAX, never wrap), and 2 pi for the encoder's counts per motor
// revolution (position 0x6064 is in counts, 0x608F sub 1 gives the counts per revolution).
#pragma once

#include <cstdint>

namespace dservo::protocol {

inline constexpr double kTwoPi = 6.283185307179586;

inline constexpr uint32_t sat_add(uint32_t a, uint32_t b) {
  return a > UINT32_MAX - b ? UINT32_MAX : a + b;
}
inline constexpr void sat_increment(uint32_t& c) {
  if (c != UINT32_MAX) ++c;
}

}  // namespace dservo::protocol
