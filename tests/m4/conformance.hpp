// Conformance vectors of the control core: written on the host by conformance_gen (the host
// build's servo_apply), replayed on a target by conformance_replay (Cortex-M4F under
// qemu-system-arm; the same program runs on any hosted target).
//
// File layout (little-endian, packed, no padding between items):
//   FileHeader
//   per case: CaseHeader, config (config_size bytes: the host's ServoConfig<S>),
//             theta0 (angle_size), v0 (volt_size),
//             per step: ServoInput<S> (input_size), expected v_c (volt_size),
//                       expected theta_i (angle_size), expected flags (1 byte: bit 0 saturated,
//                       bit 1 valid)
// The configuration travels as the host's bytes, so a mismatch points at servo_apply itself,
// not at the configuration-time arithmetic; the sizes in the header guard the layout (the
// x86-64 SysV and AAPCS ABIs align every member of these structs alike).
#pragma once

#include <cstdint>

#include "dservo/control/servo.hpp"

namespace dservo::conformance {

constexpr std::uint32_t kMagic = 0x56435344u;  // "DSCV"
constexpr std::uint32_t kVersion = 1;

enum class ScalarSet : std::uint8_t { kFloat = 0, kDouble = 1, kFixed = 2 };

struct FileHeader {
  std::uint32_t magic;
  std::uint32_t version;
  std::uint32_t cases;
  std::uint32_t reserved;
};

struct CaseHeader {
  char name[32];
  std::uint8_t scalar;  // ScalarSet
  std::uint8_t scheme;  // 1..3
  std::uint16_t reserved;
  std::uint32_t steps;
  std::uint32_t config_size;
  std::uint32_t input_size;
  std::uint32_t volt_size;
  std::uint32_t angle_size;
};

template <class S>
struct Sizes {
  static constexpr std::uint32_t config = sizeof(control::ServoConfig<S>);
  static constexpr std::uint32_t input = sizeof(control::ServoInput<S>);
  static constexpr std::uint32_t volt = sizeof(typename S::volt);
  static constexpr std::uint32_t angle = sizeof(typename S::angle);
};

}  // namespace dservo::conformance
