// One joint's servo application: the joint controller node (CANopen node 0x40 + j) that drives
// its own drive amplifier (node j) through start-up and closes the loop of the paper's scheme on
// it. Decentralized: it knows only its own joint, never any data of the others.
//
// No I/O: `step(inputs) -> outputs`. The caller (dservo-fw, or a test) hands in the frames that
// arrived for this cycle, in bus order, and sends the frames that come out, in order; the last
// one of a cycle is always the RPDO1 command when one is due (what ends a joint's cycle at the
// SYNC producer: rule 3 of firmware/buslink/include/dservo/buslink/lockstep.hpp). Time is the
// cycle number the caller passes: nothing here reads a clock, so a lockstep run is
// bit-identical every time.
//
// Rules of the loop path: no heap (every buffer is a member, sized at compile time), no
// exceptions, no locks; every received frame is checked (id, E2E, length, range) before it may
// touch state, and a frame that fails is counted and dropped, never acted on.
//
// One cycle reads ingest -> supervise -> sequence -> control -> emit, each a piece of its own:
//   config.hpp             the configuration, its check, the start-up writes to the drive
//   states.hpp             node view, phases, faults, their EMCY codes and reactions
//   supervisor.hpp         feedback E2E, watchdog, limits, the drive's state and heartbeat
//   motion_supervisor.hpp  following error, saturation, feedback jump and frozen feedback
//   bringup.hpp            wait drive -> configure (SDO) -> start (NMT) -> enable (CiA 402)
//   motion_source.hpp      what the loop follows: the trajectory, a stop ramp, a hold, a
//                          commanded move, a stream segment with its torque offset
//   control_step.hpp       the source, the scheme's servo_apply, quantisation to the bus
//   command_port.hpp       the supervisor's CiA 402 device on the system bus (PP, CSP, halt,
//                          quick stop, link stops), reduced per SYNC to an intent for the loop
//                          (a commanded joint, JointConfig::commanded: step() runs it between
//                          sequence and control)
//   safe_stop.hpp          the end of a controlled stop (rest, timeout) and the stop records
//
// States (see firmware/app/README.md for the full table):
//   node   boot -> pre-operational -> operational -> enabled   (+ stopped, fault)
//   phase  wait drive -> configure (SDO) -> start drive (NMT) -> enabling (CiA 402) -> running
//          -> stopping (SS1) -> fault
// A fault latches (one EMCY) and takes the reaction configured for its kind: SS1, a controlled
// stop along the stop ramp from the measured state with the loop closed, then brake and torque
// off (controlword disable operation); or STO, torque off at once (disable voltage). During an
// SS1 a following error or saturation against the ramp, a fault without valid feedback, or the
// stop timeout escalates to STO. NMT stop, pre-operational and reset addressed to this node
// while the loop is closed first stop it the same way, then take effect. The fault stays
// latched until NMT reset node or a fault-reset request; every start-up after the first (a
// fault reset, an NMT reset or start) closes the loop holding the measured position, never
// rejoining the trajectory.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/control/servo.hpp"
#include "dservo/joint/bringup.hpp"
#include "dservo/joint/command.hpp"
#include "dservo/joint/command_port.hpp"
#include "dservo/joint/config.hpp"
#include "dservo/joint/control_step.hpp"
#include "dservo/joint/encoder.hpp"
#include "dservo/joint/motion_supervisor.hpp"
#include "dservo/joint/safe_stop.hpp"
#include "dservo/joint/states.hpp"
#include "dservo/joint/supervisor.hpp"
#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dservo::joint {

// Per-cycle record the application may write out (units in the names, joint side).
struct Telemetry {
  uint32_t cycle = 0;
  double t_s = 0;      // trajectory time (0 before the loop closes)
  double q_d_rad = 0;  // desired joint position
  double q_rad = 0;    // measured joint position (last valid feedback)
  double e_rad = 0;    // q_d - q while running, else 0
  double v_c_V = 0;    // commanded voltage, as quantised on the bus
  NodeView node = NodeView::kBoot;
  Phase phase = Phase::kIdle;
  proto::cia402::State drive_state = proto::cia402::State::kNotReadyToSwitchOn;
  uint16_t controlword = 0;
  bool feedback_fresh = false;  // a valid feedback frame arrived in this cycle
  bool running = false;         // the loop was closed in this cycle
  bool saturated = false;
  FaultKind fault = FaultKind::kNone;
  ReactionState reaction = ReactionState::kNone;
};

