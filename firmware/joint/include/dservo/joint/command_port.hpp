// The joint controller as the supervisor's CiA 402 device on the system bus: what arrives from
// the supervisor (RPDO1 command, RPDO2 PP set-point, RPDO3/RPDO4 stream knots, its heartbeat),
// reduced at every SYNC to what the joint's loop must do, and the status the joint reports in
// its own slot (TPDO1 status, TPDO2 position). The frame layouts, the SYNC binding, the start
// rule and the stream's binding rules are firmware/protocol's (README "The commandable joint");
// this file decides, per SYNC, in this order:
//
//   1. heartbeat consumer of the supervisor (0x1016): a timeout while the loop is commanded
//      is a link stop (controlled stop and hold, statusword bit 15, EMCY 0x8130 once);
//   2. the controlword in force (RPDO1 taken over at this SYNC, track_command for its edges)
//      through the CiA 402 state machine (cia402::drive_step), with the joint's own situation
//      as its inputs: a latched fault is transition 13, the end of the quick stop ramp 12;
//   3. PP (mode 1): on the new-set-point edge, decide_setpoint; an accepted set-point becomes
//      a move that begins exactly `delay` SYNCs later (every joint given the same start
//      counter begins in the same cycle);
//   4. CSP (mode 8): stream_at_sync; a new knot ahead becomes the next Hermite segment; the
//      gap counter above 0x2103 is a link stop;
//   5. halt (bit 8): a controlled stop along the halt ramp and hold; on release PP re-plans
//      to the same target from the held state, CSP waits for a knot ahead.
// A link stop stays (bit 15) until a new command: a new PP set-point or a stream knot ahead.
//
// The port is also the controller's SDO server (0x600 + node in, 0x580 + node out): a request
// is answered at once from the controller's object dictionary (controller_od.hpp) and the
// answer goes out in the next own slot in TPDO2's place. The configuration fills the
// dictionary at configure(); a write changes what the port and the joint use from the next
// command on (a profile limit, a stop ramp, a window, the heartbeat, the stream's knot
// period); the live objects (statusword, mode, position, following error, gap, error code)
// hold the last SYNC's values.
//
// The port never moves the joint itself: it returns a CommandIntent, and the joint (or a
// test) applies it to its control step (control_step.hpp: begin_move_*, stream_*,
// begin_commanded_stop). No heap, no exceptions, no clock but the SYNC count.
#pragma once

#include <cstdint>

#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/servo_command.hpp"
#include "dservo/protocol/stream.hpp"
#include "dservo/protocol/system.hpp"

