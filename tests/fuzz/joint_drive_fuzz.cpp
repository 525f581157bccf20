// Stateful: one joint controller (joint::Joint<S>, the scalar set picked by the first byte:
// double, float or fixed point) and its emulated drive (sim::DriveNode) with a one-axis motor
// between them, stepped cycle by cycle in the order of a lockstep run. The rest of the input is
// a script of what the bus does to the frames in between, cycle by cycle: pass them, drop one,
// corrupt one byte, duplicate one, replay an old one, inject an arbitrary frame, send an NMT
// command, request a fault reset.
//
// Two twins run the same script. Twin B also receives, before each genuine CRC-protected frame
// (TPDO1 to the joint, RPDO1 to the drive), a copy with one byte changed (a CRC-8 always sees a
// single changed byte): such a frame must be counted and never acted on, so the joints of both
// twins emit the same frames and the drives output the same voltage in every cycle.
//
// Invariants (every cycle, both twins):
//  - joint: v_c finite and within ±v_max; a latched fault commands 0 V; its counters never
//    decrease;
//  - drive: v_c finite, non-zero only in Operation enabled and within its own limit 0x2011 at
//    its LSB 0x2012; its commands-accepted count never decreases;
//  - drive: its CiA 402 state changes only along the standard's transitions (1..16, the combined
//    3+4 included), checked after every frame, SYNC and end of cycle, or to Not ready to switch
//    on by an NMT reset of the node (application) that addressed it;
//  - twin A and twin B: the same joint frames, the same drive voltage and CiA 402 state;
//  - on a clean bus (every operation so far a pass) the loop is closed by cycle 200 and the
//    joint follows its move within 0.05 rad (the harness itself reaches the running loop).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dservo/joint/joint.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/object_dictionary.hpp"
#include "dservo/sim/drive_node.hpp"
#include "fuzz_support.hpp"

