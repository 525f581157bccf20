// One joint's servo application: the joint controller node (CANopen node 0x40 + j) that drives
// its own drive amplifier (node j) through start-up and closes the loop of the paper's scheme on
// it. Decentralized: it knows only its own joint, never any data of the others.
//
// No I/O: `step(inputs) -> outputs`. The caller (dservo-fw, or a test) hands in the frames that
// arrived for this cycle, in bus order, and sends the frames that come out, in order; the last
// one of a cycle is always the RPDO1 command when one is due (a lockstep SYNC producer takes it
// as "this joint is done with the cycle"). Time is the cycle number the caller passes: nothing
// here reads a clock, so a lockstep run is bit-identical every time.
//
// Rules of the loop path: no heap (every buffer is a member, sized at compile time), no
// exceptions, no locks; every received frame is checked (id, E2E, length, range) before it may
// touch state, and a frame that fails is counted and dropped, never acted on.
//
// States (see firmware/app/README.md for the full table):
//   node   boot -> pre-operational -> operational -> enabled   (+ stopped, fault)
//   phase  wait drive -> configure (SDO) -> start drive (NMT) -> enabling (CiA 402) -> running
// A fault latches (zero command, controlword "disable voltage", one EMCY) until NMT reset node
// or a fault-reset request.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/control/servo.hpp"
#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/sdo.hpp"
#include "dservo/trajectory/trajectory.hpp"

