// The CAN frame of the protocol library and the CANopen identifiers (CiA 301 predefined
// connection set). Freestanding: no heap, no exceptions, no I/O.
//
// The HAL has its own frame struct (shaped like SocketCAN's); the application converts. This
// library only ever builds and reads classic CAN frames with 11-bit identifiers: every frame of
// the protocol fits 8 bytes (see README.md, "Frames").
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace dservo::protocol {

// A classic CAN data frame, base format (11-bit identifier). Bytes data[len..7] are not part of
// the frame; encoders in this library set them to zero so frames compare equal byte for byte.
struct Frame {
  uint32_t id = 0;  // 11-bit CAN identifier (COB-ID), 0..0x7FF
  uint8_t len = 0;  // data length in bytes, 0..8 (classic DLC)
  std::array<uint8_t, 8> data{};
};

inline constexpr uint32_t kMaxStandardId = 0x7FFu;
inline constexpr uint8_t kClassicMaxLen = 8u;

inline constexpr bool operator==(const Frame& a, const Frame& b) {
  if (a.id != b.id || a.len != b.len) return false;
  for (std::size_t i = 0; i < a.len && i < a.data.size(); ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}
inline constexpr bool operator!=(const Frame& a, const Frame& b) {
  return !(a == b);
}

// --- Node ids ---------------------------------------------------------------------------------
// CiA 301: a node id is 1..127; 0 addresses all nodes in NMT commands only.
inline constexpr uint8_t kMaxNodeId = 127u;
inline constexpr bool is_valid_node_id(uint8_t node_id) {
  return node_id >= 1u && node_id <= kMaxNodeId;
}

// Project convention: the drive amplifier of joint j (1..6) is node j; the joint controller
// (dservo-fw --joint j) is node kControllerNodeIdBase + j. The controller's node id is used for
// its heartbeat, which the drive consumes (object 0x1016) to detect a dead controller.
inline constexpr uint8_t kControllerNodeIdBase = 0x40u;
inline constexpr uint8_t kMaxJoints = 6u;
inline constexpr uint8_t drive_node_id(uint8_t joint) {
  return joint;
}
inline constexpr uint8_t controller_node_id(uint8_t joint) {
  return static_cast<uint8_t>(kControllerNodeIdBase + joint);
}

// --- COB-IDs: function code + node id (CiA 301 predefined connection set) ---------------------
enum class FunctionCode : uint32_t {
  kNmt = 0x000u,        // NMT module control, broadcast, no node id
  kSync = 0x080u,       // SYNC, broadcast, no node id
  kEmcy = 0x080u,       // EMCY: 0x080 + node id (1..127 -> 0x081..0x0FF)
  kTpdo1 = 0x180u,      // drive -> controller: cyclic feedback
  kRpdo1 = 0x200u,      // controller -> drive: cyclic command
  kTpdo2 = 0x280u,      // drive -> controller: statusword, event driven
  kRpdo2 = 0x300u,      // unused by this profile
  kSdoTx = 0x580u,      // SDO server -> client (drive answers)
  kSdoRx = 0x600u,      // SDO client -> server (controller asks)
  kHeartbeat = 0x700u,  // NMT error control: heartbeat and boot-up
};

inline constexpr uint32_t kNmtCobId = 0x000u;
inline constexpr uint32_t kSyncCobId = 0x080u;

// COB-ID of a node-addressed service. Precondition: is_valid_node_id(node_id); an invalid node
// id yields 0 (the NMT id), which no decoder of a node-addressed service accepts.
inline constexpr uint32_t cob_id(FunctionCode fc, uint8_t node_id) {
  return is_valid_node_id(node_id) ? static_cast<uint32_t>(fc) + node_id : 0u;
}

// Splits a COB-ID of a node-addressed service back into function code and node id. Returns
// false for the broadcast ids (NMT 0x000, SYNC 0x080) and ids outside the predefined set.
struct CobIdParts {
  FunctionCode function = FunctionCode::kNmt;
  uint8_t node_id = 0;
};
bool split_cob_id(uint32_t id, CobIdParts& out);

// --- Little-endian byte access (CANopen transmits every multi-byte value LSB first) ----------
namespace bytes {
inline constexpr void put_u16(std::array<uint8_t, 8>& d, std::size_t at, uint16_t v) {
  d[at] = static_cast<uint8_t>(v & 0xFFu);
  d[at + 1] = static_cast<uint8_t>(v >> 8);
}
inline constexpr void put_u32(std::array<uint8_t, 8>& d, std::size_t at, uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) d[at + i] = static_cast<uint8_t>((v >> (8u * i)) & 0xFFu);
}
inline constexpr uint16_t get_u16(const std::array<uint8_t, 8>& d, std::size_t at) {
  return static_cast<uint16_t>(d[at] | (d[at + 1] << 8));
}
inline constexpr uint32_t get_u32(const std::array<uint8_t, 8>& d, std::size_t at) {
  uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i) v |= static_cast<uint32_t>(d[at + i]) << (8u * i);
  return v;
}
// Signed <-> unsigned two's-complement reinterpretation. Signed -> unsigned is modular (well
// defined); unsigned -> signed is written out because it is implementation-defined in C++17.
inline constexpr uint16_t from_i16(int16_t v) {
  return static_cast<uint16_t>(v);
}
inline constexpr int16_t to_i16(uint16_t v) {
  return v >= 0x8000u ? static_cast<int16_t>(static_cast<int32_t>(v) - 65536)
                      : static_cast<int16_t>(v);
}
inline constexpr uint32_t from_i32(int32_t v) {
  return static_cast<uint32_t>(v);
}
inline constexpr int32_t to_i32(uint32_t v) {
  return v >= 0x80000000u ? static_cast<int32_t>(v - 0x80000000u) + INT32_MIN
                          : static_cast<int32_t>(v);
}
inline constexpr uint8_t from_i8(int8_t v) {
  return static_cast<uint8_t>(v);
}
inline constexpr int8_t to_i8(uint8_t v) {
  return v >= 0x80u ? static_cast<int8_t>(static_cast<int32_t>(v) - 256) : static_cast<int8_t>(v);
}
}  // namespace bytes

}  // namespace dservo::protocol