namespace {

namespace ctl = dservo::control;
namespace jt = dservo::joint;
namespace dp = dservo::protocol;
namespace sim = dservo::sim;
using dservo::fuzz::Bytes;

constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxCycles = 1500;  // start-up takes ~60 cycles; the move starts at 50 ms
constexpr uint32_t kCpr = 4096;
constexpr double kKr = 100.0;

// The textbook motor of the joint tests (R_a 10 ohm, k_t = k_v = 2, I_m 0.01 kg m^2, k_r 100),
// with a little viscous friction; explicit Euler in 10 sub-steps of 0.1 ms (its mechanical
// time constant is 25 ms).
struct Motor {
  double theta_rad = 0, omega_rad_s = 0, i_A = 0;
  void advance(double v_V) {
    for (int n = 0; n < 10; ++n) {
      i_A = (v_V - 2.0 * omega_rad_s) / 10.0;
      const double acc = (2.0 * i_A - 0.01 * omega_rad_s) / 0.01;
      omega_rad_s += 1e-4 * acc;
      theta_rad += 1e-4 * omega_rad_s;
    }
  }
  sim::DriveSensors sensors() const {
    sim::DriveSensors s;
    s.encoder_counts = static_cast<int64_t>(std::llround(theta_rad / (2 * kPi) * kCpr));
    s.motor_velocity_rad_s = omega_rad_s;
    s.current_A = i_A;
    return s;
  }
};

jt::JointConfig joint_config() {
  jt::JointConfig c;
  const ctl::MotorData m{10.0, 2.0, 2.0, 0.01, kKr, 50.0, 1.0};
  ctl::DesignSpec spec;
  spec.scheme = ctl::Scheme::kPositionVelocity;
  spec.omega_n_rad_s = 10;
  spec.zeta = 0.8;
  c.design = ctl::design_gains(m, spec).design;
  c.servo.period_s = 0.001;
  c.servo.v_max_V = 100;
  c.servo.feedforward = true;
  c.k_r = kKr;
  c.encoder_cpr = kCpr;
  c.voltage_lsb_uV = 20000;
  c.trajectory = {jt::TrajectoryKind::kQuintic, 0.0, 0.5, 0.05, 1.0, 0.0};
  c.limits = {-1.0, 1.0, 5.0};
  c.feedback_missing_cycles = 5;
  return c;
}

sim::DriveNodeConfig drive_config() {
  sim::DriveNodeConfig c;
  c.joint = 1;
  c.motor = {kCpr, 10.0, 2.0, 2.0, 1.0};
  return c;
}

// What the bus does in one cycle, decoded from two bytes.
struct Op {
  enum Kind : uint8_t { kPass, kDrop, kCorrupt, kDuplicate, kReplay, kInject, kNmt, kFaultReset };
  Kind kind = kPass;
  bool to_drive = false;  // which direction it acts on
  uint8_t index = 0;      // which frame of that direction
  uint8_t arg = 0;
};

Op next_op(Bytes& in) {
  Op op;
  if (in.empty()) return op;  // the rest of the run: a clean bus
  const uint8_t a = in.u8();
  // Mostly clean cycles, so that a run gets through start-up into the move.
  op.kind = (a & 0x0F) < 8 ? Op::kPass : static_cast<Op::Kind>(1 + (a & 0x0F) % 7);
  op.to_drive = (a & 0x10) != 0;
  op.index = static_cast<uint8_t>(a >> 5);
  op.arg = in.u8();
  return op;
}

// A CRC-good RPDO1 (to the drive) or TPDO1 (to the joint) of drive 1: its one-byte corruption
// must fail the CRC. (A frame the script already corrupted is left alone: a second change may
// by chance restore a good CRC.)
bool crc_good_for(const dp::Frame& f, bool to_drive) {
  const bool ours = to_drive ? f.id == 0x201u : f.id == 0x181u;
  if (!ours || f.len < 2) return false;
  const dp::E2ECheckerConfig c = to_drive ? dp::command_checker_config(1) : dp::feedback_checker_config(1);
  return f.len == c.frame_len && f.data[0] == dp::e2e_crc(c.data_id, f);
}

// The state changes of CiA 402's state machine (its transitions 1..16), plus 3 and 4 taken in
// one step (drive_step's combined Switch on + Enable operation).
bool legal_transition(dp::cia402::State from, dp::cia402::State to) {
  using St = dp::cia402::State;
  if (from == to) return true;
  if (to == St::kFaultReactionActive) return from != St::kFault;  // 13
  switch (from) {
    case St::kNotReadyToSwitchOn:
      return to == St::kSwitchOnDisabled;  // 1
    case St::kSwitchOnDisabled:
      return to == St::kReadyToSwitchOn;  // 2
    case St::kReadyToSwitchOn:
      return to == St::kSwitchedOn || to == St::kSwitchOnDisabled || to == St::kOperationEnabled;  // 3, 7, 3+4
    case St::kSwitchedOn:
      return to == St::kOperationEnabled || to == St::kReadyToSwitchOn || to == St::kSwitchOnDisabled;  // 4, 6, 10
    case St::kOperationEnabled:
      return to == St::kSwitchedOn || to == St::kReadyToSwitchOn || to == St::kSwitchOnDisabled ||
             to == St::kQuickStopActive;  // 5, 8, 9, 11
    case St::kQuickStopActive:
      return to == St::kSwitchOnDisabled || to == St::kOperationEnabled;  // 12, 16
    case St::kFaultReactionActive:
      return to == St::kFault;  // 14
    case St::kFault:
      return to == St::kSwitchOnDisabled;  // 15
  }
  return false;
}

// NMT "reset node" (0x81) addressed to drive 1 (or to all): the node restarts its application,
// the state machine from power-on.
bool resets_drive(const dp::Frame& f) {
  return f.id == 0u && f.len == 2 && f.data[0] == 0x81u && (f.data[1] == 0u || f.data[1] == 1u);
}

// Tracks one drive's CiA 402 state across its calls.
struct StateWatch {
  dp::cia402::State last = dp::cia402::State::kNotReadyToSwitchOn;
  void check(const sim::DriveNode& d, bool reset_ok, const char* where, uint32_t k) {
    const dp::cia402::State now = d.state();
    FUZZ_CHECK(legal_transition(last, now) || (reset_ok && now == dp::cia402::State::kNotReadyToSwitchOn),
               "cycle %u, %s: CiA 402 state %d -> %d is no transition of the standard", k, where,
               static_cast<int>(last), static_cast<int>(now));
    last = now;
  }
};

template <class S>
struct Twin {
  jt::Joint<S> joint;
  sim::DriveNode drive{drive_config()};
  Motor motor;
  jt::StepOutputs out;
  std::vector<dp::Frame> to_joint, to_drive;  // in flight for the next call
  jt::Counters last{};
  uint32_t last_accepted = 0;
  StateWatch watch;