namespace dservo::joint {

namespace proto = dservo::protocol;

enum class TrajectoryKind : uint8_t { kQuintic, kTrapezoid };

// Joint-side trajectory (rad, rad/s); the loops run on theta = k_r q.
struct TrajectorySpec {
  TrajectoryKind kind = TrajectoryKind::kQuintic;
  double q0_rad = 0;
  double q1_rad = 0;
  double t0_s = 0;  // start of the move on the trajectory's time base (below)
  double duration_s = 1;
  double cruise_rad_s = 0;  // trapezoid only: |v| in (|dq|/T, 2|dq|/T]
  // false: time counts from the cycle the drive reached Operation enabled (a joint on its own);
  // true: time is the shared cycle number (lockstep: SYNC periods since the first SYNC), so
  // the joints of an arm move together and a planned coupling-torque table lines up with the
  // other joints' motion.
  bool bus_time = false;
};

struct Limits {
  double q_min_rad = -3.2;     // measured joint position below -> fault
  double q_max_rad = 3.2;      // measured joint position above -> fault
  double qdot_max_rad_s = 10;  // measured |joint velocity| above -> fault
};

struct JointConfig {
  uint8_t joint = 1;  // 1..6
  uint8_t controller_node_id = proto::controller_node_id(1);
  uint8_t drive_node_id = proto::drive_node_id(1);
  control::Design design{};       // gains (design_gains or given directly)
  control::ServoOptions servo{};  // period_s, v_max_V, feedforward, svf, velocity, d gain
  double k_r = 1;                 // gear ratio: theta = k_r q (|k_r| >= 1e-3; < 0 reverses)
  uint32_t encoder_cpr = 4096;    // motor encoder counts per motor revolution
  TrajectorySpec trajectory{};
  Limits limits{};
  double hold_voltage_V = 0;  // integrator preset at the bumpless start
  uint32_t voltage_lsb_uV = proto::kVoltageLsbDefault_uV;  // written to the drive's 0x2012
  uint8_t feedback_max_delta = 2;             // E2E: largest accepted counter step (1..14)
  uint32_t feedback_missing_cycles = 5;       // consecutive cycles without valid feedback
  uint32_t drive_boot_timeout_cycles = 3000;  // waiting for the drive's boot-up/heartbeat
  uint32_t sdo_timeout_cycles = 100;          // per SDO transfer
  uint32_t start_timeout_cycles = 500;        // NMT start -> first valid feedback
  uint32_t enable_timeout_cycles = 1000;      // CiA 402 sequence -> Operation enabled
  uint16_t heartbeat_period_ms = 100;         // this node's heartbeat (0 = off)
  uint16_t drive_heartbeat_period_ms = 100;   // written to the drive's 0x1017
  uint16_t drive_consumer_time_ms = 0;        // written to the drive's 0x1016 sub 1 (0 = off)
  uint32_t drive_heartbeat_timeout_ms = 0;    // this node watches the drive's heartbeat (0 = off)
  bool autostart = true;  // enter Operational by itself after boot (CiA 302 self-starting node)
  // Disturbance feedforward (the paper's last remark): motor-side torque per control cycle,
  // indexed by the trajectory time; after the last entry the last value holds. Owned by the
  // caller, must outlive the joint. nullptr/0: none.
  const double* disturbance_Nm = nullptr;
  std::size_t disturbance_count = 0;
};

enum class ConfigStatus : uint8_t {
  kOk,
  kBadNodeId,
  kBadServo,  // make_servo_config refused (field says which)
  kBadTrajectory,
  kBadLimit,
  kBadEncoder,
  kBadVoltageLsb,
  kBadTimeout,
  kBadValue,
};
struct ConfigCheck {
  ConfigStatus status = ConfigStatus::kOk;
  const char* field = "";
  constexpr bool ok() const { return status == ConfigStatus::kOk; }
};

// The node as an operator sees it.
enum class NodeView : uint8_t { kBoot, kPreOperational, kOperational, kEnabled, kStopped, kFault };
const char* to_string(NodeView v);

enum class Phase : uint8_t {
  kIdle,        // NMT state is not Operational: no start-up, no PDOs
  kWaitDrive,   // waiting for the drive's boot-up or heartbeat
  kConfigure,   // expedited SDO writes to the drive
  kStartDrive,  // NMT Start sent, waiting for valid feedback
  kEnabling,    // CiA 402: shutdown -> switch on -> enable operation
  kRunning,     // the loop is closed
  kFault,       // latched
  kShutdown,    // the application is stopping: drive disabled
};
const char* to_string(Phase p);

enum class FaultKind : uint8_t {
  kNone = 0,
  kFeedbackMissing,   // no feedback frame for N cycles           EMCY 0x8250 (RPDO timeout)
  kFeedbackInvalid,   // feedback failed E2E for N cycles          EMCY 0x8200 (protocol error)
  kDriveHeartbeat,    // drive boot-up / heartbeat timed out       EMCY 0x8130
  kDriveFault,        // the drive reports Fault (reaction)        EMCY 0xFF00 (+ drive's 0x603F)
  kDriveLeftEnabled,  // drive left Operation enabled by itself    EMCY 0xFF00
  kDriveReset,        // the drive sent a boot-up while in use     EMCY 0x8130
  kPositionLimit,     // measured q outside [min, max]             EMCY 0x8612 (reference limit)
  kVelocityLimit,     // measured |q'| above the limit             EMCY 0x8400 (velocity controller)
  kSdoAbort,          // the drive refused a configuration write   EMCY 0xFF00 (+ index)
  kSdoTimeout,        // no SDO answer                             EMCY 0x8130
  kStartTimeout,      // no feedback after NMT Start               EMCY 0x8250
  kEnableTimeout,     // CiA 402 sequence did not finish           EMCY 0xFF00
  kControlInvalid,    // the control core rejected its input       EMCY 0x6100 (internal software)
};
inline constexpr std::size_t kFaultKinds = 14;
const char* to_string(FaultKind k);
uint16_t emcy_code(FaultKind k);
// CiA 402 has no 0x8400 constant in firmware/protocol: "velocity speed controller" class.
inline constexpr uint16_t kEmcyVelocityController = 0x8400u;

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
};

struct Counters {
  proto::E2ECounters feedback{};      // TPDO1 outcomes (cumulative over resets)
  proto::E2ECounters drive_status{};  // TPDO2 outcomes
  uint32_t frames_rejected = 0;       // TPDO1/TPDO2 frames that failed a check (not no-data)
  uint32_t bad_feedback_cycles = 0;   // cycles without valid feedback while it was expected
  uint32_t deadline_misses = 0;       // reported by the application
  uint32_t faults = 0;
  std::array<uint32_t, kFaultKinds> faults_by_kind{};
  uint32_t nmt_commands = 0;  // NMT commands addressed to this node
  uint32_t boot_ups = 0;      // boot-up messages sent
  uint32_t drive_emcy = 0;    // EMCY frames of the drive
  uint32_t sdo_aborts = 0;
  uint32_t commands_sent = 0;  // RPDO1 frames
  uint32_t running_cycles = 0;
};

struct StepInputs {
  uint32_t cycle = 0;  // this cycle's number on the shared time base (wrap-safe differences)
  const proto::Frame* frames = nullptr;  // frames received for this cycle, in bus order
  std::size_t frame_count = 0;
  bool fault_reset = false;      // operator request: clears a latched fault
  bool shutdown = false;         // the application stops: disable the drive, zero command
  uint32_t deadline_misses = 0;  // deadlines missed since the previous step
};