namespace dservo::joint {

namespace proto = dservo::protocol;

struct CommandPortConfig {
  uint8_t node_id = 0x41;               // the controller's node id on the system bus
  uint32_t period_us = 1000;            // SYNC period
  uint8_t overflow = 240;               // 0x1019
  uint8_t knot_period = 4;              // 0x60C2 sub 1, SYNCs per knot
  uint8_t gap_limit = 3;                // 0x2103, knots
  uint32_t supervisor_heartbeat = proto::nmt::consumer_entry(proto::system::kSupervisorNodeId, 250);  // 0x1016.1
  uint8_t slot_period = 6;              // 0x1800 sub 2
  uint8_t slot_start = 0x41;            // 0x1800 sub 6
  uint32_t torque_lsb_uNm = 10000;      // 0x2104
  int16_t profile_type = -1;            // 0x6086: -1 quintic with the set-point's duration, 0 trapezoid
  double profile_velocity_rad_s = 1.0;  // 0x6081
  double profile_acceleration_rad_s2 = 5.0;  // 0x6083
  double profile_deceleration_rad_s2 = 5.0;  // 0x6084 (and the halt ramp)
  double quick_stop_deceleration_rad_s2 = 20.0;  // 0x6085 (and every link stop)
  double stop_jerk_rad_s3 = 500.0;      // 0x210A
  double following_error_window_rad = 0.01;  // 0x6065
  double position_window_rad = 0.001;   // 0x6067 (target reached)
  // The controller's own EMCY and heartbeat go out on the system bus as well, in its own slot
  // (queue_event): set where the system bus is a bus apart from the drive bus (dservo-fw
  // --system-bus), so that a supervisor there hears them. On one bus they are on it already.
  bool events_on_system_bus = false;
};

// What the joint tells the port at each SYNC (its own view; the port keeps no copy of it).
struct JointSituation {
  bool drive_ready = false;   // the drive is enabled and the loop can be closed
  bool fault = false;         // a fault is latched in the joint
  bool fault_active = false;  // ... and its reaction still runs (a reset cannot clear it yet)
  bool at_rest = false;       // the reference is at rest (a stop ended, a hold, a move arrived)
  double q_rad = 0;           // measured position
  double q_d_rad = 0;         // the reference of the last cycle
  bool internal_limit = false;  // the voltage saturated in the last cycle
  uint16_t error_code = 0;    // the EMCY code of the latched fault (0x603F), 0 without one
};

enum class StopReason : uint8_t { kNone, kQuickStop, kHalt, kStreamGap, kSupervisorLost };

// What the loop must do from this SYNC on (each field acts once, in the order listed).
struct CommandIntent {
  bool close_loop = false;  // Operation enabled or Quick stop active: the loop stays closed
  bool open_loop = false;   // the state left them: brake and torque off (Disable operation)
  bool fault_reset = false;  // transition 15: the joint may clear its latched fault
  StopReason stop = StopReason::kNone;  // begin a controlled stop along `stop_deceleration`
  double stop_deceleration_rad_s2 = 0;
  double stop_jerk_rad_s3 = 0;  // 0x210A
  bool move = false;         // begin a PP move now, as of `move_late_cycles` SYNCs ago
  uint32_t move_late_cycles = 0;  // the start SYNC was missed (a skipped cycle) by this many
  double target_rad = 0;
  bool quintic = true;       // quintic in duration_s, else trapezoid within the profile limits
  double duration_s = 0;
  bool segment = false;      // a stream segment from the reference in force to the knot
  uint32_t knot_in_cycles = 0;  // the knot holds this many SYNCs from now
  double knot_q_rad = 0, knot_qd_rad_s = 0, knot_qdd_rad_s2 = 0, knot_torque_Nm = 0;
};

struct CommandPortCounters {
  uint32_t frames_rejected = 0;     // RPDO1/RPDO2 frames that failed a check (not no-data)
  uint32_t setpoints_accepted = 0;
  uint32_t setpoints_refused = 0;
  uint32_t moves_started = 0;       // accepted set-points whose start SYNC came
  uint32_t link_stops = 0;          // stream gaps and supervisor losses that stopped the joint
  uint32_t supervisor_timeouts = 0;
  uint32_t stream_gaps = 0;
  uint32_t segments = 0;
  uint32_t sdo_requests = 0;        // SDO requests to this node answered (aborts included)
  uint32_t sdo_aborts = 0;          // ... of them answered with an abort
  uint32_t sdo_writes = 0;          // ... of them that changed an object
  uint32_t sdo_answers_replaced = 0;  // answers not sent yet when the next request came
  uint32_t events_sent = 0;         // the controller's EMCY and heartbeats sent in its own slot
  uint32_t events_dropped = 0;      // ... dropped, the queue full (the oldest EMCY goes)
};

inline constexpr std::size_t kMaxPortFrames = 2;
struct PortOutputs {
  proto::Frame frames[kMaxPortFrames]{};
  std::size_t count = 0;
  bool emcy_supervisor_lost = false;  // the joint sends EMCY 0x8130 (once, on the edge)
};

class CommandPort {
 public:
  void configure(const CommandPortConfig& c);
  // NMT Start: the system-bus PDO streams of the node restart at counter 0 (both ends), and
  // nothing commanded before is kept.
  void restart();
  // A system-bus frame that arrived in the current SYNC window (taken over at the next SYNC).
  void receive(const proto::Frame& f);
  // An SDO request to this node (0x600 + node) in NMT state `nmt` (the joint passes it only
  // where CiA 301 allows SDO): answered now, the answer sent in the next own slot. A second
  // request before that replaces the first answer (an SDO client waits for each; counted).
  void receive_sdo(const proto::Frame& f, proto::nmt::NodeState nmt);
  // The controller's own EMCY or heartbeat, for the system bus (events_on_system_bus; else
  // ignored): it goes out in an own slot in TPDO2's place, after a pending SDO answer, EMCY
  // before heartbeat, oldest first. A heartbeat replaces one still waiting (only the newest
  // NMT state counts); an EMCY with the queue full pushes out the oldest EMCY (counted).
  void queue_event(const proto::Frame& f);
  // The SYNC with counter `now` (1..overflow) at cycle `cycle`: decide what the loop does.
  CommandIntent at_sync(uint32_t cycle, uint8_t now, const JointSituation& js, PortOutputs& out);

