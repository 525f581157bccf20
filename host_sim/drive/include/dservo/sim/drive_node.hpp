// One emulated CiA 402 drive amplifier on the CAN bus: the drive of joint j (node j) as the
// joint controller (node 0x40 + j) sees it, speaking exactly firmware/protocol.
//
// What it does (README "dservo-sim run"):
//  - NMT slave: boot-up on boot(), Start / Stop / Pre-operational / Reset node / Reset
//    communication; PDOs (RPDO1 in, TPDO1/TPDO2 out) only in Operational; SDO and EMCY in
//    Pre-operational and Operational.
//  - SDO server (`sdo::serve`) on its own object dictionary; the drive reads its parameters
//    from there every cycle (mode 0x6060, voltage limit 0x2011, voltage resolution 0x2012,
//    heartbeat times 0x1016/0x1017, quick stop option 0x605A, torque data 0x6072/0x6076) and
//    writes its live values there (statusword, position, velocity, current, error code).
//  - Heartbeat producer (0x1017) and consumer of its controller (0x1016 sub 1): a lost
//    controller heartbeat faults the drive and sends EMCY 0x8130.
//  - CiA 402 state machine (`cia402::drive_step`) from the controlword of the last accepted
//    RPDO1. The cyclic frames are bound to their SYNC cycle (protocol/e2e.hpp, "The cycle
//    binding"): TPDO1 of cycle k carries a_k = s_k mod 15, and an RPDO1 is taken in cycle k
//    only with a_k, once (e2e_check_bound; a repeated or late one is counted and never acted
//    on); its setpoint is used only if `setpoint_matches_mode(kind, 0x6060)` holds as well.
//    Only an RPDO1 that passed the binding ends its controller's cycle (buslink rule 3), also
//    outside NMT Operational, where its content is ignored. A rejected frame is counted by
//    reason and never acted on; an E2E failure is reported by EMCY 0x8200 (E2E status in
//    byte 3), at most one per cycle.
//  - Output voltage v_c: non-zero only in Operation enabled, clamped to |0x2011| (which sets
//    the internal-limit bit 11 of the statusword and bit 7 of TPDO1 byte 1).
//  - TPDO1 each SYNC (position in encoder counts from the plant, velocity scaled to 1/64
//    count/ms, condensed state); TPDO2 whenever statusword / mode display / error code change
//    and once after NMT Start.
//
// Time base: the cycle number. Every time the drive needs (heartbeat producer and consumer) is
// now_us = cycle * period_us, so a lockstep run does not depend on the wall clock.
//
// Cycle contract (the bus process calls, per cycle k):
//   on_sync(k, s_k, sensors)  at the SYNC of cycle k (counter s_k): EMCY (heartbeat lost),
//                         heartbeat, TPDO2 (if changed), then TPDO1 (sensors at t_k, bound to
//                         s_k) as the burst's last frame; the RPDO1 binding opens cycle k
//   on_frame(f, k)        for every frame addressed to the drive, in bus order
//   end_cycle(k)          when the cycle's commands are in: steps the CiA 402 machine with the
//                         controlword of this cycle's command and returns the v_c to hold over
//                         [t_k, t_k+1]
// After each call the frames to send are in outputs() (in order); the caller sends them and
// calls clear_outputs(). Nothing here does I/O, allocates, or throws.
//
// Brake and power stage (README "Brakes and the power stage"): the drive commands its joint's
// holding brake engaged whenever it is not in Operation enabled with NMT Operational (fault,
// disabled, quick stop, lost commands, lost heartbeat, NMT not Operational, shut down), and
// released on entering Operation enabled; it then keeps the motor at 0 V for
// `brake_release_cycles` cycles (the brake's release delay in whole periods) before it applies
// the setpoint, so the motor never drives against a closed brake; meanwhile its statusword
// says Switched on, and Operation enabled from the cycle before the first one whose setpoint
// applies (a controller starts its loop when it sees Operation enabled). Out of Operation enabled
// the power stage is open (no current), or, with `dynamic_braking`, shorts the armature (0 V).
// A controlled disable (CiA 402 transition 5, "disable operation": how a controlled stop ends
// at rest) keeps the power stage on with the last voltage of Operation enabled for
// `brake_engage_cycles` cycles (the brake's engage delay in whole periods) and opens it only
// once the brake holds, so a gravity-loaded joint does not coast while the brake closes. Every
// other way out (fault, disable voltage, quick stop, NMT, a reset) opens it at once (STO), as
// does any of these arriving during that wait.
//
// Stale commands: a cycle in which no deliverable RPDO1 arrived keeps the last accepted
// setpoint for at most `hold_stale_cycles` cycles (a real drive's RPDO buffer), then applies
// 0 V; after `rpdo_timeout_cycles` consecutive stale cycles in Operation enabled the drive
// faults with EMCY 0x8250 (RPDO timeout).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/object_dictionary.hpp"

