#include "dservo/protocol/controller_od.hpp"

#include "dservo/protocol/sdo.hpp"

namespace dservo::protocol::controller_od {
namespace {

using DT = od::DataType;
using AC = od::Access;
using od::kWritableAlways;
using od::kWritableAtStandstill;
using od::kWritablePreOperational;
constexpr int64_t kU8 = 0xFF;
constexpr int64_t kU16 = 0xFFFF;
constexpr int64_t kU32 = 0xFFFFFFFFll;
constexpr int64_t kI16 = 32767;  // scaled int16 objects are symmetric: -32767..32767
constexpr int64_t kDeviceTypeServoDrive402 = od::kDeviceTypeServoDrive402;

// clang-format off
// index sub type access pdo min max default name [writable_in] [default + node id]
constexpr std::array<od::Entry, kEntryCount> kEntries{{
  {0x1000u, 0, DT::kUnsigned32, AC::kConst, false, 0, kU32, kDeviceTypeServoDrive402, "Device type"},
  {0x1001u, 0, DT::kUnsigned8, AC::kRo, true, 0, kU8, 0, "Error register"},
  {0x1016u, 0, DT::kUnsigned8, AC::kConst, false, 1, 1, 1, "Highest sub-index supported"},
  {0x1016u, 1, DT::kUnsigned32, AC::kRw, false, 0, 0x00FFFFFFll, kDefaultConsumerEntry, "Consumer heartbeat time 1 (supervisor node << 16 | ms)", kWritableAtStandstill},
  {0x1017u, 0, DT::kUnsigned16, AC::kRw, false, 0, kU16, 100, "Producer heartbeat time (ms)", kWritableAtStandstill},
  {0x1018u, 0, DT::kUnsigned8, AC::kConst, false, 4, 4, 4, "Highest sub-index supported"},
  {0x1018u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0, "Vendor-ID"},
  {0x1018u, 2, DT::kUnsigned32, AC::kRo, false, 0, kU32, kProductCode, "Product code"},
  {0x1018u, 3, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x00010000ll, "Revision number"},
  {0x1018u, 4, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0, "Serial number"},
  {0x1019u, 0, DT::kUnsigned8, AC::kRw, false, 2, 240, 240, "Synchronous counter overflow value (drive bus SYNC)", kWritablePreOperational},
  {0x1029u, 0, DT::kUnsigned8, AC::kConst, false, 1, 1, 1, "Highest sub-index supported"},
  {0x1029u, 1, DT::kUnsigned8, AC::kRw, false, 1, 1, 1, "Communication error (1 no change: the joint stops and holds, its NMT state stays)", kWritableAtStandstill},
  {0x1400u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x1400u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x200, "COB-ID used by RPDO", kWritableAlways, true},
  {0x1400u, 2, DT::kUnsigned8, AC::kConst, false, 0, 0, 0, "Transmission type (0: taken over at the next SYNC)"},
  {0x1401u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x1401u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x300, "COB-ID used by RPDO", kWritableAlways, true},
  {0x1401u, 2, DT::kUnsigned8, AC::kConst, false, 0, 0, 0, "Transmission type (0: taken over at the next SYNC)"},
  {0x1402u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x1402u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x400, "COB-ID used by RPDO", kWritableAlways, true},
  {0x1402u, 2, DT::kUnsigned8, AC::kConst, false, 0, 0, 0, "Transmission type (0: taken over at the next SYNC)"},
  {0x1403u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x1403u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x500, "COB-ID used by RPDO", kWritableAlways, true},
  {0x1403u, 2, DT::kUnsigned8, AC::kConst, false, 0, 0, 0, "Transmission type (0: taken over at the next SYNC)"},
  {0x1600u, 0, DT::kUnsigned8, AC::kConst, false, 6, 6, 6, "Number of mapped objects"},
  {0x1600u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F10u, 1, 8), "Mapped object 1"},
  {0x1600u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F10u, 2, 4), "Mapped object 2"},
  {0x1600u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2107u, 1, 4), "Mapped object 3"},
  {0x1600u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x6040u, 0, 16), "Mapped object 4"},
  {0x1600u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x6060u, 0, 8), "Mapped object 5"},
  {0x1600u, 6, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2101u, 0, 8), "Mapped object 6"},
  {0x1601u, 0, DT::kUnsigned8, AC::kConst, false, 5, 5, 5, "Number of mapped objects"},
  {0x1601u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F11u, 1, 8), "Mapped object 1"},
  {0x1601u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F11u, 2, 4), "Mapped object 2"},
  {0x1601u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2107u, 2, 4), "Mapped object 3"},
  {0x1601u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x607Au, 0, 32), "Mapped object 4"},
  {0x1601u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2100u, 0, 16), "Mapped object 5"},
  {0x1602u, 0, DT::kUnsigned8, AC::kConst, false, 5, 5, 5, "Number of mapped objects"},
  {0x1602u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F12u, 1, 8), "Mapped object 1"},
  {0x1602u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F12u, 2, 4), "Mapped object 2"},
  {0x1602u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2108u, 1, 4), "Mapped object 3"},
  {0x1602u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x607Au, 0, 32), "Mapped object 4"},
  {0x1602u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x60B2u, 0, 16), "Mapped object 5"},
  {0x1603u, 0, DT::kUnsigned8, AC::kConst, false, 5, 5, 5, "Number of mapped objects"},
  {0x1603u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F13u, 1, 8), "Mapped object 1"},
  {0x1603u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F13u, 2, 4), "Mapped object 2"},
  {0x1603u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2108u, 2, 4), "Mapped object 3"},
  {0x1603u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x60B1u, 0, 32), "Mapped object 4"},
  {0x1603u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2102u, 0, 16), "Mapped object 5"},
  {0x1800u, 0, DT::kUnsigned8, AC::kConst, false, 6, 6, 6, "Highest sub-index supported"},
  {0x1800u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x180, "COB-ID used by TPDO", kWritableAlways, true},
  {0x1800u, 2, DT::kUnsigned8, AC::kRw, false, 1, 240, kDefaultSlotPeriod, "Transmission type (every n-th SYNC: the slot period)", kWritableAtStandstill},
  {0x1800u, 6, DT::kUnsigned8, AC::kRw, false, 1, 240, 0, "SYNC start value (the own slot)", kWritableAtStandstill, true},
  {0x1801u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x1801u, 1, DT::kUnsigned32, AC::kRo, false, 0, kU32, 0x280, "COB-ID used by TPDO", kWritableAlways, true},
  {0x1801u, 2, DT::kUnsigned8, AC::kConst, false, 254, 254, 254, "Transmission type (254: in the own slot of TPDO1 when no event frame is due)"},
  {0x1A00u, 0, DT::kUnsigned8, AC::kConst, false, 7, 7, 7, "Number of mapped objects"},
  {0x1A00u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F20u, 1, 8), "Mapped object 1"},
  {0x1A00u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F20u, 2, 4), "Mapped object 2"},
  {0x1A00u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2106u, 0, 4), "Mapped object 3"},
  {0x1A00u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x6041u, 0, 16), "Mapped object 4"},
  {0x1A00u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x6061u, 0, 8), "Mapped object 5"},
  {0x1A00u, 6, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2105u, 0, 16), "Mapped object 6"},
  {0x1A00u, 7, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x1001u, 0, 8), "Mapped object 7"},
  {0x1A01u, 0, DT::kUnsigned8, AC::kConst, false, 5, 5, 5, "Number of mapped objects"},
  {0x1A01u, 1, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F21u, 1, 8), "Mapped object 1"},
  {0x1A01u, 2, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2F21u, 2, 4), "Mapped object 2"},
  {0x1A01u, 3, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x2107u, 3, 4), "Mapped object 3"},
  {0x1A01u, 4, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x6064u, 0, 32), "Mapped object 4"},
  {0x1A01u, 5, DT::kUnsigned32, AC::kConst, false, 0, kU32, map_word(0x603Fu, 0, 16), "Mapped object 5"},
  {0x2100u, 0, DT::kUnsigned16, AC::kRww, true, 0, kU16, 0, "Move duration (ms)"},
  {0x2101u, 0, DT::kUnsigned8, AC::kRww, true, 0, 240, 0, "Move start SYNC counter (0: the SYNC that takes it over)"},
  {0x2102u, 0, DT::kInteger16, AC::kRww, true, -kI16, kI16, 0, "Acceleration offset (1e-3 rad/s^2)"},
  {0x2103u, 0, DT::kUnsigned8, AC::kRw, false, 1, kStreamGapLimitMax, 3, "Stream gap limit (knots)", kWritableAtStandstill},
  {0x2104u, 0, DT::kUnsigned32, AC::kRw, false, kTorqueLsbMin_uNm, kTorqueLsbMax_uNm, kTorqueLsbDefault_uNm, "Torque offset resolution (uN m per LSB)", kWritableAtStandstill},
  {0x2105u, 0, DT::kInteger16, AC::kRo, true, -kI16, kI16, 0, "Following error actual, scaled (1e-6 rad)"},
  {0x2106u, 0, DT::kUnsigned8, AC::kRo, true, 0, 15, 0, "Stream gap counter (knots)"},
  {0x2107u, 0, DT::kUnsigned8, AC::kConst, false, 3, 3, 3, "Highest sub-index supported"},
  {0x2107u, 1, DT::kUnsigned8, AC::kRww, true, 0, 15, 0, "Set-point id to take (RPDO1)"},
  {0x2107u, 2, DT::kUnsigned8, AC::kRww, true, 0, 15, 0, "Set-point id of the set-point data (RPDO2)"},
  {0x2107u, 3, DT::kUnsigned8, AC::kRo, true, 0, 15, 0, "Set-point id last accepted"},
  {0x2108u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2108u, 1, DT::kUnsigned8, AC::kRww, true, 0, 15, 0, "Knot SYNC tag, low nibble (RPDO3)"},
  {0x2108u, 2, DT::kUnsigned8, AC::kRww, true, 0, 15, 0, "Knot SYNC tag, high nibble (RPDO4)"},
  {0x2109u, 0, DT::kUnsigned8, AC::kConst, false, kStreamWindowKnots, kStreamWindowKnots, kStreamWindowKnots, "Stream window (knots ahead accepted)"},
  {0x210Au, 0, DT::kUnsigned32, AC::kRw, false, 1, INT32_MAX, 500000, "Stop jerk (1e-3 rad/s^3)", kWritableAtStandstill},
  {0x2F10u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F10u, 1, DT::kUnsigned8, AC::kRww, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F10u, 2, DT::kUnsigned8, AC::kRww, true, 0, 14, 0, "E2E alive counter"},
  {0x2F11u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F11u, 1, DT::kUnsigned8, AC::kRww, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F11u, 2, DT::kUnsigned8, AC::kRww, true, 0, 14, 0, "E2E alive counter"},
  {0x2F12u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F12u, 1, DT::kUnsigned8, AC::kRww, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F12u, 2, DT::kUnsigned8, AC::kRww, true, 0, 14, 0, "E2E alive counter"},
  {0x2F13u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F13u, 1, DT::kUnsigned8, AC::kRww, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F13u, 2, DT::kUnsigned8, AC::kRww, true, 0, 14, 0, "E2E alive counter"},
  {0x2F20u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F20u, 1, DT::kUnsigned8, AC::kRo, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F20u, 2, DT::kUnsigned8, AC::kRo, true, 0, 14, 0, "E2E alive counter"},
  {0x2F21u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x2F21u, 1, DT::kUnsigned8, AC::kRo, true, 0, kU8, 0, "E2E CRC-8"},
  {0x2F21u, 2, DT::kUnsigned8, AC::kRo, true, 0, 14, 0, "E2E alive counter"},
  {0x603Fu, 0, DT::kUnsigned16, AC::kRo, true, 0, kU16, 0, "Error code"},
  {0x6040u, 0, DT::kUnsigned16, AC::kRww, true, 0, kU16, 0, "Controlword"},
  {0x6041u, 0, DT::kUnsigned16, AC::kRo, true, 0, kU16, 0, "Statusword"},
  {0x605Au, 0, DT::kInteger16, AC::kRw, false, 0, 6, 6, "Quick stop option code", kWritableAtStandstill},
  {0x605Eu, 0, DT::kInteger16, AC::kRw, false, 0, 2, 2, "Fault reaction option code", kWritableAtStandstill},
  {0x6060u, 0, DT::kInteger8, AC::kRww, true, 0, 8, 0, "Modes of operation"},
  {0x6061u, 0, DT::kInteger8, AC::kRo, true, -128, 127, 0, "Modes of operation display"},
  {0x6064u, 0, DT::kInteger32, AC::kRo, true, INT32_MIN, INT32_MAX, 0, "Position actual value (1e-7 rad)"},
  {0x6065u, 0, DT::kUnsigned32, AC::kRw, false, 0, kU32, 100000, "Following error window (1e-7 rad)", kWritableAtStandstill},
  {0x6066u, 0, DT::kUnsigned16, AC::kRw, false, 0, kU16, 10, "Following error time out (ms)", kWritableAtStandstill},
  {0x6067u, 0, DT::kUnsigned32, AC::kRw, false, 0, kU32, 10000, "Position window (1e-7 rad)"},
  {0x6068u, 0, DT::kUnsigned16, AC::kRw, false, 0, kU16, 10, "Position window time (ms)"},
  {0x607Au, 0, DT::kInteger32, AC::kRww, true, -INT32_MAX, INT32_MAX, 0, "Target position (1e-7 rad)"},
  {0x607Du, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x607Du, 1, DT::kInteger32, AC::kRw, false, -INT32_MAX, INT32_MAX, -32000000, "Min position limit (1e-7 rad)", kWritableAtStandstill},
  {0x607Du, 2, DT::kInteger32, AC::kRw, false, -INT32_MAX, INT32_MAX, 32000000, "Max position limit (1e-7 rad)", kWritableAtStandstill},
  {0x6081u, 0, DT::kUnsigned32, AC::kRw, false, 1, INT32_MAX, 1000000, "Profile velocity (1e-6 rad/s)"},
  {0x6083u, 0, DT::kUnsigned32, AC::kRw, false, 1, INT32_MAX, 5000, "Profile acceleration (1e-3 rad/s^2)"},
  {0x6084u, 0, DT::kUnsigned32, AC::kRw, false, 1, INT32_MAX, 5000, "Profile deceleration (1e-3 rad/s^2)"},
  {0x6085u, 0, DT::kUnsigned32, AC::kRw, false, 1, INT32_MAX, 20000, "Quick stop deceleration (1e-3 rad/s^2)", kWritableAtStandstill},
  {0x6086u, 0, DT::kInteger16, AC::kRw, false, -1, 0, -1, "Motion profile type (0 trapezoid, -1 quintic)"},
  {0x60B1u, 0, DT::kInteger32, AC::kRww, true, -INT32_MAX, INT32_MAX, 0, "Velocity offset (1e-6 rad/s)"},
  {0x60B2u, 0, DT::kInteger16, AC::kRww, true, -kI16, kI16, 0, "Torque offset (LSB of 0x2104)"},
  {0x60C2u, 0, DT::kUnsigned8, AC::kConst, false, 2, 2, 2, "Highest sub-index supported"},
  {0x60C2u, 1, DT::kUnsigned8, AC::kRw, false, 1, 240, kDefaultInterpolationPeriod_ms, "Interpolation time period value", kWritableAtStandstill},
  {0x60C2u, 2, DT::kInteger8, AC::kConst, false, -3, -3, -3, "Interpolation time index (10^-3 s)"},
  {0x60F4u, 0, DT::kInteger32, AC::kRo, false, INT32_MIN, INT32_MAX, 0, "Following error actual value (1e-7 rad)"},
  {0x6502u, 0, DT::kUnsigned32, AC::kConst, false, 0, kU32, kSupportedModes, "Supported drive modes"},
}};

