// The object dictionary of the joint controller (node 0x40 + j) as a commandable servo on the
// system bus: a CiA 402-style device that a supervisor commands in profile position (PP) and
// cyclic synchronous position (CSP). The table is the one source of the EDS file
// (firmware/protocol/dservo-joint.eds, checked against it by a test), of the SDO server's
// answers and of the fixed PDO mappings that system.hpp encodes. The full table with meanings
// is in README.md ("Joint controller object dictionary").
//
// Units (joint side, every object): position 1 LSB = 1e-7 rad; velocity 1 LSB = 1e-6 rad/s;
// acceleration 1 LSB = 1e-3 rad/s^2; jerk 1 LSB = 1e-3 rad/s^3; time ms; torque offset 1 LSB =
// 0x2104 uN m (default 10000 = 0.01 N m).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/object_dictionary.hpp"

namespace dservo::protocol::controller_od {

inline constexpr double kPositionLsb_rad = 1e-7;
inline constexpr double kVelocityLsb_rad_s = 1e-6;
inline constexpr double kAccelerationLsb_rad_s2 = 1e-3;
inline constexpr double kJerkLsb_rad_s3 = 1e-3;
inline constexpr double kFollowingErrorScaledLsb_rad = 1e-6;  // 0x2105 (TPDO1)
inline constexpr uint32_t kTorqueLsbDefault_uNm = 10000u;     // 0x2104 default: 0.01 N m
inline constexpr uint32_t kTorqueLsbMin_uNm = 1u;
inline constexpr uint32_t kTorqueLsbMax_uNm = 1000000u;

// Modes of operation 0x6060 / 0x6061 (CiA 402 values).
inline constexpr int8_t kModeNone = 0;  // no mode: the joint holds where it is
inline constexpr int8_t kModeProfilePosition = 1;
inline constexpr int8_t kModeCyclicSyncPosition = 8;
inline constexpr bool mode_supported(int64_t m) {
  return m == kModeNone || m == kModeProfilePosition || m == kModeCyclicSyncPosition;
}
// Motion profile type 0x6086.
inline constexpr int16_t kProfileTrapezoid = 0;  // CiA 402 "linear ramp": 0x6081/0x6083/0x6084
inline constexpr int16_t kProfileQuintic = -1;   // manufacturer: quintic, duration 0x2100

namespace index {
inline constexpr uint16_t kDeviceType = 0x1000u;
inline constexpr uint16_t kErrorRegister = 0x1001u;
inline constexpr uint16_t kConsumerHeartbeatTime = 0x1016u;  // the supervisor's heartbeat
inline constexpr uint16_t kProducerHeartbeatTime = 0x1017u;
inline constexpr uint16_t kIdentity = 0x1018u;
inline constexpr uint16_t kSyncCounterOverflow = 0x1019u;  // of the drive bus SYNC (time base)
inline constexpr uint16_t kErrorBehaviour = 0x1029u;
inline constexpr uint16_t kRpdoCommBase = 0x1400u;     // 0x1400..0x1403
inline constexpr uint16_t kRpdoMappingBase = 0x1600u;  // 0x1600..0x1603
inline constexpr uint16_t kTpdoCommBase = 0x1800u;     // 0x1800..0x1801
inline constexpr uint16_t kTpdoMappingBase = 0x1A00u;  // 0x1A00..0x1A01
inline constexpr uint16_t kMoveDuration = 0x2100u;     // ms, quintic set-point (RPDO2)
inline constexpr uint16_t kMoveStartSync = 0x2101u;    // SYNC counter of the start (RPDO1)
inline constexpr uint16_t kAccelerationOffset = 0x2102u;  // stream knot q'' (RPDO4)
inline constexpr uint16_t kStreamGapLimit = 0x2103u;      // knots
inline constexpr uint16_t kTorqueOffsetResolution = 0x2104u;  // uN m per LSB of 0x60B2
inline constexpr uint16_t kFollowingErrorScaled = 0x2105u;    // 1 urad, saturating (TPDO1)
inline constexpr uint16_t kStreamGapCounter = 0x2106u;        // knots (TPDO1)
inline constexpr uint16_t kSetpointId = 0x2107u;  // 1 RPDO1, 2 RPDO2, 3 accepted (TPDO2)
inline constexpr uint16_t kKnotTag = 0x2108u;     // 1 low nibble (RPDO3), 2 high nibble (RPDO4)
inline constexpr uint16_t kStreamWindow = 0x2109u;  // knots ahead a joint accepts (const)
inline constexpr uint16_t kStopJerk = 0x210Au;      // jerk bound of every controlled stop
inline constexpr uint16_t kE2ERpdoBase = 0x2F10u;   // 0x2F10..0x2F13: CRC, alive counter
inline constexpr uint16_t kE2ETpdoBase = 0x2F20u;   // 0x2F20..0x2F21
inline constexpr uint16_t kErrorCode = 0x603Fu;
inline constexpr uint16_t kControlword = 0x6040u;
inline constexpr uint16_t kStatusword = 0x6041u;
inline constexpr uint16_t kQuickStopOptionCode = 0x605Au;
inline constexpr uint16_t kFaultReactionOptionCode = 0x605Eu;
inline constexpr uint16_t kModesOfOperation = 0x6060u;
inline constexpr uint16_t kModesOfOperationDisplay = 0x6061u;
inline constexpr uint16_t kPositionActualValue = 0x6064u;
inline constexpr uint16_t kFollowingErrorWindow = 0x6065u;
inline constexpr uint16_t kFollowingErrorTimeout = 0x6066u;
inline constexpr uint16_t kPositionWindow = 0x6067u;
inline constexpr uint16_t kPositionWindowTime = 0x6068u;
inline constexpr uint16_t kTargetPosition = 0x607Au;
inline constexpr uint16_t kSoftwarePositionLimit = 0x607Du;
inline constexpr uint16_t kProfileVelocity = 0x6081u;
inline constexpr uint16_t kProfileAcceleration = 0x6083u;
inline constexpr uint16_t kProfileDeceleration = 0x6084u;
inline constexpr uint16_t kQuickStopDeceleration = 0x6085u;
inline constexpr uint16_t kMotionProfileType = 0x6086u;
inline constexpr uint16_t kVelocityOffset = 0x60B1u;
inline constexpr uint16_t kTorqueOffset = 0x60B2u;
inline constexpr uint16_t kInterpolationTimePeriod = 0x60C2u;
inline constexpr uint16_t kFollowingErrorActual = 0x60F4u;
inline constexpr uint16_t kSupportedDriveModes = 0x6502u;
}  // namespace index

// 0x1018 sub 2: product code of the joint controller (the drive is 0x00000402).
inline constexpr uint32_t kProductCode = 0x00000440u;
// 0x6502: bit 0 PP, bit 7 CSP (CiA 402).
inline constexpr uint32_t kSupportedModes = (1u << 0) | (1u << 7);
// 0x1016 sub 1 default: the supervisor (node 0x7F), 250 ms (two and a half of its 100 ms
// heartbeats).
inline constexpr uint32_t kDefaultConsumerEntry = (0x7Fu << 16) | 250u;
// 0x1800 sub 2 default: the slot period S = 6 cycles (one own slot per joint for up to six).
inline constexpr uint8_t kDefaultSlotPeriod = 6u;
// 0x60C2 sub 1 default: a knot every 4 ms (6 joints fit one system bus; 2 ms for 3 joints).
inline constexpr uint8_t kDefaultInterpolationPeriod_ms = 4u;
// 0x2109: knots ahead of the current SYNC a joint accepts (its ring holds this many plus the
// knot in force).
inline constexpr uint8_t kStreamWindowKnots = 3u;
// 0x2103: stream gap limit range (the E2E alive counter binds knots for gaps below 15).
inline constexpr uint8_t kStreamGapLimitMax = 12u;

// PDO mapping word (CiA 301): index << 16 | subindex << 8 | length in bits.
inline constexpr uint32_t map_word(uint16_t idx, uint8_t sub, uint8_t bits) {
  return (static_cast<uint32_t>(idx) << 16) | (static_cast<uint32_t>(sub) << 8) | bits;
}

// CiA 306 object types of the EDS (the index-level description of the table).
enum class ObjectKind : uint8_t { kVar = 7, kArray = 8, kRecord = 9 };
struct ObjectInfo {
  uint16_t index;
  ObjectKind kind;
  const char* name;  // ParameterName of the object (sub-entries carry their own)
};

inline constexpr std::size_t kEntryCount = 133;
inline constexpr std::size_t kObjectCount = 60;
const std::array<od::Entry, kEntryCount>& entries();
const std::array<ObjectInfo, kObjectCount>& objects();
const od::Table& table();  // for sdo::serve (with the rule below)

// The value rule beyond min/max (SDO abort code, 0 = allowed): modes and option codes from
// their sets; the slot period 0x1800 sub 2 and the interpolation period 0x60C2 sub 1 divide the
// SYNC overflow 0x1019 (and 0x1019 keeps dividing by them), the SYNC start value is at most
// 0x1019 (0x06040043 otherwise); the software position limits keep min < max (0x06090036).
uint32_t value_rule(const od::Table& t, const int64_t* values, std::size_t entry, int64_t value);

struct Store {
  std::array<int64_t, kEntryCount> values{};
};
void reset_to_defaults(Store& s, uint8_t node_id);
// Direct access for the joint itself (no access check; clamped to the range).
bool set(Store& s, uint16_t index, uint8_t subindex, int64_t value);
bool get(const Store& s, uint16_t index, uint8_t subindex, int64_t& value);
int64_t value_or(const Store& s, uint16_t index, uint8_t subindex, int64_t fallback);

// The device state the SDO server is given (which objects may be written).
inline constexpr od::DeviceState device_state(nmt::NodeState nmt_state, cia402::State s) {
  if (s == cia402::State::kOperationEnabled || s == cia402::State::kQuickStopActive ||
      s == cia402::State::kFaultReactionActive) {
    return od::DeviceState::kMotion;
  }
  return nmt_state == nmt::NodeState::kOperational ? od::DeviceState::kOperational
                                                   : od::DeviceState::kPreOperational;
}

// The fixed PDO mappings, read from the table (0x14xx/0x16xx, 0x18xx/0x1Axx).
struct MappedField {
  uint16_t index;
  uint8_t subindex;
  uint8_t bits;
};
struct PdoMapping {
  uint16_t comm_index;  // 0x1400.. / 0x1800..
  uint16_t map_index;   // 0x1600.. / 0x1A00..
  uint32_t cob_base;    // COB-ID = cob_base + node id
  uint8_t count;        // mapped fields
  std::array<MappedField, 8> fields;
  uint8_t total_bits;
};
inline constexpr std::size_t kRpdoCount = 4;
inline constexpr std::size_t kTpdoCount = 2;
// k = 0..3: RPDO1..RPDO4; k = 0..1: TPDO1..TPDO2.
PdoMapping rpdo_mapping(std::size_t k);
PdoMapping tpdo_mapping(std::size_t k);

}  // namespace dservo::protocol::controller_od
