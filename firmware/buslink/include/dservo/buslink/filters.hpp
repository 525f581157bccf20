// The acceptance lists of the bus's nodes, built from protocol::cob_id (never literal COB-IDs).
// Pure; the hal adapter (frame_bridge.hpp) turns a list into a hal::CanFilterTable.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace dservo::buslink {

// A short list of exact 11-bit COB-IDs, capacity in the type.
struct CobIdList {
  static constexpr std::size_t kCapacity = 16;  // hal::kCanMaxFilters
  std::array<uint32_t, kCapacity> ids{};
  std::size_t count = 0;
  constexpr bool add(uint32_t id) {
    if (count == kCapacity) return false;
    ids[count++] = id;
    return true;
  }
};

// What the controller of drive `drive_node_id` listens to: NMT and SYNC (broadcasts), and its
// drive's EMCY, TPDO1, TPDO2, SDO answers and heartbeat. Nothing of the other joints: each
// controller knows only its own joint.
CobIdList controller_listens_to(uint8_t drive_node_id);
// A commanded controller (node `controller_node_id`) on a one-bus system listens to its drive
// as above and to its supervisor: its RPDO1..RPDO4 of the system bus, the supervisor's
// heartbeat (firmware/protocol system.hpp) and SDO requests to its own server (0x600 + node).
CobIdList commanded_controller_listens_to(uint8_t drive_node_id, uint8_t controller_node_id);
// On a second bus, the system bus (dservo-fw --system-bus): what a commanded controller listens
// to there, its RPDO1..RPDO4, the supervisor's heartbeat and its SDO requests (the SYNC and NMT
// stay on the drive bus, where controller_listens_to takes them).
CobIdList system_bus_controller_listens_to(uint8_t controller_node_id);

}  // namespace dservo::buslink
