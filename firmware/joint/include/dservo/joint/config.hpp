// One joint's configuration, its check, and the start-up writes it makes to its drive.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/control/servo.hpp"
#include "dservo/joint/command_port.hpp"
#include "dservo/joint/states.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/frame.hpp"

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

// Supervision of the closed loop (motion_supervisor.hpp) and of the SYNC (the runners). The
// defaults are what firmware/app/README.md states and derives from the shipped scenarios.
struct SupervisionConfig {
  // Following error (CiA 402 0x6065 window, 0x6066 time): |q_d - q| above the window in
  // ceil(time / period) consecutive cycles of valid feedback faults. Joint side.
  double following_error_window_rad = 0.25;
  double following_error_time_s = 0.02;
  // Saturation: the command at its voltage limit, or the drive's warning/internal-limit flag
  // (TPDO1 byte 1 bit 7), in ceil(time / period) consecutive cycles of valid feedback faults.
  double saturation_time_s = 0.1;
  // Implausible step: between two valid feedbacks n cycles apart the joint can move at most
  // qdot_max n period; a step above factor * that + 2 encoder counts faults.
  double position_step_factor = 2;
  // Frozen: the position count unchanged in `frozen_cycles` consecutive valid feedbacks while,
  // since it last changed, the reference moved by more than `frozen_reference_counts` or the
  // drive's velocity integrates to more than `frozen_velocity_counts` (encoder counts).
  uint32_t frozen_cycles = 50;
  uint32_t frozen_reference_counts = 100;
  uint32_t frozen_velocity_counts = 10;
  // SYNC lost: no new SYNC for this many periods of the wall clock (the runners watch it).
  uint32_t sync_lost_periods = 2000;
  // Feedback quality: more than `feedback_window_bad_max` cycles without valid feedback among
  // the last `feedback_window_cycles` faults (intermittent loss that never lasts
  // feedback_missing_cycles in a row).
  uint32_t feedback_window_cycles = 200;
  uint32_t feedback_window_bad_max = 15;
};
// The largest feedback window (the supervisor's bit ring, no heap).
inline constexpr uint32_t kMaxFeedbackWindowCycles = 1024;

// The controlled stop (SS1) and its end (safe_stop.hpp). Joint side.
struct StopConfig {
  double deceleration_rad_s2 = 5;  // like CiA 402 0x6085 quick stop deceleration
  double jerk_rad_s3 = 50;         // the ramp's jerk bound (d/j = 0.1 s to full deceleration)
  double timeout_s = 2;            // SS1 not at rest by then: STO
  double rest_velocity_rad_s = 0.01;  // at rest: the ramp has ended and |q'| at most this ...
  uint32_t rest_cycles = 10;          // ... in this many consecutive cycles of valid feedback
};

// The reaction of every fault kind (index: FaultKind); ss1 only where ss1_allowed().
using ReactionTable = std::array<FaultReaction, kFaultKinds>;
inline ReactionTable default_reactions() {
  ReactionTable t{};
  for (std::size_t i = 0; i < t.size(); ++i) t[i] = default_reaction(static_cast<FaultKind>(i));
  return t;
}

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
  // Commanded by a supervisor on the system bus (command_port.hpp): the drive is enabled only
  // while the supervisor keeps the controller in Operation enabled (or Quick stop active); the
  // loop then holds where the joint is and follows PP moves and CSP streams, and `trajectory`
  // is not followed. false: the firmware-alone example, following `trajectory` from power-on.
  bool commanded = false;
  CommandPortConfig command{};  // node_id and period_us are the joint's own
  SupervisionConfig supervision{};
  StopConfig stop{};
  ReactionTable reactions = default_reactions();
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
  kBadSupervision,
  kBadReaction,  // ss1 for a kind without valid feedback
};
struct ConfigCheck {
  ConfigStatus status = ConfigStatus::kOk;
  const char* field = "";
  constexpr bool ok() const { return status == ConfigStatus::kOk; }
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

}  // namespace dservo::joint