constexpr std::array<ObjectInfo, kObjectCount> kObjects{{
  {0x1000u, ObjectKind::kVar, "Device type"},
  {0x1001u, ObjectKind::kVar, "Error register"},
  {0x1016u, ObjectKind::kArray, "Consumer heartbeat time"},
  {0x1017u, ObjectKind::kVar, "Producer heartbeat time"},
  {0x1018u, ObjectKind::kRecord, "Identity object"},
  {0x1019u, ObjectKind::kVar, "Synchronous counter overflow value"},
  {0x1029u, ObjectKind::kArray, "Error behaviour"},
  {0x1400u, ObjectKind::kRecord, "RPDO1 communication parameter"},
  {0x1401u, ObjectKind::kRecord, "RPDO2 communication parameter"},
  {0x1402u, ObjectKind::kRecord, "RPDO3 communication parameter"},
  {0x1403u, ObjectKind::kRecord, "RPDO4 communication parameter"},
  {0x1600u, ObjectKind::kRecord, "RPDO1 mapping parameter"},
  {0x1601u, ObjectKind::kRecord, "RPDO2 mapping parameter"},
  {0x1602u, ObjectKind::kRecord, "RPDO3 mapping parameter"},
  {0x1603u, ObjectKind::kRecord, "RPDO4 mapping parameter"},
  {0x1800u, ObjectKind::kRecord, "TPDO1 communication parameter"},
  {0x1801u, ObjectKind::kRecord, "TPDO2 communication parameter"},
  {0x1A00u, ObjectKind::kRecord, "TPDO1 mapping parameter"},
  {0x1A01u, ObjectKind::kRecord, "TPDO2 mapping parameter"},
  {0x2100u, ObjectKind::kVar, "Move duration"},
  {0x2101u, ObjectKind::kVar, "Move start SYNC counter"},
  {0x2102u, ObjectKind::kVar, "Acceleration offset"},
  {0x2103u, ObjectKind::kVar, "Stream gap limit"},
  {0x2104u, ObjectKind::kVar, "Torque offset resolution"},
  {0x2105u, ObjectKind::kVar, "Following error actual, scaled"},
  {0x2106u, ObjectKind::kVar, "Stream gap counter"},
  {0x2107u, ObjectKind::kRecord, "Set-point id"},
  {0x2108u, ObjectKind::kRecord, "Knot SYNC tag"},
  {0x2109u, ObjectKind::kVar, "Stream window"},
  {0x210Au, ObjectKind::kVar, "Stop jerk"},
  {0x2F10u, ObjectKind::kRecord, "E2E of RPDO1"},
  {0x2F11u, ObjectKind::kRecord, "E2E of RPDO2"},
  {0x2F12u, ObjectKind::kRecord, "E2E of RPDO3"},
  {0x2F13u, ObjectKind::kRecord, "E2E of RPDO4"},
  {0x2F20u, ObjectKind::kRecord, "E2E of TPDO1"},
  {0x2F21u, ObjectKind::kRecord, "E2E of TPDO2"},
  {0x603Fu, ObjectKind::kVar, "Error code"},
  {0x6040u, ObjectKind::kVar, "Controlword"},
  {0x6041u, ObjectKind::kVar, "Statusword"},
  {0x605Au, ObjectKind::kVar, "Quick stop option code"},
  {0x605Eu, ObjectKind::kVar, "Fault reaction option code"},
  {0x6060u, ObjectKind::kVar, "Modes of operation"},
  {0x6061u, ObjectKind::kVar, "Modes of operation display"},
  {0x6064u, ObjectKind::kVar, "Position actual value"},
  {0x6065u, ObjectKind::kVar, "Following error window"},
  {0x6066u, ObjectKind::kVar, "Following error time out"},
  {0x6067u, ObjectKind::kVar, "Position window"},
  {0x6068u, ObjectKind::kVar, "Position window time"},
  {0x607Au, ObjectKind::kVar, "Target position"},
  {0x607Du, ObjectKind::kArray, "Software position limit"},
  {0x6081u, ObjectKind::kVar, "Profile velocity"},
  {0x6083u, ObjectKind::kVar, "Profile acceleration"},
  {0x6084u, ObjectKind::kVar, "Profile deceleration"},
  {0x6085u, ObjectKind::kVar, "Quick stop deceleration"},
  {0x6086u, ObjectKind::kVar, "Motion profile type"},
  {0x60B1u, ObjectKind::kVar, "Velocity offset"},
  {0x60B2u, ObjectKind::kVar, "Torque offset"},
  {0x60C2u, ObjectKind::kRecord, "Interpolation time period"},
  {0x60F4u, ObjectKind::kVar, "Following error actual value"},
  {0x6502u, ObjectKind::kVar, "Supported drive modes"},
}};
// clang-format on

