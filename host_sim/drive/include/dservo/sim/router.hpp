// Where a frame from the bus goes in the simulator: to the drive of one driven joint, to all
// drives (an NMT broadcast), or nowhere; which frames are the simulator's own (seen again by
// own-frame delivery); and, in lockstep, rule 4 of the bus contract: a controller's frames that
// arrive after its cycle ended are held for the next cycle
// (firmware/buslink/include/dservo/buslink/lockstep.hpp). No I/O, no allocation after set-up.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "dservo/buslink/lockstep.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::sim {

struct Route {
  enum class Kind : std::uint8_t {
    kNone,       // not for any driven joint's drive
    kDrive,      // for the drive with index `drive` (into the driven joints)
    kAllDrives,  // an NMT command for all nodes
  };
  Kind kind = Kind::kNone;
  std::size_t drive = 0;
};

class Router {
 public:
  static constexpr std::size_t kHoldCapacity = 32;  // frames held per controller and cycle
  using Held = buslink::FrameList<kHoldCapacity>;

  /// `joints`: the driven joints, 1-based; drive index k is joints[k].
  explicit Router(const std::vector<int>& joints);

  /// A frame the simulator itself produces: SYNC, and a driven drive's EMCY, TPDO1, TPDO2,
  /// SDO answer and heartbeat.
  bool is_own(std::uint32_t id) const;
  /// A controller's frame: NMT (for one drive or all), RPDO1, SDO request, its heartbeat.
  Route route(const protocol::Frame& f) const;

  // Rule 4, per drive k: see buslink::CycleGate.
  void open_cycle(std::size_t k) { gates_[k].open(); }
  void release(std::size_t k, Held& out) { gates_[k].release(out); }
  bool admit(std::size_t k, const protocol::Frame& f) { return gates_[k].admit(f); }
  void end_cycle(std::size_t k) { gates_[k].end(); }
  bool cycle_ended(std::size_t k) const { return gates_[k].ended(); }
  bool all_ended() const;
  std::uint64_t dropped() const;  ///< frames beyond the hold capacity, all drives

 private:
  static constexpr int kNoDrive = -1;
  std::array<int, protocol::kMaxJoints + 1> drive_of_joint_{};  // kNoDrive if not driven
  std::vector<buslink::CycleGate<kHoldCapacity>> gates_;
};

}  // namespace dservo::sim
