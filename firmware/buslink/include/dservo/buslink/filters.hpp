// The acceptance lists of the bus's nodes, built from protocol::cob_id (never literal COB-IDs).
// Pure; the hal adapter (frame_bridge.hpp) turns a list into a hal::CanFilterTable.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace dservo::buslink {

// A short list of exact 11-bit COB-IDs, capacity in the type.
struct CobIdList {
  static constexpr std::size_t kCapacity = 8;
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

}  // namespace dservo::buslink