struct Counters {
  proto::E2ECounters feedback{};      // TPDO1 outcomes (cumulative over resets)
  proto::E2ECounters drive_status{};  // TPDO2 outcomes
  uint32_t frames_rejected = 0;       // TPDO1/TPDO2 frames that failed a check (not no-data)
  uint32_t bad_feedback_cycles = 0;   // cycles without valid feedback while it was expected
  uint32_t deadline_misses = 0;       // reported by the application
  uint32_t faults = 0;
  std::array<uint32_t, kFaultKinds> faults_by_kind{};
  std::array<uint32_t, kFaultKinds> fault_first_cycle{};  // valid where faults_by_kind > 0
  uint32_t nmt_commands = 0;  // NMT commands addressed to this node
  uint32_t boot_ups = 0;      // boot-up messages sent
  uint32_t drive_emcy = 0;    // EMCY frames of the drive
  uint32_t sdo_aborts = 0;
  uint32_t commands_sent = 0;  // RPDO1 frames
  uint32_t running_cycles = 0;
  uint32_t ss1_stops = 0;       // controlled stops begun (faults and NMT requests)
  uint32_t sto_stops = 0;       // torque off at once (an STO reaction)
  uint32_t stops_at_rest = 0;   // controlled stops that reached rest
  uint32_t escalations = 0;     // controlled stops that ended in STO (escalation or timeout)
  uint32_t nmt_stops = 0;       // NMT commands that arrived with the loop closed: stopped first
  uint32_t nmt_resets = 0;      // NMT reset node / reset communication applied
  uint32_t holds = 0;           // loop closures that hold the measured position
  uint32_t fault_resets = 0;    // latched faults cleared by a fault-reset request
  uint32_t commands_refused = 0;  // commanded moves/segments/stops the control step refused
};

struct StepInputs {
  uint32_t cycle = 0;  // this cycle's number on the shared time base (wrap-safe differences)
  const proto::Frame* frames = nullptr;  // frames received for this cycle, in bus order
  std::size_t frame_count = 0;
  bool fault_reset = false;      // operator request: clears a latched fault
  bool shutdown = false;         // the application stops: disable the drive, zero command
  uint32_t deadline_misses = 0;  // deadlines missed since the previous step
  bool sync_lost = false;        // the runner saw no SYNC for sync_lost_periods: fault (STO)
  bool bus_lost = false;         // the runner's bus went away: fault (STO)
  // The counter of this cycle's SYNC (1..0x1019): the drive's TPDO1 is accepted only with the
  // alive counter it binds (a_k = s_k mod 15), and the RPDO1 carries it. 0: the SYNC had no
  // counter (or none came yet): nothing can be bound, no TPDO1 is accepted and no RPDO1 sent.
  uint8_t sync_counter = 0;
};

inline constexpr std::size_t kMaxOutFrames = 8;
struct StepOutputs {
  std::array<proto::Frame, kMaxOutFrames> frames{};
  std::size_t count = 0;
  // A commanded joint's status for its supervisor (system bus; on a one-bus system the
  // application sends them on that bus before `frames`).
  std::array<proto::Frame, kMaxPortFrames> system_frames{};
  std::size_t system_count = 0;
  Telemetry telemetry{};
};

template <class S>
class Joint {
 public:
  using R = typename S::real;  // trajectory precision (double on Linux boards, float on MCUs)

  // Validates and builds; on failure the joint stays inert (step() emits nothing).
  ConfigCheck init(const JointConfig& c);
  // Power-on: boot-up message (and Operational with autostart). Call once before step().
  void start(StepOutputs& out);
  // One cycle. Returns the outputs by reference into `out` (cleared first).
  void step(const StepInputs& in, StepOutputs& out);

  // Whether a feedback frame is due in the current cycle (lockstep: wait for it after SYNC).
  bool expects_feedback() const;
  Phase phase() const { return phase_; }
  NodeView node_view() const;
  proto::nmt::NodeState nmt_state() const { return nmt_.state; }
  FaultKind fault() const { return fault_; }
  ReactionState reaction() const;
  Counters counters() const;
  const JointConfig& config() const { return cfg_; }
  // Every stop so far (the first kStopLogSize), and how close the supervision came to firing.
  const SafeStop& stops() const { return stop_; }
  const SupervisionPeaks& supervision_peaks() const { return motion_.peaks(); }
  uint32_t feedback_window_peak() const { return supervisor_.window_bad_peak(); }
  // The supervisor's side of a commanded joint (state, mode, statusword, counters).
  const CommandPort& command_port() const { return port_; }

