// The simulator's cycle logic with no I/O: the plant (Plant) and one emulated drive (DriveNode)
// per driven joint, the routing of the controllers' frames, and the bus contract of
// firmware/buslink/include/dservo/buslink/lockstep.hpp. It never touches a socket, a clock, a
// thread or a file: a scheduler (lockstep or real time, drive/src/) runs it over a hal::CanBus,
// and an in-process engine can run it with no bus at all.
//
// A run, call by call (each call returns the frames to put on the bus, in order; the caller
// sends them before the next call):
//   boot()                 every drive's boot-up
//   announce()             every drive's heartbeat (while waiting for the controllers)
//   on_frame(f)            one frame received from the bus (any frame; others are ignored): the
//                          drives' immediate answers (SDO)
//   begin_cycle()          cycle k: the start of the cycle in bus order (rule 1), then the
//                          answers to the frames held back from cycle k - 1 (rule 4), then
//                          the frames injected at cycle k and the drives' answers to them
//   cycle_complete()       every driven joint's controller ended its cycle (rule 3: with an
//                          RPDO1 of this cycle that passed the binding at its drive)
//   end_cycle()            the drives step with this cycle's commands, the plant advances one
//                          period: the drives' frames (EMCY) and one telemetry row per joint
//   shut_down()            the drives leave the bus (power stage off, NMT Stopped heartbeat)
// Time is the cycle number; nothing here allocates after construction.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "dservo/buslink/frame_list.hpp"
#include "dservo/sim/drive_node.hpp"
#include "dservo/sim/injected_frame.hpp"
#include "dservo/sim/model.hpp"
#include "dservo/sim/plant.hpp"
#include "dservo/sim/router.hpp"
#include "dservo/sim/run_outputs.hpp"
#include "dservo/sim/sim_fault.hpp"
#include "dservo/sim/types.hpp"

namespace dservo::sim {

struct SimCoreConfig {
  ArmModel model;
  std::vector<int> joints;  ///< driven joints, 1-based, strictly increasing
  double period_s = 0.001;
  std::optional<JointVector> initial_q_rad;     ///< all joints; default 0
  std::optional<PayloadChange> payload_change;  ///< replaces the model file's, if given
  std::uint32_t hold_stale_cycles = 1;          ///< DriveNodeConfig (see drive_node.hpp)
  std::uint32_t rpdo_timeout_cycles = 20;
  /// Lockstep: a controller's frames after its cycle ended wait for the next cycle (rule 4).
  /// Real time: every frame is handed on as it comes.
  bool hold_back = true;
  /// Injected faults (sim_fault.hpp); each joint must be a driven one (std::invalid_argument).
  std::vector<SimFault> faults;
  /// Frames put on the bus at a cycle (injected_frame.hpp); an identifier the simulator sends
  /// itself is refused (std::invalid_argument).
  std::vector<InjectedFrame> injected_frames;
};

class SimCore {
 public:
  static constexpr std::size_t kMaxFrames = 256;  ///< frames of one call
  using Frames = buslink::FrameList<kMaxFrames>;

  struct CycleEnd {
    std::uint64_t cycle = 0;  ///< the cycle that ended
    Frames frames;            ///< to send (in that cycle)
    std::array<TelemetryRow, kMaxJoints> rows{};
    std::size_t row_count = 0;
  };

  explicit SimCore(const SimCoreConfig& config);

  const Frames& boot();
  const Frames& announce();
  const Frames& on_frame(const protocol::Frame& f);
  const Frames& begin_cycle();
  bool cycle_complete() const { return router_.all_ended(); }
  /// Drive k's controller ended its cycle: an RPDO1 of this cycle passed the binding at drive k
  /// (lockstep: the cycle may end; real time: a command for the cycle came before the next
  /// SYNC). Rejected, repeated and late frames never end it.
  bool cycle_ended(std::size_t k) const { return router_.cycle_ended(k); }
  const CycleEnd& end_cycle();
  const Frames& shut_down();

  /// Before the first cycle: a boot-up or heartbeat of drive k's controller has been seen.
  bool controller_seen(std::size_t k) const { return controller_seen_[k]; }
  bool controllers_seen() const;

  std::uint64_t cycle() const { return cycle_; }  ///< the current (or next) cycle
  /// The counter of the current cycle's SYNC (1..240; 0 before the first cycle).
  std::uint8_t sync_counter() const { return sync_counter_; }
  std::size_t drive_count() const { return drives_.size(); }
  const DriveNode& drive(std::size_t k) const { return drives_[k]; }
  int joint(std::size_t k) const { return joints_[k]; }
  const std::vector<int>& held_joints() const { return held_joints_; }  ///< by their brakes
  const Router& router() const { return router_; }

 private:
  std::uint32_t cycle32() const { return static_cast<std::uint32_t>(cycle_); }
  void take_outputs(DriveNode& d, Frames& into);
  // f(drive) for every drive, their frames in drive order.
  template <class F>
  const Frames& each_drive(F&& f);
  void deliver(std::size_t k, const protocol::Frame& f);
  void deliver_or_hold(std::size_t k, const protocol::Frame& f);
  // A frame of the bus to the drives it addresses (their answers into out_).
  void route(const protocol::Frame& f);
  // The injected faults that start at the current cycle's SYNC (stall, drive fault, reset).
  void start_faults();
  // The encoder count drive k reports this cycle: the plant's, or as an injected fault has it.
  std::int64_t reported_counts(std::size_t k, std::int64_t true_counts);

  double period_s_;
  std::vector<int> joints_;
  std::vector<int> held_joints_;
  bool hold_back_;
  Plant plant_;
  std::vector<DriveNode> drives_;
  Router router_;
  std::vector<bool> controller_seen_;
  JointVector v_c_V_;
  Frames out_;
  CycleEnd end_;
  std::uint64_t cycle_ = 0;
  std::uint8_t sync_counter_ = 0;
  bool in_cycles_ = false;  // the first cycle has begun
  std::vector<SimFault> faults_;
  std::vector<std::size_t> fault_drive_;   // faults_[i] acts on drives_[fault_drive_[i]]
  std::vector<std::int64_t> last_counts_;  // per drive: the count reported last cycle
  std::vector<InjectedFrame> injected_;
};

}  // namespace dservo::sim
