// Worst-case frame lengths in bit times and the arbitration order of CAN: the timing half of
// the loopback bus model (pure arithmetic).
#include "dservo/hal/loopback.h"

namespace dservo::hal {

FrameBits worst_case_frame_bits(const CanFrame& f) noexcept {
  const bool ext = (f.flags & kCanFlagIde) != 0;
  const std::uint32_t n = f.len;
  FrameBits b;
  if ((f.flags & kCanFlagFdf) == 0) {
    // SOF, id, RTR/SRR+IDE(+ext id, RTR), reserved, DLC, data, CRC-15: all subject to stuffing
    const std::uint32_t data_bits = (f.flags & kCanFlagRtr) != 0 ? 0u : 8u * n;
    const std::uint32_t stuffable = (ext ? 54u : 34u) + data_bits;
    // at most one stuff bit per 4 bits after the first; then CRC delimiter, ACK (2), EOF (7)
    // and the 3-bit intermission, which are never stuffed
    b.arbitration_bits = stuffable + (stuffable - 1) / 4 + 13;
    return b;
  }
  // CAN FD (ISO 11898-1:2015): arbitration phase SOF..BRS at the nominal rate, then
  // ESI, DLC, data, stuff count and CRC (17 or 21 bits with fixed stuff bits) at the data rate
  // when BRS is set, and CRC delimiter, ACK, EOF, intermission back at the nominal rate.
  const std::uint32_t arb = ext ? 36u : 17u;
  const std::uint32_t dyn = 5u + 8u * n;
  const std::uint32_t crc = n <= 16 ? 17u : 21u;
  b.arbitration_bits = arb + (arb - 1) / 4 + 13;
  b.data_bits = dyn + dyn / 4 + 5 + crc + (crc + 3) / 4;
  if ((f.flags & kCanFlagBrs) == 0) {
    b.arbitration_bits += b.data_bits;
    b.data_bits = 0;
  }
  return b;
}

std::int64_t frame_duration_ns(const CanFrame& frame, const TimingConfig& timing) noexcept {
  const FrameBits b = worst_case_frame_bits(frame);
  auto span = [](std::uint64_t bits, std::uint64_t rate) -> std::uint64_t {
    if (bits == 0 || rate == 0) return 0;
    return (bits * 1000000000u + rate - 1) / rate;
  };
  return static_cast<std::int64_t>(span(b.arbitration_bits, timing.nominal_bitrate) +
                                   span(b.data_bits, timing.data_bitrate));
}

std::uint64_t arbitration_key(const CanFrame& f) noexcept {
  const bool ext = (f.flags & kCanFlagIde) != 0;
  const std::uint64_t rtr = (f.flags & kCanFlagRtr) != 0 ? 1u : 0u;
  if (!ext) {
    // base id, then RTR (std) in the place where an extended frame has its recessive SRR
    return (static_cast<std::uint64_t>(f.id & kCanStdIdMask) << 21) | (rtr << 20);
  }
  const std::uint64_t base = (f.id >> 18) & kCanStdIdMask;
  const std::uint64_t low = f.id & 0x3ffffu;
  return (base << 21) | (1u << 20) | (1u << 19) | (low << 1) | rtr;
}

}  // namespace dservo::hal