namespace dservo::sim {

/// The motor data the drive needs for scaling and for its torque mode (from the model file).
struct DriveMotorData {
  std::int64_t encoder_cpr = 4096;  ///< counts per motor revolution (0x608F sub 1)
  double R_a_ohm = 1.0;             ///< armature resistance (torque mode: v = R_a i + k_v ω)
  double k_t_Nm_A = 1.0;            ///< torque constant
  double k_v_V_s_rad = 1.0;         ///< back-EMF constant
  double G_v = 1.0;                 ///< amplifier gain v_a = G_v v_c
};

struct DriveNodeConfig {
  std::uint8_t joint = 1;          ///< 1..6: node id j, controller 0x40 + j
  std::uint32_t period_us = 1000;  ///< cycle period (time base of heartbeats), > 0
  DriveMotorData motor{};
  std::uint32_t hold_stale_cycles = 1;     ///< stale cycles the last setpoint is held, then 0 V
  std::uint32_t rpdo_timeout_cycles = 20;  ///< stale cycles in Operation enabled -> fault 0x8250
  /// Cycles of 0 V after entering Operation enabled while the brake opens: the release delay
  /// rounded up to whole periods (brake_release_cycles()).
  std::uint32_t brake_release_cycles = 0;
  /// Cycles the power stage keeps the last voltage after "disable operation" while the brake
  /// engages: the engage delay rounded up to whole periods (brake_release_cycles() rounds).
  std::uint32_t brake_engage_cycles = 0;
  /// Disabled: short the armature (0 V, the back-EMF brakes) instead of opening it.
  bool dynamic_braking = false;
};

/// The release delay in whole periods, rounded up (a delay of 30 ms at 1 ms: 30 cycles).
std::uint32_t brake_release_cycles(double release_delay_s, double period_s);

/// What the drive's amplifier does over the next period.
enum class PowerStage {
  kOpen = 0,     ///< disabled: no armature current
  kOn = 1,       ///< Operation enabled: drives v_c
  kShorted = 2,  ///< disabled with dynamic braking: 0 V across the armature
};

/// What the plant's sensors give the drive at the SYNC instant t_k.
struct DriveSensors {
  std::int64_t encoder_counts = 0;    ///< motor side, multi-turn (saturated to int32 on the bus)
  double motor_velocity_rad_s = 0.0;  ///< as configured in the model (tacho or encoder)
  double current_A = 0.0;
};

/// Frames rejected by the drive, by reason; saturating counters.
struct DriveRejects {
  std::uint32_t e2e_repeated = 0;        ///< a second RPDO1 of the cycle (duplicate / replay)
  std::uint32_t e2e_late = 0;            ///< the counter of one of the 7 cycles before
  std::uint32_t e2e_wrong_sequence = 0;  ///< any other counter (ahead of the cycle, 15)
  std::uint32_t e2e_wrong_crc = 0;       ///< corruption or a frame for another Data ID
  std::uint32_t e2e_wrong_length = 0;    ///< DLC != 6
  std::uint32_t invalid_field = 0;       ///< setpoint kind 2..15 or setpoint 0x8000
  std::uint32_t mode_mismatch = 0;       ///< setpoint kind does not match 0x6060
  std::uint32_t not_operational = 0;     ///< RPDO1 while NMT is not Operational (ignored)
  std::uint32_t bad_service = 0;         ///< NMT/SDO/heartbeat frames that do not decode
  std::uint32_t total() const;           ///< all but not_operational
};

struct DriveCounters {
  DriveRejects rejected{};
  std::uint32_t commands_accepted = 0;
  std::uint32_t stale_cycles = 0;  ///< cycles without a deliverable RPDO1 (while Operational)
  std::uint32_t faults = 0;        ///< transitions into Fault reaction active
  std::uint32_t emcy_sent = 0;
  std::uint32_t sdo_requests = 0;
  /// SDO writes refused with 0x08000022: an object writable at standstill only (a scaling, a
  /// limit, a period, a heartbeat) while the power stage is on.
  std::uint32_t sdo_refused_in_motion = 0;
  std::uint32_t nmt_commands = 0;
  std::uint32_t heartbeat_timeouts = 0;
  std::uint32_t voltage_clamped_cycles = 0;
};

class DriveNode {
 public:
  static constexpr std::size_t kMaxOutputs = 8;

  /// Precondition: 1 <= config.joint <= 6 and config.period_us > 0 (checked by the caller; an
  /// invalid joint makes every encoder fail and the drive silent).
  explicit DriveNode(const DriveNodeConfig& config);

  /// Power-on: object dictionary to defaults, NMT Pre-operational, boot-up message queued.
  void boot();

  /// SYNC of cycle `cycle`: heartbeat consumer (EMCY 0x8130) and producer, TPDO2 if the status
  /// changed, TPDO1 with the sensors last (TPDO1/TPDO2 in Operational only).
  /// `sync_counter` (1..240): the counter of that SYNC, to which the cycle's TPDO1 and RPDO1 are
  /// bound.
  void on_sync(std::uint32_t cycle, std::uint8_t sync_counter, const DriveSensors& sensors);

