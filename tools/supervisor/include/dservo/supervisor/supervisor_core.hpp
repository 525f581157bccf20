// The supervisor of the joints on the system bus, with no I/O: the bus master's side of the
// protocol in firmware/protocol (README "The commandable joint"). The caller hands in every
// frame it receives (receive()) and, at each SYNC, sends what at_sync() returns; requests
// (enable, a coordinated move, quick stop, fault reset) queue frames that go out one per SYNC,
// so that the supervisor sends at most one frame besides its heartbeat in a cycle (the slot
// rule of the bus budget).
//
// A supervisor that joins running joints (a terminal command after another) cannot know the
// alive counter the joint's receiver last saw: the first frame of each of its PDOs to a joint
// goes out twice, with consecutive counters, so that one of them is never taken for a repeat
// (the joint's RPDO receivers accept any other step of the counter, max_delta 14). Sending a
// controlword or a set-point twice changes nothing: the joint acts on edges and on the id.
//
// A coordinated move gives every joint the same start SYNC counter, chosen when the move is
// queued far enough ahead (the queue's length plus a margin) that every joint's RPDO1 arrives
// before it: all joints start in that cycle (start_rule), and with one duration they arrive
// together.
//
// The joints' status (TPDO1: statusword, mode, following error, gap; TPDO2: position, the last
// accepted set-point) is decoded with the E2E checks, and kept per joint with the cycle it came
// in. Host code (std::vector, no real-time rules); deterministic: no clock but the SYNC count.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "dservo/protocol/protocol.hpp"

namespace dservo::supervisor {

namespace dp = dservo::protocol;

struct JointView {
  int joint = 0;                    // 1..6 (controller node 0x40 + joint)
  bool seen = false;                // a valid TPDO1 arrived
  dp::system::Status status{};      // the last valid TPDO1
  bool have_position = false;
  double position_rad = 0;          // the last valid TPDO2
  uint8_t accepted_setpoint = 0;
  uint64_t status_sync = 0;         // SYNCs seen when the last TPDO1 came
  uint32_t emcy = 0;                // EMCY frames of the joint controller
  dp::emcy::Emergency last_emcy{};  // the last one (code 0x0000: its error was reset)
  uint32_t heartbeats = 0;          // heartbeats (and boot-ups) of the joint controller
  dp::nmt::NodeState nmt_state = dp::nmt::NodeState::kInitialising;  // the last one's state
  uint64_t heartbeat_cycle = 0;     // the supervisor's cycle() when the last one came
  uint64_t silent_periods = 0;      // SYNC periods since it came (as of the last SYNC)
  bool lost = false;                // heard, then silent beyond the joint heartbeat timeout
  uint32_t sdo_answers = 0;         // SDO answers of the joint controller's server
  dp::sdo::Message last_sdo{};      // the last one (an upload or download response, or an abort)

  dp::cia402::State state() const;  // kNotReadyToSwitchOn until seen
  bool bit(uint16_t mask) const { return seen && (status.statusword & mask) != 0; }
  double following_error_rad() const { return dp::system::following_error_from_raw(status.following_error); }
};

struct MoveTarget {
  int joint = 0;
  double q_rad = 0;
};

// One knot of one joint in a CSP stream: the desired state and the torque offset (0x60B2, the
// centralized feedforward, joint side) that hold exactly at the knot's SYNC.
struct Knot {
  double q_rad = 0, qd_rad_s = 0, qdd_rad_s2 = 0, torque_Nm = 0;
};

// A CSP stream of every supervised joint: knots[i][r] is knot i of the joint of rank r (the
// order of the supervisor's joint list), one knot every `period` SYNCs. It begins and ends at
// rest (q' = q'' = 0), so that the joints take it from holding and hold after it.
struct StreamPlan {
  std::vector<std::vector<Knot>> knots;
  uint8_t period = 4;               // SYNCs per knot: the joints' 0x60C2 sub 1
  uint32_t torque_lsb_uNm = 10000;  // the joints' 0x2104
};

class SupervisorCore {
 public:
  explicit SupervisorCore(std::vector<int> joints, uint16_t heartbeat_period_syncs = 100);

