// The object dictionary of the emulated drive amplifier: a constant table of every object the
// drive serves (index, subindex, type, access, range, default), and a value store the drive owns.
// The full table with meanings is in README.md ("Object dictionary").
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace dservo::protocol::od {

enum class DataType : uint8_t {
  kInteger8,
  kInteger16,
  kInteger32,
  kUnsigned8,
  kUnsigned16,
  kUnsigned32
};
inline constexpr uint8_t size_bytes(DataType t) {
  switch (t) {
    case DataType::kInteger8:
    case DataType::kUnsigned8:
      return 1;
    case DataType::kInteger16:
    case DataType::kUnsigned16:
      return 2;
    case DataType::kInteger32:
    case DataType::kUnsigned32:
      return 4;
  }
  return 0;
}
inline constexpr bool is_signed(DataType t) {
  return t == DataType::kInteger8 || t == DataType::kInteger16 || t == DataType::kInteger32;
}

// CiA 301 access types. kConst and kRo reject writes (abort 0x06010002). kRww (EDS "rww"):
// process data written by its E2E-protected RPDO only; an SDO may read it, and an SDO write is
// refused with 0x08000020 so that nothing unprotected reaches the motion.
enum class Access : uint8_t { kRo, kWo, kRw, kConst, kRww };

// The device states an SDO write can be allowed in (Entry::writable_in is a mask of them):
// NMT Pre-operational (or Stopped), NMT Operational without motion, and motion (CiA 402
// Operation enabled, Quick stop active, Fault reaction active: the power stage is on). An object
// that scales or supervises the motion (a resolution, a period, a heartbeat, a limit) is not
// writable in motion, so nothing changes silently under a moving joint (abort 0x08000022).
enum class DeviceState : uint8_t { kPreOperational = 0, kOperational = 1, kMotion = 2 };
inline constexpr uint8_t kWritablePreOperational = 1u << 0;
inline constexpr uint8_t kWritableOperational = 1u << 1;
inline constexpr uint8_t kWritableMotion = 1u << 2;
inline constexpr uint8_t kWritableAlways = 0x07u;
inline constexpr uint8_t kWritableAtStandstill = kWritablePreOperational | kWritableOperational;
inline constexpr uint8_t state_bit(DeviceState s) {
  return static_cast<uint8_t>(1u << static_cast<uint8_t>(s));
}

// Object indices (CiA 301 communication area, CiA 402 profile area, and the manufacturer area
// 0x2000-0x5FFF for what CiA 402 does not define).
namespace index {
inline constexpr uint16_t kDeviceType = 0x1000u;
inline constexpr uint16_t kErrorRegister = 0x1001u;
inline constexpr uint16_t kConsumerHeartbeatTime = 0x1016u;
inline constexpr uint16_t kProducerHeartbeatTime = 0x1017u;
inline constexpr uint16_t kIdentity = 0x1018u;
inline constexpr uint16_t kSyncCounterOverflow = 0x1019u;
inline constexpr uint16_t kTargetVoltage = 0x2010u;  // manufacturer: v_c setpoint, LSB of 0x2012
inline constexpr uint16_t kVoltageLimit = 0x2011u;   // manufacturer: |v_c| limit, LSB of 0x2012
// manufacturer: the LSB of 0x2010/0x2011 and of the RPDO1 voltage setpoint, in uV (default 1000
// = 1 mV; 20000 = 20 mV gives +-655 V for the textbook arm's drives)
inline constexpr uint16_t kTargetVoltageResolution = 0x2012u;
inline constexpr uint16_t kErrorCode = 0x603Fu;
inline constexpr uint16_t kControlword = 0x6040u;
inline constexpr uint16_t kStatusword = 0x6041u;
inline constexpr uint16_t kQuickStopOptionCode = 0x605Au;
inline constexpr uint16_t kModesOfOperation = 0x6060u;
inline constexpr uint16_t kModesOfOperationDisplay = 0x6061u;
inline constexpr uint16_t kPositionActualValue = 0x6064u;
inline constexpr uint16_t kVelocityActualValue = 0x606Cu;
inline constexpr uint16_t kTargetTorque = 0x6071u;
inline constexpr uint16_t kMaxTorque = 0x6072u;
inline constexpr uint16_t kMaxCurrent = 0x6073u;
inline constexpr uint16_t kMotorRatedCurrent = 0x6075u;
inline constexpr uint16_t kMotorRatedTorque = 0x6076u;
inline constexpr uint16_t kPositionEncoderResolution = 0x608Fu;
inline constexpr uint16_t kSupportedDriveModes = 0x6502u;
}  // namespace index

// 0x1000 device type: CiA 402 (0x0192) in bits 0..15, type "servo drive" (0x02) in bits 16..23.
inline constexpr uint32_t kDeviceTypeServoDrive402 = 0x00020192u;

struct Entry {
  uint16_t index;
  uint8_t subindex;
  DataType type;
  Access access;
  bool pdo_mapped;  // part of one of the fixed PDO mappings
  int64_t min;      // inclusive range of the value, in the type's own integer domain
  int64_t max;
  int64_t default_value;
  const char* name;  // for tools and the README table
  uint8_t writable_in = kWritableAlways;  // DeviceState mask for SDO writes (kRw objects)
  bool node_id_default = false;  // the default is default_value + node id (EDS "$NODEID+...")
};

// A table of objects served by one SDO server: sorted by (index, subindex), with a value rule
// beyond min/max that may look at the other values (cross-object consistency). The rule
// returns an SDO abort code, 0 when the value is allowed.
struct Table;
using ValueRule = uint32_t (*)(const Table& table, const int64_t* values, std::size_t entry,
                               int64_t value);
struct Table {
  const Entry* entries;
  std::size_t count;
  ValueRule rule;  // nullptr: min/max only
};
// Position of (index, subindex) in the table, or -1 (index_exists as for find_entry below).
int find_entry(const Table& table, uint16_t index, uint8_t subindex,
               bool* index_exists = nullptr);
// The default of an entry for a node (node_id_default adds the node id).
inline constexpr int64_t default_for_node(const Entry& e, uint8_t node_id) {
  return e.node_id_default ? e.default_value + node_id : e.default_value;
}

// The table, sorted by (index, subindex).
inline constexpr std::size_t kEntryCount = 33;
const std::array<Entry, kEntryCount>& entries();

// The drive's table as a Table (rule: value_allowed), for the generic SDO server.
const Table& drive_table();

// Position of (index, subindex) in entries(), or -1. `index_exists` tells the caller whether a
// miss is "object does not exist" (0x06020000) or "subindex does not exist" (0x06090011).
int find_entry(uint16_t index, uint8_t subindex, bool* index_exists = nullptr);

// Extra value rule beyond min/max: 0x6060 accepts exactly the modes this drive implements
// (-1 cyclic synchronous voltage, 10 cyclic synchronous torque).
bool value_allowed(const Entry& e, int64_t value);

// The values of one drive, indexed like entries(). The drive owns it; the SDO server reads and
// writes it; the drive copies live values (statusword, position...) in every cycle with set().
struct Store {
  std::array<int64_t, kEntryCount> values{};
};
void reset_to_defaults(Store& s);  // NMT Reset node, and power-on
// Direct access for the drive itself (no access-rights check, value clamped to the range).
bool set(Store& s, uint16_t index, uint8_t subindex, int64_t value);
bool get(const Store& s, uint16_t index, uint8_t subindex, int64_t& value);

// Raw little-endian bytes <-> value of a type, sign-extended for signed types.
int64_t value_from_raw(DataType t, uint32_t raw);
uint32_t raw_from_value(DataType t, int64_t value);

}  // namespace dservo::protocol::od