  bool init() {
    if (!joint.init(joint_config()).ok()) return false;
    joint.start(out);
    queue_joint_outputs();
    drive.boot();
    queue_drive_outputs();
    return true;
  }
  void queue_joint_outputs() {
    for (std::size_t i = 0; i < out.count; ++i) to_drive.push_back(out.frames[i]);
  }
  void queue_drive_outputs() {
    for (std::size_t i = 0; i < drive.output_count(); ++i) to_joint.push_back(drive.outputs()[i]);
    drive.clear_outputs();
  }
};

// Applies the cycle's operation to one direction's frames (the same for both twins).
void apply(const Op& op, std::vector<dp::Frame>& frames, std::vector<dp::Frame>& history, Bytes& in,
           bool to_drive) {
  if (op.to_drive != to_drive || op.kind == Op::kPass) return;
  const std::size_t i = frames.empty() ? 0 : op.index % frames.size();
  switch (op.kind) {
    case Op::kDrop:
      if (!frames.empty()) frames.erase(frames.begin() + static_cast<std::ptrdiff_t>(i));
      break;
    case Op::kCorrupt:
      if (!frames.empty() && frames[i].len > 0) {
        frames[i].data[op.arg % frames[i].len] ^= static_cast<uint8_t>(1u + op.arg % 255u);
      }
      break;
    case Op::kDuplicate:
      if (!frames.empty()) frames.insert(frames.begin() + static_cast<std::ptrdiff_t>(i), frames[i]);
      break;
    case Op::kReplay:
      if (!history.empty()) frames.push_back(history[op.arg % history.size()]);
      break;
    case Op::kInject: {
      dp::Frame f = in.frame();
      if (f.len > 8) f.len = 8;
      frames.insert(frames.begin() + static_cast<std::ptrdiff_t>(frames.empty() ? 0 : op.arg % (frames.size() + 1)), f);
      break;
    }
    case Op::kNmt: {
      dp::Frame f;
      f.id = 0;
      f.len = 2;
      static constexpr uint8_t kCs[] = {0x01, 0x02, 0x80, 0x81, 0x82};
      f.data[0] = kCs[op.arg % 5];
      f.data[1] = (op.arg & 0x80) ? 0 : (op.index & 1) ? 0x41 : 0x01;
      frames.push_back(f);
      break;
    }
    default:
      break;
  }
  for (const dp::Frame& f : frames) {
    if (history.size() < 64) history.push_back(f);
  }
}

// Twin B's extra frames: a one-byte-changed copy before every CRC-protected frame.
std::vector<dp::Frame> with_corrupt_copies(const std::vector<dp::Frame>& frames, bool to_drive, uint8_t salt) {
  std::vector<dp::Frame> v;
  for (const dp::Frame& f : frames) {
    if (crc_good_for(f, to_drive)) {
      dp::Frame c = f;
      c.data[salt % f.len] ^= static_cast<uint8_t>(1u + salt % 255u);
      v.push_back(c);
    }
    v.push_back(f);
  }
  return v;
}

template <class S>
void check_joint(const Twin<S>& t, const jt::JointConfig& cfg) {
  const jt::Telemetry& tm = t.out.telemetry;
  FUZZ_CHECK(std::isfinite(tm.v_c_V), "joint v_c not finite");
  FUZZ_CHECK(std::fabs(tm.v_c_V) <= cfg.servo.v_max_V * (1 + 1e-9), "joint v_c %g beyond v_max", tm.v_c_V);
  // A latched fault commands nothing, except along its SS1 ramp (phase kStopping, the stop
  // active: the loop decelerates the joint, within v_max as checked above).
  if (tm.fault != jt::FaultKind::kNone && tm.reaction != jt::ReactionState::kSs1) {
    FUZZ_CHECK(tm.v_c_V == 0.0, "faulted joint (reaction %s) commands %g V", jt::to_string(tm.reaction), tm.v_c_V);
  }
  if (tm.reaction == jt::ReactionState::kSs1) {
    FUZZ_CHECK(tm.phase == jt::Phase::kStopping, "an SS1 outside the stopping phase (%s)", jt::to_string(tm.phase));
  }
  const jt::Counters c = t.joint.counters();
  FUZZ_CHECK(c.faults >= t.last.faults && c.commands_sent >= t.last.commands_sent &&
                 c.frames_rejected >= t.last.frames_rejected && c.running_cycles >= t.last.running_cycles,
             "a joint counter decreased");
  for (std::size_t i = 0; i < t.out.count; ++i) FUZZ_CHECK(t.out.frames[i].len <= 8, "joint frame DLC");
}

void check_drive(const sim::DriveNode& d, uint32_t last_accepted) {
  const double v = d.command_voltage_V();
  FUZZ_CHECK(std::isfinite(v), "drive v_c not finite");
  if (d.state() != dp::cia402::State::kOperationEnabled) FUZZ_CHECK(v == 0.0, "drive outputs %g V outside Operation enabled", v);
  int64_t limit = 0;
  dp::od::get(d.object_dictionary(), dp::od::index::kVoltageLimit, 0, limit);
  const double limit_V = static_cast<double>(limit) * static_cast<double>(d.voltage_lsb_uV()) * 1e-6;
  FUZZ_CHECK(std::fabs(v) <= limit_V * (1 + 1e-12), "drive v_c %g beyond its limit %g", v, limit_V);
  FUZZ_CHECK(d.counters().commands_accepted >= last_accepted, "drive commands_accepted decreased");
  for (std::size_t i = 0; i < d.output_count(); ++i) FUZZ_CHECK(d.outputs()[i].len <= 8, "drive frame DLC");
}

template <class S>
void run(Bytes& in) {
  const jt::JointConfig cfg = joint_config();
  Twin<S> a, b;
  FUZZ_CHECK(a.init() && b.init(), "the harness's joint configuration is refused");
  std::vector<dp::Frame> history;
  bool clean = true;
  uint8_t sync_counter = 0;  // SYNC k carries 1..240: the cyclic frames of cycle k are bound to it
  for (uint32_t k = 0; k < kMaxCycles; ++k) {
    const Op op = next_op(in);
    clean = clean && op.kind == Op::kPass;
    const uint8_t salt = static_cast<uint8_t>(k * 37u + 11u);
    jt::StepInputs extra;
    extra.fault_reset = op.kind == Op::kFaultReset;

    // The joints' frames of the last cycle reach the drives (the same script for both).
    apply(op, a.to_drive, history, in, true);
    b.to_drive = a.to_drive;
    const std::vector<dp::Frame> b_drive = with_corrupt_copies(b.to_drive, true, salt);
    for (const dp::Frame& f : a.to_drive) {
      a.drive.on_frame(f, k);
      a.watch.check(a.drive, resets_drive(f), "frame", k);
    }
    for (const dp::Frame& f : b_drive) {
      b.drive.on_frame(f, k);
      b.watch.check(b.drive, resets_drive(f), "frame", k);
    }
    a.to_drive.clear();
    b.to_drive.clear();

    // End of the last cycle at the drives, the plant's period, then SYNC k.
    if (k > 0) {
      a.motor.advance(a.drive.end_cycle(k - 1));
      b.motor.advance(b.drive.end_cycle(k - 1));
      a.watch.check(a.drive, false, "end of cycle", k);
      b.watch.check(b.drive, false, "end of cycle", k);
      check_drive(a.drive, a.last_accepted);
      check_drive(b.drive, b.last_accepted);
      FUZZ_CHECK(a.drive.command_voltage_V() == b.drive.command_voltage_V() && a.drive.state() == b.drive.state(),
                 "cycle %u: a corrupted RPDO1 changed the drive (%g V vs %g V)", k, a.drive.command_voltage_V(),
                 b.drive.command_voltage_V());
      a.last_accepted = a.drive.counters().commands_accepted;
      b.last_accepted = b.drive.counters().commands_accepted;
    }
    sync_counter = dp::sync::next_counter(sync_counter, dp::sync::kMaxOverflow);
    a.drive.on_sync(k, sync_counter, a.motor.sensors());
    b.drive.on_sync(k, sync_counter, b.motor.sensors());
    a.watch.check(a.drive, false, "SYNC", k);
    b.watch.check(b.drive, false, "SYNC", k);
    a.queue_drive_outputs();
    b.queue_drive_outputs();

    // The drives' frames reach the joints; each steps.
    apply(op, a.to_joint, history, in, false);
    // Both joints get twin A's drive frames (B's drive reports the corrupted RPDO1s it saw by
    // EMCY 0x8200: its own business, checked above to change nothing else), B's with a corrupted
    // copy before each TPDO1.
    const std::vector<dp::Frame> fa = a.to_joint;
    const std::vector<dp::Frame> fb = with_corrupt_copies(fa, false, salt);
    a.to_joint.clear();
    b.to_joint.clear();
    extra.cycle = k;
    extra.sync_counter = sync_counter;
    jt::StepInputs ia = extra, ib = extra;
    ia.frames = fa.data();
    ia.frame_count = fa.size();
    ib.frames = fb.data();
    ib.frame_count = fb.size();
    a.joint.step(ia, a.out);
    b.joint.step(ib, b.out);
    check_joint(a, cfg);
    check_joint(b, cfg);
    FUZZ_CHECK(a.out.count == b.out.count, "cycle %u: a corrupted TPDO1 changed what the joint sends", k);
    for (std::size_t i = 0; i < a.out.count; ++i) {
      const dp::Frame& x = a.out.frames[i];
      const dp::Frame& y = b.out.frames[i];
      FUZZ_CHECK(x.id == y.id && x.len == y.len && std::equal(x.data.begin(), x.data.end(), y.data.begin()),
                 "cycle %u: a corrupted TPDO1 changed joint frame %zu (id 0x%x)", k, i, x.id);
    }
    if (clean && k >= 200) {
      FUZZ_CHECK(a.joint.phase() == jt::Phase::kRunning, "clean bus, cycle %u: the loop is not closed", k);
      FUZZ_CHECK(std::fabs(a.out.telemetry.e_rad) < 0.05, "clean bus, cycle %u: error %g rad", k,
                 a.out.telemetry.e_rad);
    }
    a.last = a.joint.counters();
    b.last = b.joint.counters();
    a.queue_joint_outputs();
    b.queue_joint_outputs();
    if (in.empty() && k > 200) break;  // past the script and well into the run
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  switch (in.u8() % 3) {
    case 0:
      run<ctl::FloatScalars<double>>(in);
      break;
    case 1:
      run<ctl::FloatScalars<float>>(in);
      break;
    default:
      run<ctl::FixedScalars>(in);
      break;
  }
  return 0;
}