  proto::cia402::State state() const { return fsa_.state; }
  // The supervisor wants the power stage: Operation enabled or Quick stop active, or Switched
  // on with Enable operation in force (the joint then enables its drive; the state follows).
  bool power_requested() const;
  int8_t mode() const { return mode_display_; }
  uint16_t statusword() const { return statusword_; }
  bool link_stopped() const { return link_stop_; }
  const CommandPortCounters& counters() const { return counters_; }
  // What the port and the joint use now: the configuration, with the SDO writes since.
  const CommandPortConfig& config() const { return cfg_; }
  const proto::controller_od::Store& objects() const { return od_; }
  const proto::system::StreamCounters& stream_counters() const { return stream_.counters; }

 private:
  void take_setpoint(const proto::system::CommandEvents& ev, uint8_t now);
  void follow_stream(uint8_t now, CommandIntent& in);
  uint32_t now_us() const {
    return static_cast<uint32_t>(static_cast<uint64_t>(cycle_) * cfg_.period_us);
  }
  void link_stop(StopReason why, CommandIntent& in);
  void emit_status(uint8_t now, const JointSituation& js, PortOutputs& out);
  void objects_from_config();
  void config_from_objects();
  void derive_from_config();

  CommandPortConfig cfg_{};
  proto::system::StreamConfig stream_cfg_{};
  proto::nmt::HeartbeatConsumerConfig hb_cfg_{};
  proto::nmt::HeartbeatConsumerState hb_{};
  proto::E2ECheckerState cmd_rx_{}, sp_rx_{};
  proto::E2ESender status_tx_{}, position_tx_{};
  proto::system::Command window_cmd_{};   // the newest RPDO1 of the open window
  bool window_has_cmd_ = false;
  proto::system::Command cmd_{};          // the RPDO1 in force
  proto::system::Setpoint window_sp_{};
  bool window_has_sp_ = false;
  proto::system::Setpoint sp_{};
  bool have_sp_ = false;
  proto::system::CommandTracker tracker_{};
  proto::cia402::DriveState fsa_{};
  proto::system::StreamState stream_{};
  int8_t mode_display_ = 0;
  uint16_t statusword_ = 0;
  bool ack_ = false;           // bit 12 (PP)
  bool refused_ = false;       // bit 14
  bool link_stop_ = false;     // bit 15
  bool halted_ = false;
  bool move_active_ = false;   // a PP move (or its pending start) is in progress
  bool pending_move_ = false;  // an accepted set-point waiting for its start SYNC
  bool pending_quintic_ = true;
  bool move_started_ = false;  // the accepted move has begun (it ends at rest)
  bool ack_accepted_ = false;  // a set-point was accepted at this SYNC
  uint8_t pending_start_ = 0;  // the SYNC counter the pending move starts at
  uint8_t last_sync_ = 0;      // the SYNC window the frames arrive in
  uint8_t gap_ = 0;
  double target_rad_ = 0;
  double pending_duration_s_ = 0;
  bool last_knot_valid_ = false;
  uint8_t last_knot_tag_ = 0;  // the knot the current segment ends at
  uint32_t cycle_ = 0;
  uint8_t accepted_id_ = 0;
  CommandPortCounters counters_{};
  static constexpr std::size_t kMaxEvents = 4;
  proto::Frame events_[kMaxEvents]{};  // EMCYs oldest first, then at most one heartbeat
  std::size_t event_count_ = 0;
  proto::controller_od::Store od_{};
  proto::Frame sdo_answer_{};
  bool sdo_pending_ = false;  // an answer waits for the own slot
};

}  // namespace dservo::joint