constexpr bool sorted() {
  for (std::size_t i = 1; i < kEntries.size(); ++i) {
    const auto& a = kEntries[i - 1];
    const auto& b = kEntries[i];
    if (a.index > b.index || (a.index == b.index && a.subindex >= b.subindex)) return false;
  }
  for (std::size_t i = 1; i < kObjects.size(); ++i) {
    if (kObjects[i - 1].index >= kObjects[i].index) return false;
  }
  return true;
}
static_assert(sorted(), "controller object dictionary must be sorted by (index, subindex)");

constexpr bool defaults_in_range() {
  for (const auto& e : kEntries) {
    // Node-relative defaults must be in range for every node id 1..127.
    const int64_t lo = e.node_id_default ? e.default_value + 1 : e.default_value;
    const int64_t hi = e.node_id_default ? e.default_value + 127 : e.default_value;
    if (lo < e.min || hi > e.max) return false;
  }
  return true;
}
static_assert(defaults_in_range(), "every default value must lie in its range");

constexpr bool every_entry_has_its_object() {
  for (const auto& e : kEntries) {
    bool found = false;
    for (const auto& o : kObjects) found = found || o.index == e.index;
    if (!found) return false;
  }
  for (const auto& o : kObjects) {
    bool found = false;
    for (const auto& e : kEntries) found = found || o.index == e.index;
    if (!found) return false;
  }
  return true;
}
static_assert(every_entry_has_its_object(), "objects() and entries() must describe one table");