  // Every frame received (SYNC included, though at_sync() is what steps the supervisor).
  void receive(const dp::Frame& f);
  // The SYNC with this counter: the frames to send now (the heartbeat when due, then at most
  // one queued frame).
  std::vector<dp::Frame> at_sync(uint8_t counter);

  // Shutdown, Switch on, Enable operation in `mode` (1 PP, 8 CSP) to every joint.
  void enable(int8_t mode);
  // One coordinated PP move (quintic, duration_ms) of the given joints; the start counter is
  // chosen now: `lead_syncs` SYNCs after every queued frame is out. False: a joint not
  // supervised, a target the protocol cannot carry, or no SYNC seen yet.
  bool move(const std::vector<MoveTarget>& targets, uint16_t duration_ms, uint8_t lead_syncs = 10);
  // Quick stop (controlword 0x0002: ramp to rest, then Quick stop active, holding) and the
  // way back (Enable operation, transition 16). These and halt keep the mode each joint reports.
  void quick_stop();
  // Fault reset (Disable voltage, then bit 7 rising) of the joints that report Fault or Fault
  // reaction active, or no status yet; the others are left alone (a reset sequence would
  // disable a running joint). Returns how many joints it was sent to.
  std::size_t fault_reset();
  // Halt (controlword bit 8: ramp to rest along 0x6084 and hold) and its release, which names
  // one start SYNC counter for every joint (move_start()), `lead_syncs` after the queue: a
  // halted PP move goes on in the same cycle on every joint.
  void halt(bool on, uint8_t lead_syncs = 10);
  // A coordinated CSP stream: every joint is switched to CSP (mode 8) while it holds, then the
  // knots go out on the schedule of knot_send_counter (each knot complete before the SYNC at
  // which the segment toward it begins); knot 0 holds at the SYNC `stream_start()` on every
  // joint. Ahead of knot 0 a copy of it, one period earlier, opens the stream: a knot receiver
  // whose last alive counter equals this session's first takes the copy for a repeat and the
  // real knot 0 still arrives. False (nothing queued): no SYNC seen yet, a stream already
  // running, a knot count other than the joints', a period that does not divide 240, a stream
  // that does not begin and end at rest, or a value the protocol cannot carry.
  //
  // `fill`, when given, computes each knot's torque offsets online (model_feedforward.hpp): it
  // is called once per knot, with the row of every joint's knot, in the cycle the knot's first
  // frame goes out (2P SYNCs before its tag at the most); the plan's torque offsets are then
  // not used. An offset beyond what 0x2104 carries is sent saturated and counted.
  using KnotFill = std::function<void(std::vector<Knot>&)>;
  bool stream(const StreamPlan& plan, uint8_t lead_syncs = 10, KnotFill fill = nullptr);
  uint64_t torque_offsets_saturated() const { return torque_saturated_; }
  // An expedited SDO request to one joint's controller (read: kUploadRequest; write:
  // kDownloadRequest with its size, 0 not indicated, and data), queued as one more frame; the
  // joint answers in its next own slot, into its view (sdo_answers, last_sdo). False: the joint
  // is not supervised or the request cannot be encoded.
  bool sdo(int joint, const dp::sdo::Message& request);
  // The heartbeat consumer of the joints (CiA 301 0x1016, counted in SYNC periods: the time
  // base's clock): a joint whose controller's heartbeat was heard and has then been silent for
  // more than `periods` SYNC periods is lost (JointView::lost, first_lost()) until it is heard
  // again. 0: off. Default 300 (0.3 s at 1 kHz, three of the joints' default 100 ms periods).
  void set_joint_heartbeat_timeout(uint32_t periods) { joint_hb_timeout_ = periods; }
  const JointView* first_lost() const;
  bool streaming() const { return stream_.active; }
  uint8_t stream_start() const { return stream_start_; }  // SYNC counter of knot 0
  // SYNCs from the stream's knot 0 to its last knot.
  uint64_t stream_cycles() const;
  uint64_t stream_knots_sent() const { return knots_sent_; }
  // SYNC periods since the first SYNC (from the counters: a SYNC the caller missed counts).
  uint64_t cycle() const { return cycle_; }

