// CiA 301 emergency object (EMCY): COB-ID 0x080 + node, DLC 8:
//   bytes 0-1 emergency error code (little-endian), byte 2 error register 0x1001,
//   bytes 3-7 manufacturer-specific error field.
// Error code values: CiA 301 (communication, generic classes) and CiA 402 (drive specific).
#pragma once

#include <array>
#include <cstdint>

#include "dservo/protocol/frame.hpp"

namespace dservo::protocol::emcy {

namespace code {
inline constexpr uint16_t kNoError = 0x0000u;                // CiA 301: error reset or no error
inline constexpr uint16_t kGeneric = 0x1000u;                // CiA 301: generic error
inline constexpr uint16_t kContinuousOverCurrent = 0x2310u;  // CiA 402
inline constexpr uint16_t kShortCircuit = 0x2320u;           // CiA 402: short circuit/earth leakage
inline constexpr uint16_t kDcLinkOverVoltage = 0x3210u;      // CiA 402
inline constexpr uint16_t kDcLinkUnderVoltage = 0x3220u;     // CiA 402
inline constexpr uint16_t kExcessTemperatureDevice = 0x4210u;  // CiA 402
inline constexpr uint16_t kDeviceHardware = 0x5000u;           // CiA 301: device hardware
inline constexpr uint16_t kInternalSoftware = 0x6100u;         // CiA 301: internal software
inline constexpr uint16_t kSensor = 0x7300u;                   // CiA 301: sensor (position encoder)
inline constexpr uint16_t kCanOverrun = 0x8110u;       // CiA 301: CAN overrun (objects lost)
inline constexpr uint16_t kCanErrorPassive = 0x8120u;  // CiA 301
inline constexpr uint16_t kHeartbeat = 0x8130u;        // CiA 301: life guard / heartbeat error
inline constexpr uint16_t kRecoveredBusOff = 0x8140u;  // CiA 301
inline constexpr uint16_t kProtocol = 0x8200u;         // CiA 301: protocol error (generic);
                                                       // here: RPDO1 failed the E2E check
inline constexpr uint16_t kPdoLength = 0x8210u;        // CiA 301: PDO not processed, length
inline constexpr uint16_t kRpdoTimeout = 0x8250u;      // CiA 301: RPDO timeout (stale command)
inline constexpr uint16_t kFollowingError = 0x8611u;   // CiA 402: following error
inline constexpr uint16_t kReferenceLimit = 0x8612u;   // CiA 402: reference limit
inline constexpr uint16_t kDeviceSpecific = 0xFF00u;   // CiA 301: device specific
}  // namespace code

// Error register 0x1001 bits (CiA 301). Bit 0 is set whenever any error is present.
namespace reg {
inline constexpr uint8_t kGeneric = 1u << 0;
inline constexpr uint8_t kCurrent = 1u << 1;
inline constexpr uint8_t kVoltage = 1u << 2;
inline constexpr uint8_t kTemperature = 1u << 3;
inline constexpr uint8_t kCommunication = 1u << 4;  // overrun, error state
inline constexpr uint8_t kDeviceProfile = 1u << 5;  // device profile specific (CiA 402)
inline constexpr uint8_t kReserved = 1u << 6;       // always 0
inline constexpr uint8_t kManufacturer = 1u << 7;
}  // namespace reg

// The error register bits an error code sets, from its class (the code's leading digits, CiA
// 301): 2xxx current, 3xxx voltage, 4xxx temperature, 81xx/82xx communication, 86xx (CiA 402
// monitoring of the drive) device profile, FFxx manufacturer; plus the generic bit for any code
// but 0x0000.
uint8_t error_register_bits(uint16_t error_code);

struct Emergency {
  uint16_t error_code = code::kNoError;
  uint8_t error_register = 0;
  std::array<uint8_t, 5> manufacturer{};  // project use: byte 3 = E2E status or 0
};

// The joint controller's use of the manufacturer field (README, "System bus frames"):
// byte 3 the fault kind (the firmware's FaultKind number), bytes 4..5 a detail, little-endian.
inline void set_controller_fault(Emergency& e, uint8_t kind, uint16_t detail) {
  e.manufacturer[0] = kind;
  e.manufacturer[1] = static_cast<uint8_t>(detail & 0xFFu);
  e.manufacturer[2] = static_cast<uint8_t>(detail >> 8);
}
inline uint8_t controller_fault_kind(const Emergency& e) { return e.manufacturer[0]; }
inline uint16_t controller_fault_detail(const Emergency& e) {
  return static_cast<uint16_t>(e.manufacturer[1] | e.manufacturer[2] << 8);
}

bool encode_emcy(uint8_t node_id, const Emergency& e, Frame& out);  // false: invalid node id
// False unless id is 0x081..0x0FF, len == 8 and the reserved bit 6 of the error register is 0
// (encode_emcy never sets it). Writes the sender's node id. Every accepted frame round-trips:
// encode_emcy(node_id, out) gives the same bytes.
bool decode_emcy(const Frame& f, uint8_t& node_id, Emergency& out);

}  // namespace dservo::protocol::emcy