constexpr int find(uint16_t idx, uint8_t sub) {
  for (std::size_t i = 0; i < kEntries.size(); ++i) {
    if (kEntries[i].index == idx && kEntries[i].subindex == sub) return static_cast<int>(i);
  }
  return -1;
}

int64_t current(const int64_t* values, uint16_t idx, uint8_t sub) {
  const int i = find(idx, sub);
  return i < 0 ? 0 : values[static_cast<std::size_t>(i)];
}

PdoMapping mapping(uint16_t comm, uint16_t map, uint32_t cob_base) {
  PdoMapping m{};
  m.comm_index = comm;
  m.map_index = map;
  m.cob_base = cob_base;
  const int n_at = find(map, 0);
  const uint8_t n = n_at < 0 ? 0 : static_cast<uint8_t>(kEntries[static_cast<std::size_t>(n_at)].default_value);
  uint32_t bits = 0;
  for (uint8_t k = 0; k < n && k < m.fields.size(); ++k) {
    const int at = find(map, static_cast<uint8_t>(k + 1));
    if (at < 0) break;
    const uint32_t w = static_cast<uint32_t>(kEntries[static_cast<std::size_t>(at)].default_value);
    m.fields[k] = MappedField{static_cast<uint16_t>(w >> 16), static_cast<uint8_t>((w >> 8) & 0xFFu),
                              static_cast<uint8_t>(w & 0xFFu)};
    bits += w & 0xFFu;
    m.count = static_cast<uint8_t>(k + 1);
  }
  m.total_bits = static_cast<uint8_t>(bits);
  return m;
}

