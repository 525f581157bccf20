// Payload of the cyclic test frames: u32 sequence | u8 stream | u8 spare | u16 CRC-16/CCITT of
// bytes 0..5. The CRC detects every single-bit flip, which is what the corrupt fault does.
#pragma once

#include <cstdint>

#include "dservo/hal/can.h"

namespace hal_test {

inline std::uint16_t crc16_ccitt(const std::uint8_t* p, int n) {
  std::uint16_t crc = 0xffff;
  for (int i = 0; i < n; ++i) {
    crc = static_cast<std::uint16_t>(crc ^ (p[i] << 8));
    for (int b = 0; b < 8; ++b) {
      crc = (crc & 0x8000) != 0 ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                                : static_cast<std::uint16_t>(crc << 1);
    }
  }
  return crc;
}

inline void put_payload(dservo::hal::CanFrame& f, std::uint32_t seq, std::uint8_t stream) {
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(seq);
  f.data[1] = static_cast<std::uint8_t>(seq >> 8);
  f.data[2] = static_cast<std::uint8_t>(seq >> 16);
  f.data[3] = static_cast<std::uint8_t>(seq >> 24);
  f.data[4] = stream;
  f.data[5] = 0;
  const std::uint16_t crc = crc16_ccitt(f.data.data(), 6);
  f.data[6] = static_cast<std::uint8_t>(crc);
  f.data[7] = static_cast<std::uint8_t>(crc >> 8);
}

// False if the frame is not an intact payload.
inline bool get_payload(const dservo::hal::CanFrame& f, std::uint32_t& seq, std::uint8_t& stream) {
  if (f.len != 8) return false;
  const std::uint16_t crc = crc16_ccitt(f.data.data(), 6);
  if (f.data[6] != static_cast<std::uint8_t>(crc) ||
      f.data[7] != static_cast<std::uint8_t>(crc >> 8)) {
    return false;
  }
  seq = static_cast<std::uint32_t>(f.data[0] | f.data[1] << 8 | f.data[2] << 16) |
        static_cast<std::uint32_t>(f.data[3]) << 24;
  stream = f.data[4];
  return true;
}

}  // namespace hal_test
