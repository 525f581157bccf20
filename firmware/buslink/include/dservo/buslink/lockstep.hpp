// The lockstep contract of the dservo bus, in one place. Every SYNC producer (dservo-sim run,
// the stand-in drive) and every joint controller (dservo-fw, the stand-in controller) keeps these
// rules, so that a lockstep run gives the same bytes every time whatever the order in which the
// operating system runs the processes. Pure: no I/O, no heap, no exceptions.
//
// Cycle k of the bus:
//
//  Rule 1, the start of a cycle (`order_cycle_start`). The SYNC producer makes every drive's
//    frames of the cycle at once (the sensors at t_k) and puts them on the bus in this order:
//    each drive's frames that are not PDOs (its heartbeat when due, EMCY), then the SYNC, then
//    each drive's PDOs, its TPDO1 last. A controller that waits for no PDO (its drive not yet
//    operational) steps as soon as it has the SYNC, so everything else its drive said in the
//    cycle must already be in front of it; a controller that waits for its TPDO1 then has every
//    other frame of its drive's burst.
//
//  Rule 2, the controller's cycle (`is_cycle_feedback`, and SyncClock for the cycle number).
//    A controller takes the frames that came before the SYNC as this cycle's; after the SYNC,
//    when its drive's feedback is due, it waits (bounded) for its drive's TPDO1; then it steps
//    once and sends its frames with its RPDO1 last.
//
//  Rule 3, the end of a controller's cycle (`ends_controller_cycle`). At the SYNC producer a
//    controller's cycle ends with its RPDO1. The plant advances one period when the cycle of
//    every driven joint has ended (or the producer's deadline passed).
//
//  Rule 4, holding back (`CycleGate`). A frame from a controller that reaches the SYNC producer
//    after that controller's cycle ended belongs to the next cycle: it is held and handed to the
//    drive first thing in cycle k + 1, so what a drive sees in a cycle never depends on how the
//    joints' frames interleave on the bus.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/buslink/frame_list.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::buslink {

namespace proto = dservo::protocol;

// What the drive made of a controller's RPDO1 (it checks E2E, length and fields first).
enum class CommandVerdict : uint8_t { kAccepted, kRejected };

// Rule 3. True if `f`, handled by the drive `drive_node_id`, ends its controller's cycle.
// Today any RPDO1 of that drive does, accepted or not: a frame that failed its check still says
// "this joint is done with the cycle" (the drive counts it and treats the cycle as stale).
// Tightening the rule to "a valid RPDO1 of this cycle" is a change of this function only.
constexpr bool ends_controller_cycle(const proto::Frame& f, uint8_t drive_node_id,
                                     CommandVerdict verdict) {
  static_cast<void>(verdict);
  return f.id == proto::cob_id(proto::FunctionCode::kRpdo1, drive_node_id);
}

// Rule 2. True if `f` is the feedback a controller of drive `drive_node_id` waits for after the
// SYNC: its drive's TPDO1 (whether it then passes the E2E check is the joint's business).
constexpr bool is_cycle_feedback(const proto::Frame& f, uint8_t drive_node_id) {
  return f.id == proto::cob_id(proto::FunctionCode::kTpdo1, drive_node_id);
}

// Rule 1: where a drive's frame goes in the start of a cycle.
enum class SyncSlot : uint8_t {
  kBeforeSync,  // not a PDO: heartbeat, EMCY, SDO answers, boot-up
  kAfterSync,   // a PDO other than TPDO1 (TPDO2)
  kLast,        // TPDO1: the last frame of its drive's burst
};
SyncSlot sync_slot(const proto::Frame& f);

// One drive's frames of the cycle start, in the order the drive made them.
struct DriveBurst {
  const proto::Frame* frames = nullptr;
  std::size_t count = 0;
};

// Rule 1. Writes the start of a cycle in bus order into out[0..cap): every burst's kBeforeSync
// frames (bursts in the given order, each burst's own order kept), then `sync` (nullptr: none),
// then for each burst its kAfterSync frames and then its kLast frames. Returns the number
// written; frames beyond `cap` are not written (the return value stays below the total).
std::size_t order_cycle_start(const DriveBurst* bursts, std::size_t burst_count,
                              const proto::Frame* sync, proto::Frame* out, std::size_t cap);

// Rule 4 for one controller at the SYNC producer. Capacity N frames held per cycle; a frame
// beyond that is dropped and counted (a controller sends a handful of frames per cycle).
template <std::size_t N>
class CycleGate {
 public:
  // A new cycle: the controller's cycle is open again.
  void open() { ended_ = false; }
  // The frames held from the last cycle, moved into `out` (in their order): the caller admits
  // them again, first, before anything received in the new cycle.
  void release(FrameList<N>& out) {
    out = held_;
    held_.clear();
  }
  // The frame just handled ended the controller's cycle (rule 3).
  void end() { ended_ = true; }
  bool ended() const { return ended_; }
  // True: hand `f` to the drive now. False: its controller's cycle has ended, `f` is held for
  // the next cycle (or dropped, and counted, when N are already held).
  bool admit(const proto::Frame& f) {
    if (!ended_) return true;
    held_.push(f);
    return false;
  }
  uint64_t dropped() const { return held_.dropped(); }

 private:
  FrameList<N> held_{};
  bool ended_ = false;
};

}  // namespace dservo::buslink