constexpr od::Table kTable{kEntries.data(), kEntries.size(), value_rule};

}  // namespace

const std::array<od::Entry, kEntryCount>& entries() {
  return kEntries;
}
const std::array<ObjectInfo, kObjectCount>& objects() {
  return kObjects;
}
const od::Table& table() {
  return kTable;
}

namespace {
// The knot window (0x2109 knots of 0x60C2 sub 1 cycles) must be shorter than the SYNC counter's
// period 0x1019: a knot's tag is told "ahead" from "passed" by its forward distance on the
// counter, which is unique only below one period.
bool window_fits(int64_t interpolation_period, int64_t overflow) {
  return static_cast<int64_t>(kStreamWindowKnots) * interpolation_period < overflow;
}
}  // namespace

uint32_t value_rule(const od::Table&, const int64_t* values, std::size_t entry, int64_t v) {
  if (entry >= kEntries.size()) return sdo::abort_code::kObjectDoesNotExist;
  const od::Entry& e = kEntries[entry];
  const int64_t overflow = current(values, index::kSyncCounterOverflow, 0);
  switch (e.index) {
    case index::kModesOfOperation:
      return mode_supported(v) ? 0u : sdo::abort_code::kValueRange;
    case index::kQuickStopOptionCode:  // 0 disable drive; 1, 5 slow down ramp; 2, 6 quick stop ramp
      return (v == 0 || v == 1 || v == 2 || v == 5 || v == 6) ? 0u : sdo::abort_code::kValueRange;
    case index::kFaultReactionOptionCode:  // 0 disable drive; 1 slow down ramp; 2 quick stop ramp
      return (v >= 0 && v <= 2) ? 0u : sdo::abort_code::kValueRange;
    case index::kMotionProfileType:
      return (v == kProfileTrapezoid || v == kProfileQuintic) ? 0u : sdo::abort_code::kValueRange;
    case index::kSyncCounterOverflow: {
      const int64_t slot = current(values, index::kTpdoCommBase, 2);
      const int64_t ip = current(values, index::kInterpolationTimePeriod, 1);
      const int64_t start = current(values, index::kTpdoCommBase, 6);
      if (slot <= 0 || ip <= 0 || v % slot != 0 || v % ip != 0 || start > v || !window_fits(ip, v)) {
        return sdo::abort_code::kParameterIncompatible;
      }
      return 0u;
    }
    case index::kTpdoCommBase:
      if (e.subindex == 2) {
        return overflow % v == 0 ? 0u : sdo::abort_code::kParameterIncompatible;
      }
      if (e.subindex == 6) return v <= overflow ? 0u : sdo::abort_code::kParameterIncompatible;
      return 0u;
    case index::kInterpolationTimePeriod:
      if (e.subindex == 1) {
        return overflow % v == 0 && window_fits(v, overflow) ? 0u : sdo::abort_code::kParameterIncompatible;
      }
      return 0u;
    case index::kSoftwarePositionLimit:
      if (e.subindex == 1 && v >= current(values, e.index, 2)) return sdo::abort_code::kMaxLessThanMin;
      if (e.subindex == 2 && v <= current(values, e.index, 1)) return sdo::abort_code::kMaxLessThanMin;
      return 0u;
    default:
      return 0u;
  }
}