inline constexpr std::size_t kMaxOutFrames = 8;
struct StepOutputs {
  std::array<proto::Frame, kMaxOutFrames> frames{};
  std::size_t count = 0;
  Telemetry telemetry{};
};

// Checks a configuration without building anything (the app's validator reports file/line;
// this is the library's own contract, also applied by Joint::init).
ConfigCheck check_config(const JointConfig& c);

// One SDO write of the start-up configuration.
struct SdoWrite {
  uint16_t index;
  uint8_t subindex;
  uint8_t size;
  uint32_t value;
};
inline constexpr std::size_t kSdoWrites = 5;
// The writes, in order: 0x6060 = -1, 0x2012 resolution, 0x2011 limit (in that resolution,
// rounded up so the drive never clips below the controller's own limit), 0x1017, 0x1016 sub 1.
std::array<SdoWrite, kSdoWrites> startup_writes(const JointConfig& c);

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
  Counters counters() const;
  const JointConfig& config() const { return cfg_; }

 private:
  void begin_startup(uint32_t cycle);
  void enter_fault(FaultKind k, uint16_t detail, StepOutputs& out);
  void handle_frame(const proto::Frame& f, StepOutputs& out, uint32_t cycle);
  void handle_nmt(proto::nmt::Command c, StepOutputs& out, uint32_t cycle);
  void quiesce_drive(StepOutputs& out);
  void reset_checkers();
  void emit(StepOutputs& out, const proto::Frame& f);
  void emit_emcy(StepOutputs& out, uint16_t code, FaultKind k, uint16_t detail);
  void run_control(uint32_t cycle, StepOutputs& out);
  bool check_limits(StepOutputs& out);
  uint32_t since(uint32_t cycle) const { return cycle - phase_cycle_; }
  uint32_t now_us(uint32_t cycle) const {
    return static_cast<uint32_t>(static_cast<uint64_t>(cycle) * period_us_);
  }

  bool ok_ = false;
  JointConfig cfg_{};
  control::ServoConfig<S> servo_cfg_{};
  control::ServoState<S> servo_{};
  trajectory::Quintic<R> quintic_{};
  trajectory::Trapezoid<R> trapezoid_{};
  std::array<SdoWrite, kSdoWrites> writes_{};
  uint32_t period_us_ = 1000;
  double rad_per_count_ = 0;

  proto::nmt::NodeMachine nmt_{};
  Phase phase_ = Phase::kIdle;
  uint32_t phase_cycle_ = 0;
  FaultKind fault_ = FaultKind::kNone;
  bool drive_seen_ = false;
  bool drive_started_ = false;  // NMT Start sent (and not revoked)
  std::size_t sdo_step_ = 0;
  bool sdo_pending_ = false;
  uint32_t sdo_sent_cycle_ = 0;
  bool sdo_done_ = false;  // set by a matching response in this cycle
  bool sdo_abort_ = false;
  uint32_t sdo_abort_code_ = 0;

  proto::E2ESender cmd_tx_{};
  proto::E2ECheckerConfig fb_cfg_{};
  proto::E2ECheckerState fb_st_{};
  proto::E2ECheckerConfig st_cfg_{};
  proto::E2ECheckerState st_st_{};
  proto::E2ECounters fb_acc_{};  // counters of checker states replaced by resets
  proto::E2ECounters st_acc_{};
  proto::nmt::HeartbeatProducerState hb_{};
  proto::nmt::HeartbeatConsumerState drive_hb_{};

  proto::Feedback fb_{};
  bool have_fb_ = false;  // fb_ holds a valid frame (since the last start-up)
  bool fresh_ = false;    // ... received in this cycle
  proto::DriveStatus status_{};
  bool have_status_ = false;
  uint32_t consecutive_bad_ = 0;
  proto::E2EStatus last_bad_ = proto::E2EStatus::kNoNewData;

  uint16_t controlword_ = 0;
  int16_t setpoint_raw_ = 0;
  double v_c_V_ = 0;
  bool saturated_ = false;
  uint32_t run_start_cycle_ = 0;
  double q_d_rad_ = 0;
  double e_rad_ = 0;
  bool ran_ = false;
  Counters counters_{};
};

extern template class Joint<control::FloatScalars<double>>;
extern template class Joint<control::FloatScalars<float>>;
extern template class Joint<control::FixedScalars>;

}  // namespace dservo::joint
