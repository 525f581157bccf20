#include "dservo/protocol/object_dictionary.hpp"

#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"

namespace dservo::protocol::od {
namespace {

using DT = DataType;
using AC = Access;
constexpr int64_t kU8 = 0xFF;
constexpr int64_t kU16 = 0xFFFF;
constexpr int64_t kU32 = 0xFFFFFFFFll;
constexpr int64_t kI16 = 32767;  // scaled int16 objects are symmetric: -32767..32767

// 0x6502 supported drive modes: bit 9 = cyclic synchronous torque (CiA 402); bit 16 (the
// manufacturer-specific range 16..31) = mode -1 cyclic synchronous voltage.
constexpr int64_t kSupportedModes = (1 << 9) | (1 << 16);

// clang-format off
constexpr std::array<Entry, kEntryCount> kEntries{{
  // index   sub type           access     pdo    min      max      default   name
  {0x1000u, 0, DT::kUnsigned32, AC::kConst, false, 0, kU32, kDeviceTypeServoDrive402, "Device type"},
  {0x1001u, 0, DT::kUnsigned8,  AC::kRo,    false, 0, kU8,  0,     "Error register"},
  {0x1016u, 0, DT::kUnsigned8,  AC::kConst, false, 1, 1,    1,     "Consumer heartbeat time: highest sub-index"},
  {0x1016u, 1, DT::kUnsigned32, AC::kRw,    false, 0, 0x00FFFFFFll, 0, "Consumer heartbeat time 1 (node<<16 | ms)", kWritableAtStandstill},
  {0x1017u, 0, DT::kUnsigned16, AC::kRw,    false, 0, kU16, 100,   "Producer heartbeat time (ms)", kWritableAtStandstill},
  {0x1018u, 0, DT::kUnsigned8,  AC::kConst, false, 4, 4,    4,     "Identity: highest sub-index"},
  {0x1018u, 1, DT::kUnsigned32, AC::kRo,    false, 0, kU32, 0,     "Vendor-ID (none assigned)"},
  {0x1018u, 2, DT::kUnsigned32, AC::kRo,    false, 0, kU32, 0x00000402ll, "Product code"},
  {0x1018u, 3, DT::kUnsigned32, AC::kRo,    false, 0, kU32, 0x00010000ll, "Revision number (1.0)"},
  {0x1018u, 4, DT::kUnsigned32, AC::kRo,    false, 0, kU32, 0,     "Serial number"},
  {0x1019u, 0, DT::kUnsigned8,  AC::kRw,    false, 0, 240,  240,   "Synchronous counter overflow value", kWritableAtStandstill},
  {0x2010u, 0, DT::kInteger16,  AC::kRw,    true,  -kI16, kI16, 0, "Target voltage v_c (LSB of 0x2012)"},
  {0x2011u, 0, DT::kUnsigned16, AC::kRw,    false, 0, kI16, 10000, "Voltage limit |v_c| (LSB of 0x2012)", kWritableAtStandstill},
  {0x2012u, 0, DT::kUnsigned32, AC::kRw,    false, kVoltageLsbMin_uV, kVoltageLsbMax_uV, kVoltageLsbDefault_uV, "Target voltage resolution (uV per LSB)", kWritableAtStandstill},
  {0x603Fu, 0, DT::kUnsigned16, AC::kRo,    true,  0, kU16, 0,     "Error code"},
  {0x6040u, 0, DT::kUnsigned16, AC::kRw,    true,  0, kU16, 0,     "Controlword"},
  {0x6041u, 0, DT::kUnsigned16, AC::kRo,    true,  0, kU16, 0,     "Statusword"},
  {0x605Au, 0, DT::kInteger16,  AC::kRw,    false, 0, 8,    2,     "Quick stop option code", kWritableAtStandstill},
  {0x6060u, 0, DT::kInteger8,   AC::kRw,    false, -1, 10,  -1,    "Modes of operation", kWritableAtStandstill},
  {0x6061u, 0, DT::kInteger8,   AC::kRo,    true,  -128, 127, -1,  "Modes of operation display"},
  {0x6064u, 0, DT::kInteger32,  AC::kRo,    true,  INT32_MIN, INT32_MAX, 0, "Position actual value (counts)"},
  {0x606Cu, 0, DT::kInteger32,  AC::kRo,    true,  INT32_MIN, INT32_MAX, 0, "Velocity actual value (counts/s)"},
  {0x6071u, 0, DT::kInteger16,  AC::kRw,    true,  -kI16, kI16, 0, "Target torque (per mille of rated)"},
  {0x6072u, 0, DT::kUnsigned16, AC::kRw,    false, 0, kI16, 3000,  "Max torque (per mille of rated)", kWritableAtStandstill},
  {0x6073u, 0, DT::kUnsigned16, AC::kRw,    false, 0, kI16, 2000,  "Max current (per mille of rated)", kWritableAtStandstill},
  {0x6075u, 0, DT::kUnsigned32, AC::kRw,    false, 1, 1000000, 5000, "Motor rated current (mA)", kWritableAtStandstill},
  {0x6076u, 0, DT::kUnsigned32, AC::kRw,    false, 1, 10000000, 1000, "Motor rated torque (mNm)", kWritableAtStandstill},
  {0x6077u, 0, DT::kInteger16,  AC::kRo,    false, -32768, 32767, 0, "Torque actual value (per mille)"},
  {0x6078u, 0, DT::kInteger16,  AC::kRo,    false, -32768, 32767, 0, "Current actual value (per mille)"},
  {0x608Fu, 0, DT::kUnsigned8,  AC::kConst, false, 2, 2,    2,     "Position encoder resolution: highest sub-index"},
  {0x608Fu, 1, DT::kUnsigned32, AC::kRw,    false, 1, INT32_MAX, 4096, "Encoder increments", kWritableAtStandstill},
  {0x608Fu, 2, DT::kUnsigned32, AC::kRw,    false, 1, kU16, 1, "Motor revolutions", kWritableAtStandstill},
  {0x6502u, 0, DT::kUnsigned32, AC::kConst, false, 0, kU32, kSupportedModes, "Supported drive modes"},
}};
// clang-format on

constexpr bool sorted() {
  for (std::size_t i = 1; i < kEntries.size(); ++i) {
    const auto& a = kEntries[i - 1];
    const auto& b = kEntries[i];
    if (a.index > b.index || (a.index == b.index && a.subindex >= b.subindex)) return false;
  }
  return true;
}
static_assert(sorted(), "object dictionary table must be sorted by (index, subindex)");

constexpr bool defaults_in_range() {
  for (const auto& e : kEntries) {
    if (e.default_value < e.min || e.default_value > e.max) return false;
  }
  return true;
}
static_assert(defaults_in_range(), "every default value must lie in its range");

}  // namespace

const std::array<Entry, kEntryCount>& entries() {
  return kEntries;
}

namespace {
uint32_t drive_rule(const Table&, const int64_t*, std::size_t i, int64_t value) {
  return value_allowed(kEntries[i], value) ? 0u : 0x06090030u;  // SDO: value range
}
constexpr Table kDriveTable{kEntries.data(), kEntries.size(), drive_rule};
}  // namespace

const Table& drive_table() {
  return kDriveTable;
}

int find_entry(const Table& table, uint16_t index, uint8_t subindex, bool* index_exists) {
  bool seen = false;
  for (std::size_t i = 0; i < table.count; ++i) {
    const Entry& e = table.entries[i];
    if (e.index != index) continue;
    seen = true;
    if (e.subindex == subindex) {
      if (index_exists != nullptr) *index_exists = true;
      return static_cast<int>(i);
    }
  }
  if (index_exists != nullptr) *index_exists = seen;
  return -1;
}

int find_entry(uint16_t index, uint8_t subindex, bool* index_exists) {
  bool seen = false;
  for (std::size_t i = 0; i < kEntries.size(); ++i) {
    if (kEntries[i].index != index) continue;
    seen = true;
    if (kEntries[i].subindex == subindex) {
      if (index_exists != nullptr) *index_exists = true;
      return static_cast<int>(i);
    }
  }
  if (index_exists != nullptr) *index_exists = seen;
  return -1;
}

bool value_allowed(const Entry& e, int64_t value) {
  if (value < e.min || value > e.max) return false;
  if (e.index == index::kModesOfOperation) return value == -1 || value == 10;
  // The cyclic frames are bound to the SYNC counter (e2e.hpp, "The cycle binding"): it must
  // exist (0, a SYNC without counter, is refused) and wrap at a multiple of 15.
  if (e.index == index::kSyncCounterOverflow)
    return sync_overflow_binds(static_cast<uint32_t>(value));
  return true;
}

void reset_to_defaults(Store& s) {
  for (std::size_t i = 0; i < kEntries.size(); ++i) s.values[i] = kEntries[i].default_value;
}

bool set(Store& s, uint16_t idx, uint8_t sub, int64_t value) {
  const int i = find_entry(idx, sub);
  if (i < 0) return false;
  const Entry& e = kEntries[static_cast<std::size_t>(i)];
  if (value < e.min) value = e.min;
  if (value > e.max) value = e.max;
  s.values[static_cast<std::size_t>(i)] = value;
  return true;
}

bool get(const Store& s, uint16_t idx, uint8_t sub, int64_t& value) {
  const int i = find_entry(idx, sub);
  if (i < 0) return false;
  value = s.values[static_cast<std::size_t>(i)];
  return true;
}

int64_t value_from_raw(DataType t, uint32_t raw) {
  switch (t) {
    case DataType::kUnsigned8:
      return raw & 0xFFu;
    case DataType::kUnsigned16:
      return raw & 0xFFFFu;
    case DataType::kUnsigned32:
      return raw;
    case DataType::kInteger8: {
      const int64_t v = raw & 0xFFu;
      return v >= 0x80 ? v - 0x100 : v;
    }
    case DataType::kInteger16: {
      const int64_t v = raw & 0xFFFFu;
      return v >= 0x8000 ? v - 0x10000 : v;
    }
    case DataType::kInteger32: {
      const int64_t v = raw;
      return v >= 0x80000000ll ? v - 0x100000000ll : v;
    }
  }
  return 0;
}

uint32_t raw_from_value(DataType t, int64_t value) {
  // Two's complement truncated to the type's size (conversion to unsigned is modular).
  const uint64_t u = static_cast<uint64_t>(value);
  switch (size_bytes(t)) {
    case 1:
      return static_cast<uint32_t>(u & 0xFFu);
    case 2:
      return static_cast<uint32_t>(u & 0xFFFFu);
    default:
      return static_cast<uint32_t>(u & 0xFFFFFFFFu);
  }
}

}  // namespace dservo::protocol::od