 private:
  // The five parts of a cycle (step()).
  void begin_cycle(const StepInputs& in);
  void ingest(const StepInputs& in, StepOutputs& out);
  void supervise(uint32_t cycle, StepOutputs& out);
  void sequence(uint32_t cycle, StepOutputs& out);
  void command(uint32_t cycle, StepOutputs& out);
  void apply_intent(const CommandIntent& in, uint32_t cycle, StepOutputs& out);
  void reset_fault(uint32_t cycle, StepOutputs& out);
  void close_loop(uint32_t cycle, StepOutputs& out);
  void emit_cycle(uint32_t cycle, StepOutputs& out);
  Telemetry telemetry(uint32_t cycle) const;

  void begin_startup(uint32_t cycle, bool hold);
  // A finding of a supervisor: latches a fault and takes its reaction, or, during a controlled
  // stop, escalates it when the finding says the ramp cannot be followed.
  void enter_fault(FaultKind k, uint16_t detail, StepOutputs& out);
  void latch(const Verdict& v, StepOutputs& out) {
    if (!v.ok()) enter_fault(v.fault, v.detail, out);
  }
  void record_fault(FaultKind k, uint16_t detail, StepOutputs& out);
  bool begin_ss1(FaultKind cause, uint8_t nmt_command);
  void torque_off_now(FaultKind cause, uint8_t nmt_command);
  void escalate(FaultKind by);
  void end_stop(StopOutcome o);
  bool loop_closed() const {
    return phase_ == Phase::kRunning || (phase_ == Phase::kStopping && stop_.active());
  }
  void supervise_motion(uint32_t cycle, StepOutputs& out);
  void handle_frame(const proto::Frame& f, StepOutputs& out, uint32_t cycle);
  void handle_nmt(proto::nmt::Command c, StepOutputs& out, uint32_t cycle);
  void apply_nmt(proto::nmt::Command c, StepOutputs& out, uint32_t cycle);
  void quiesce_drive(StepOutputs& out);
  void emit(StepOutputs& out, const proto::Frame& f);
  // A frame of the controller's own NMT and EMCY services (boot-up, heartbeat, EMCY): on the
  // drive bus, and for a commanded joint with a system bus apart also there in its own slot.
  void announce(StepOutputs& out, const proto::Frame& f);
  void emit_emcy(StepOutputs& out, uint16_t code, FaultKind k, uint16_t detail);
  uint32_t now_us(uint32_t cycle) const {
    return static_cast<uint32_t>(static_cast<uint64_t>(cycle) * period_us_);
  }

  bool ok_ = false;
  JointConfig cfg_{};
  Encoder encoder_{};
  uint32_t period_us_ = 1000;

  proto::nmt::NodeMachine nmt_{};
  proto::nmt::HeartbeatProducerState hb_{};
  Phase phase_ = Phase::kIdle;
  FaultKind fault_ = FaultKind::kNone;

  FeedbackSupervisor supervisor_{};
  MotionSupervisor motion_{};
  DriveBringup bringup_{};
  ControlStep<S> control_{};
  SafeStop stop_{};
  CommandPort port_{};
  bool commanded_stop_ = false;  // a commanded stop ramp runs: hold at its end
  DriveCommand cmd_{};
  uint8_t sync_counter_ = 0;  // StepInputs::sync_counter of the cycle being stepped
  uint8_t answered_sync_ = 0;  // the SYNC counter the last RPDO1 was bound to (0: none yet)
  Counters counters_{};  // those of the joint itself (the pieces keep their own)
  uint32_t cycle_ = 0;   // the cycle being stepped
  bool hold_on_enable_ = false;  // the next loop closure holds (every start-up but the first)
  bool nmt_pending_ = false;     // an NMT command waits for the controlled stop to end
  proto::nmt::Command nmt_pending_command_ = proto::nmt::Command::kStart;
};

extern template class Joint<control::FloatScalars<double>>;
extern template class Joint<control::FloatScalars<float>>;
extern template class Joint<control::FixedScalars>;

}  // namespace dservo::joint