void reset_to_defaults(Store& s, uint8_t node_id) {
  for (std::size_t i = 0; i < kEntries.size(); ++i) {
    s.values[i] = od::default_for_node(kEntries[i], node_id);
  }
}

bool set(Store& s, uint16_t idx, uint8_t sub, int64_t value) {
  const int i = find(idx, sub);
  if (i < 0) return false;
  const od::Entry& e = kEntries[static_cast<std::size_t>(i)];
  if (value < e.min) value = e.min;
  if (value > e.max) value = e.max;
  s.values[static_cast<std::size_t>(i)] = value;
  return true;
}

bool get(const Store& s, uint16_t idx, uint8_t sub, int64_t& value) {
  const int i = find(idx, sub);
  if (i < 0) return false;
  value = s.values[static_cast<std::size_t>(i)];
  return true;
}

int64_t value_or(const Store& s, uint16_t idx, uint8_t sub, int64_t fallback) {
  int64_t v = fallback;
  return get(s, idx, sub, v) ? v : fallback;
}

PdoMapping rpdo_mapping(std::size_t k) {
  static constexpr uint32_t kBase[kRpdoCount] = {0x200u, 0x300u, 0x400u, 0x500u};
  if (k >= kRpdoCount) return PdoMapping{};
  return mapping(static_cast<uint16_t>(index::kRpdoCommBase + k),
                 static_cast<uint16_t>(index::kRpdoMappingBase + k), kBase[k]);
}

PdoMapping tpdo_mapping(std::size_t k) {
  static constexpr uint32_t kBase[kTpdoCount] = {0x180u, 0x280u};
  if (k >= kTpdoCount) return PdoMapping{};
  return mapping(static_cast<uint16_t>(index::kTpdoCommBase + k),
                 static_cast<uint16_t>(index::kTpdoMappingBase + k), kBase[k]);
}

}  // namespace dservo::protocol::controller_od
