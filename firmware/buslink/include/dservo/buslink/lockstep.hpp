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
//  Rule 2, the controller's cycle (`is_cycle_feedback`, and SyncClock for the cycle number and
//    the SYNC counter s_k). A controller takes the frames that came before the SYNC as this
//    cycle's; after the SYNC, when its drive's feedback is due, it waits (bounded) for its
//    drive's TPDO1; then it steps once and sends its frames with its RPDO1 last. Both cyclic
//    frames carry a_k = s_k mod 15: the drive's TPDO1 of cycle k, and the controller's RPDO1
//    answering it; the controller accepts only the TPDO1 of cycle k (e2e_check_bound against
//    s_k). A controller never falls behind: when it takes a SYNC while newer ones are already
//    waiting (it was stopped), it drains to the newest, counts the cycles it skipped and answers
//    only the newest.
//
//  Rule 3, the end of a controller's cycle (`ends_controller_cycle`). At the SYNC producer a
//    controller's cycle k ends only with an accepted RPDO1 of cycle k: one that passed the
//    cycle binding at its drive (E2E: CRC and length good, alive counter a_k = s_k mod 15 of
//    SYNC k, the first such frame in the cycle; protocol/e2e.hpp e2e_check_bound). A corrupted,
//    repeated (duplicated, replayed) or late frame (the counter of an earlier cycle) never ends
//    a cycle: it is counted and never acted on. The plant advances one period when the cycle of
//    every driven joint has ended; a joint whose cycle has not ended by the producer's
//    wall-clock deadline has missed that cycle (counted; its drive treats the cycle as stale).
//    Why: a cycle ended by any other frame lets the plant run ahead of the controller's
//    commands, and each such cycle adds one cycle of command lag for the rest of the run (a 1 %
//    duplication of RPDO1s did that). With the binding, the command applied over
//    [t_k, t_k+1] is the controller's answer to the feedback of t_k or nothing, never an older one:
//    lag is impossible by construction. What the drive then does with the content (ignored
//    outside NMT Operational, refused for a wrong setpoint kind) is the drive's business: the
//    answer of cycle k arrived, and the bus does not wait any longer for it.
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
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::buslink {

namespace proto = dservo::protocol;

// What the drive made of a controller's RPDO1: kAccepted when it passed the cycle binding
// (e2e_check_bound gave kOk for the drive's current cycle), kRejected otherwise (wrong CRC or
// length, repeated, late, wrong sequence).
enum class CommandVerdict : uint8_t { kAccepted, kRejected };
inline constexpr CommandVerdict command_verdict(proto::E2EStatus bound_check) {
  return bound_check == proto::E2EStatus::kOk ? CommandVerdict::kAccepted
                                              : CommandVerdict::kRejected;
}

// Rule 3. True if `f`, handled by the drive `drive_node_id` with `verdict`, ends its
// controller's cycle: only an accepted RPDO1 of that drive.
constexpr bool ends_controller_cycle(const proto::Frame& f, uint8_t drive_node_id,
                                     CommandVerdict verdict) {
  return f.id == proto::cob_id(proto::FunctionCode::kRpdo1, drive_node_id) &&
         verdict == CommandVerdict::kAccepted;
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