  const std::vector<JointView>& joints() const { return views_; }
  const JointView* view(int joint) const;
  bool queue_empty() const { return queue_.empty(); }
  uint64_t syncs() const { return syncs_; }
  uint8_t last_sync() const { return sync_; }
  uint8_t move_start() const { return move_start_; }  // SYNC counter of the last move's start
  uint32_t frames_rejected() const { return rejected_; }
  // Every supervised joint reports Operation enabled / target reached (PP) after the move.
  bool all_in(dp::cia402::State s) const;
  bool all_reached_after(uint64_t sync) const;

 private:
  struct Node {
    int joint = 0;
    uint8_t id = 0;  // controller node id
    dp::E2ESender cmd_tx{}, sp_tx{};
    dp::E2ECheckerState status_rx{}, position_rx{};
    uint16_t controlword = 0;
    int8_t mode = 1;
    bool cmd_primed = false, sp_primed = false;  // the first frame of each PDO went out twice
    dp::E2ESender ka_tx{}, kb_tx{};               // the knot parts: equal counters per knot
  };
  struct ActiveStream {
    bool active = false;
    StreamPlan plan;          // knot 0 is the opening copy
    uint64_t first_tag = 0;   // cycle() at which plan.knots[0] holds
    KnotFill fill;            // online torque offsets (empty: the plan's)
    std::size_t filled = 0;   // knots filled so far (they go out in order)
  };
  void send_knots(uint8_t counter, std::vector<dp::Frame>& out);
  int8_t mode_of(std::size_t i) const;
  bool faulted(std::size_t i) const;  // the mode the joint reports (PP or CSP), else the last sent
  // Queues f; the first frame of a PDO also goes out once more with the next alive counter,
  // which the sender `tx` then moves past.
  void push(const dp::Frame& f, bool& primed, dp::E2ESender& tx);
  void queue_command(Node& n, uint16_t cw, int8_t mode, uint8_t start = 0);
  std::size_t index_of(int joint) const;  // nodes_.size() when not supervised

  std::vector<Node> nodes_;
  std::vector<JointView> views_;
  std::deque<dp::Frame> queue_;
  uint16_t hb_period_ = 100;
  uint32_t joint_hb_timeout_ = 300;
  uint64_t syncs_ = 0;
  uint8_t sync_ = 0;
  uint8_t setpoint_id_ = 0;
  uint8_t move_start_ = 0;
  uint32_t rejected_ = 0;
  uint64_t cycle_ = 0;
  ActiveStream stream_;
  uint8_t stream_start_ = 0;
  uint64_t knots_sent_ = 0;
  uint64_t torque_saturated_ = 0;
};

// "joint 1: Operation enabled, PP, target reached, q = 0.300138 rad, e = -0.000012 rad,
// statusword 0x1637", and the cause of the last EMCY while its error stands (emcy_cause); a
// lost joint adds ", lost: no heartbeat for N SYNC periods" (its status is the last it sent).
std::string describe(const JointView& v);
// ", EMCY 0x8611 following_error": the error code, the fault kind the joint controller puts in
// manufacturer byte 3 (its name in the firmware's fault table) and any detail in bytes 4..5
// (the drive's 0x603F for drive_fault). Empty for code 0x0000 (the error was reset).
std::string emcy_cause(const dp::emcy::Emergency& e);
const char* state_name(dp::cia402::State s);
// "Initialising" (a boot-up), "Stopped", "Operational", "Pre-operational" (CiA 301).
const char* nmt_state_name(dp::nmt::NodeState s);

}  // namespace dservo::supervisor