  /// A frame from the bus during cycle `cycle` (every frame may be passed; frames not for this
  /// node are ignored without counting). Returns true if the frame ends its controller's cycle
  /// (buslink::ends_controller_cycle: an RPDO1 of this drive that passed the cycle binding).
  bool on_frame(const protocol::Frame& frame, std::uint32_t cycle);

  /// End of cycle `cycle`: state machine step with this cycle's controlword, stale handling,
  /// clamping. Returns v_c [V] to hold over the next period (0 unless Operation enabled).
  double end_cycle(std::uint32_t cycle);

  /// Drive leaves the bus at the end of a run: power stage off, NMT Stopped announced by a
  /// heartbeat with state 0x04 (so the controller can tell the end from a lost drive).
  void shut_down();

  /// An internal fault of the drive (fault injection): EMCY `error_code` now (in the outputs),
  /// CiA 402 Fault reaction active at the next end_cycle, then Fault with 0x603F = the code.
  void inject_fault(std::uint16_t error_code) { raise_fault(error_code, 0); }

  const protocol::Frame* outputs() const { return out_.data(); }
  std::size_t output_count() const { return out_count_; }
  void clear_outputs() { out_count_ = 0; }

  std::uint8_t node_id() const { return node_id_; }
  protocol::cia402::State state() const { return sm_.state; }
  protocol::nmt::NodeState nmt_state() const { return nmt_.state; }
  std::uint16_t statusword() const { return statusword_; }
  std::uint16_t error_code() const { return error_code_; }
  double command_voltage_V() const { return v_c_V_; }
  /// The brake command after the last end_cycle / shut_down (true: engaged); engaged at boot.
  bool brake_engaged() const { return brake_engaged_; }
  PowerStage power_stage() const { return power_stage_; }
  bool voltage_limited() const { return limited_; }
  const DriveCounters& counters() const { return counters_; }
  const protocol::E2ECounters& rpdo_e2e() const { return rpdo_rx_.counters; }
  const protocol::od::Store& object_dictionary() const { return od_; }
  /// The voltage LSB in µV the drive currently scales with (0x2012).
  std::uint32_t voltage_lsb_uV() const;

 private:
  std::int64_t od_value(std::uint16_t index, std::uint8_t sub) const;
  void push(const protocol::Frame& f);
  void send_emcy(std::uint16_t code, std::uint8_t byte3);
  void raise_fault(std::uint16_t code, std::uint8_t byte3);
  void disable_power_stage();  // brake engaged, power stage open (or shorted)
  void reset_communication();
  void reset_application();
  void handle_nmt(const protocol::Frame& f);
  bool handle_rpdo1(const protocol::Frame& f);  // true: passed the cycle binding
  void count_e2e_reject(protocol::E2EStatus s);
  void publish_status(bool force);
  double setpoint_to_voltage_V(const protocol::Command& c) const;
  protocol::od::DeviceState sdo_device_state() const;  // for the SDO server's state rules

  DriveNodeConfig config_;
  std::uint8_t node_id_;
  std::uint8_t controller_id_;

  protocol::od::Store od_{};
  protocol::nmt::NodeMachine nmt_{};
  protocol::nmt::HeartbeatProducerState hb_tx_{};
  protocol::nmt::HeartbeatConsumerState hb_rx_{};
  protocol::cia402::DriveState sm_{};
  protocol::E2ESender tpdo2_tx_{};
  protocol::E2ECheckerState rpdo_rx_{};  // bound to sync_counter_
  std::uint8_t sync_counter_ = 0;        // s_k of the current cycle

  // This cycle's and the last accepted command.
  bool fresh_command_ = false;
  protocol::Command command_{};  // last accepted (controlword + setpoint)
  std::uint32_t stale_run_ = 0;  // consecutive cycles without a deliverable command
  bool e2e_emcy_this_cycle_ = false;

  // Faults: an event latches until the state machine has taken transition 13; the cause
  // (heartbeat lost, RPDO timeout) stays present until it is gone.
  bool fault_event_ = false;
  std::uint16_t pending_fault_code_ = 0;
  std::uint16_t error_code_ = 0;
  bool rpdo_timeout_active_ = false;

  std::uint16_t statusword_ = 0;
  bool limited_ = false;
  double v_c_V_ = 0.0;
  double last_motor_velocity_rad_s_ = 0.0;
  bool brake_engaged_ = true;
  PowerStage power_stage_ = PowerStage::kOpen;
  std::uint32_t enabled_run_ = 0;  // consecutive cycles in Operation enabled
  // The state the statusword and TPDO1 report: sm_'s, but Switched on while the brake opens.
  protocol::cia402::State reported_state_ = protocol::cia402::State::kNotReadyToSwitchOn;
  std::uint32_t engage_hold_left_ = 0;  // cycles the power stage still holds after transition 5
  double hold_V_ = 0.0;                 // the voltage it holds: the last of Operation enabled

  bool status_sent_ = false;
  protocol::DriveStatus last_status_{};

  DriveCounters counters_{};
  std::array<protocol::Frame, kMaxOutputs> out_{};
  std::size_t out_count_ = 0;
};

}  // namespace dservo::sim
