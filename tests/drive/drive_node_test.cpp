// DriveNode against the protocol's master-side helpers, in process: frames go through plain
// arrays, time is the cycle number. Every test plays the controller (node 0x40 + j).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dservo/app/alloc_count.hpp"
#include "dservo/protocol/protocol.hpp"
#include "dservo/sim/drive_node.hpp"

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
namespace nmt = dservo::protocol::nmt;
using dservo::sim::DriveNode;
using dservo::sim::DriveNodeConfig;
using dservo::sim::DriveSensors;

namespace {

constexpr std::uint8_t kJoint = 2;
constexpr std::uint8_t kNode = dp::drive_node_id(kJoint);
constexpr std::uint8_t kCtrl = dp::controller_node_id(kJoint);

DriveNodeConfig config(std::uint32_t hold_stale = 1) {
  DriveNodeConfig c;
  c.joint = kJoint;
  c.period_us = 1000;
  c.motor = {4096, 10.0, 2.0, 2.0, 1.0};
  c.hold_stale_cycles = hold_stale;
  c.rpdo_timeout_cycles = 20;
  return c;
}

// The controller's side, made of the protocol's master helpers only.
struct Master {
  explicit Master(DriveNode& d) : drive(d) {}
  DriveNode& drive;
  std::uint32_t cycle = 0;
  std::uint8_t sync = 0;  // the SYNC counter of the last cycle begun (0: none yet)
  dp::E2ECheckerState fb_rx, st_rx;
  std::uint16_t cw = 0;
  c4::State seen = c4::State::kNotReadyToSwitchOn;
  dp::Feedback last_fb;
  dp::DriveStatus last_status;
  bool status_received = false;
  std::vector<dp::Frame> from_drive;  // everything the drive sent, in order
  DriveSensors sensors;
  bool alive = false;  // send the controller heartbeat every cycle

  void take_outputs() {
    for (std::size_t i = 0; i < drive.output_count(); ++i) {
      const dp::Frame& f = drive.outputs()[i];
      from_drive.push_back(f);
      dp::Feedback fb;
      if (dp::receive_feedback_bound(kNode, dp::feedback_checker_config(kNode), fb_rx, f, sync, fb)
              .status == dp::CodecStatus::kOk) {
        last_fb = fb;
        seen = fb.state;
      }
      dp::DriveStatus st;
      if (dp::receive_drive_status(kNode, dp::drive_status_checker_config(kNode), st_rx, f, st)
              .status == dp::CodecStatus::kOk) {
        last_status = st;
        status_received = true;
      }
    }
    drive.clear_outputs();
  }
  void send(const dp::Frame& f) {
    drive.on_frame(f, cycle);
    take_outputs();
  }
  dp::sdo::Message sdo(dp::sdo::Kind kind, std::uint16_t index, std::uint8_t sub, std::uint8_t size,
                       std::uint32_t value) {
    dp::Frame rq;
    EXPECT_TRUE(dp::sdo::encode_request(kNode, {kind, index, sub, size, value}, rq));
    const std::size_t before = from_drive.size();
    send(rq);
    dp::sdo::Message m;
    EXPECT_EQ(from_drive.size(), before + 1) << "one SDO answer";
    if (from_drive.size() > before) {
      EXPECT_EQ(dp::sdo::decode_response(kNode, from_drive.back(), m), dp::sdo::DecodeStatus::kOk);
    }
    return m;
  }
  dp::sdo::Message write(std::uint16_t index, std::uint8_t sub, std::uint8_t size,
                         std::uint32_t value) {
    return sdo(dp::sdo::Kind::kDownloadRequest, index, sub, size, value);
  }
  dp::sdo::Message read(std::uint16_t index, std::uint8_t sub) {
    return sdo(dp::sdo::Kind::kUploadRequest, index, sub, 0, 0);
  }
  void nmt(nmt::Command c) {
    dp::Frame f;
    ASSERT_TRUE(nmt::encode_nmt({c, kNode}, f));
    send(f);
  }
  void heartbeat() {
    dp::Frame f;
    nmt::encode_heartbeat(kCtrl, nmt::NodeState::kOperational, f);
    send(f);
  }
  std::uint8_t next_sync() const { return dp::sync::next_counter(sync, dp::sync::kMaxOverflow); }
  // A command for the next cycle (bound to its SYNC counter), or for the given one.
  dp::Frame command(std::int16_t raw, dp::SetpointKind kind = dp::SetpointKind::kVoltage) {
    return command_for(next_sync(), raw, kind);
  }
  dp::Frame command_for(std::uint8_t sync_counter, std::int16_t raw,
                        dp::SetpointKind kind = dp::SetpointKind::kVoltage) {
    dp::Frame f;
    EXPECT_EQ(dp::encode_command_bound(kNode, {cw, kind, raw}, sync_counter, f),
              dp::CodecStatus::kOk);
    return f;
  }
  // SYNC of the next cycle: the drive's burst.
  void begin() {
    sync = next_sync();
    drive.on_sync(cycle, sync, sensors);
    take_outputs();
  }
  // The end of the cycle: v_c.
  double end() {
    const double v = drive.end_cycle(cycle);
    take_outputs();
    ++cycle;
    return v;
  }
  // One full cycle: SYNC (feedback), one command (or the frame given), end of cycle.
  double cycle_with(const dp::Frame* cmd) {
    begin();
    if (alive) heartbeat();
    if (cmd != nullptr) send(*cmd);
    return end();
  }
  double step(std::int16_t raw, bool advance_cw = true) {
    if (advance_cw) cw = c4::controlword_toward_operation_enabled(seen, cw);
    const dp::Frame f = command(raw);
    return cycle_with(&f);
  }
  // Pre-operational -> configured -> Operational -> Operation enabled.
  void bring_up(std::uint32_t lsb_uV = 1000) {
    EXPECT_EQ(write(0x6060, 0, 1, 0xFF).kind, dp::sdo::Kind::kDownloadResponse);  // -1
    EXPECT_EQ(write(0x2012, 0, 4, lsb_uV).kind, dp::sdo::Kind::kDownloadResponse);
    nmt(nmt::Command::kStart);
    for (int i = 0; i < 10 && drive.state() != c4::State::kOperationEnabled; ++i) step(0);
    ASSERT_EQ(drive.state(), c4::State::kOperationEnabled);
  }
  std::size_t count_emcy(std::uint16_t code) const {
    std::size_t n = 0;
    for (const dp::Frame& f : from_drive) {
      std::uint8_t node = 0;
      dp::emcy::Emergency e;
      if (dp::emcy::decode_emcy(f, node, e) && node == kNode && e.error_code == code) ++n;
    }
    return n;
  }
};

struct Fixture : ::testing::Test {
  DriveNode drive{config()};
  Master m{drive};
  void SetUp() override {
    drive.boot();
    m.take_outputs();
  }
};

}  // namespace

TEST_F(Fixture, BootSendsBootUpAndEntersPreOperational) {
  ASSERT_EQ(m.from_drive.size(), 1u);
  nmt::Heartbeat hb;
  ASSERT_TRUE(nmt::decode_heartbeat(m.from_drive[0], hb));
  EXPECT_EQ(hb.node_id, kNode);
  EXPECT_EQ(hb.state, nmt::NodeState::kInitialising);
  EXPECT_EQ(drive.nmt_state(), nmt::NodeState::kPreOperational);
}

TEST_F(Fixture, PdosOnlyInOperationalAndStopSilencesThem) {
  m.from_drive.clear();
  m.step(0);
  for (const dp::Frame& f : m.from_drive) {
    EXPECT_NE(f.id, dp::cob_id(dp::FunctionCode::kTpdo1, kNode)) << "no TPDO1 in Pre-operational";
  }
  EXPECT_EQ(drive.counters().rejected.not_operational, 1u);
  m.nmt(nmt::Command::kStart);
  m.from_drive.clear();
  m.step(0);
  bool tpdo1 = false, tpdo2 = false;
  for (const dp::Frame& f : m.from_drive) {
    tpdo1 = tpdo1 || f.id == dp::cob_id(dp::FunctionCode::kTpdo1, kNode);
    tpdo2 = tpdo2 || f.id == dp::cob_id(dp::FunctionCode::kTpdo2, kNode);
  }
  EXPECT_TRUE(tpdo1);
  EXPECT_TRUE(tpdo2) << "TPDO2 once after NMT Start";
  m.nmt(nmt::Command::kStop);
  m.from_drive.clear();
  m.step(0);
  for (const dp::Frame& f : m.from_drive) {
    EXPECT_NE(f.id, dp::cob_id(dp::FunctionCode::kTpdo1, kNode));
  }
  // SDO is not served in Stopped.
  dp::Frame rq;
  dp::sdo::encode_request(kNode, {dp::sdo::Kind::kUploadRequest, 0x1000, 0, 0, 0}, rq);
  const std::size_t before = m.from_drive.size();
  m.send(rq);
  EXPECT_EQ(m.from_drive.size(), before);
}

TEST_F(Fixture, SdoServesTheObjectDictionaryWithLiveValuesAndAborts) {
  EXPECT_EQ(m.read(0x608F, 1).data, 4096u) << "the model's encoder resolution";
  EXPECT_EQ(m.write(0x6060, 0, 1, 4).data, dp::sdo::abort_code::kValueRange);
  EXPECT_EQ(m.write(0x6041, 0, 2, 0).data, dp::sdo::abort_code::kReadOnly);
  m.sensors.encoder_counts = -12345;
  m.step(0);
  EXPECT_EQ(dp::bytes::to_i32(m.read(0x6064, 0).data), -12345);
  EXPECT_EQ(m.read(0x6041, 0).data & 0x4Fu, 0x40u) << "Switch on disabled after initialisation";
}

TEST_F(Fixture, ResetNodeRestoresDefaultsAndSendsBootUpAgain) {
  EXPECT_EQ(m.write(0x2011, 0, 2, 1234).kind, dp::sdo::Kind::kDownloadResponse);
  m.from_drive.clear();
  m.nmt(nmt::Command::kResetNode);
  ASSERT_EQ(m.from_drive.size(), 1u);
  nmt::Heartbeat hb;
  ASSERT_TRUE(nmt::decode_heartbeat(m.from_drive[0], hb));
  EXPECT_EQ(hb.state, nmt::NodeState::kInitialising);
  EXPECT_EQ(m.read(0x2011, 0).data, 10000u);
  EXPECT_EQ(m.read(0x608F, 1).data, 4096u);
}

TEST_F(Fixture, EnableSequenceByControlwordAndVoltageOnlyWhenEnabled) {
  EXPECT_EQ(m.write(0x6060, 0, 1, 0xFF).kind, dp::sdo::Kind::kDownloadResponse);
  // Not operational: the setpoint is ignored.
  EXPECT_EQ(m.step(1500), 0.0);
  m.nmt(nmt::Command::kStart);
  std::vector<c4::State> states;
  std::vector<double> volts;
  for (int i = 0; i < 8; ++i) {
    volts.push_back(m.step(1500));
    states.push_back(drive.state());
  }
  // After Start: Shutdown, Switch on, Enable operation as the feedback shows each state (the
  // first RPDO1 after Start is used: the SYNC orders it, there is no synchronising frame).
  EXPECT_EQ(drive.state(), c4::State::kOperationEnabled);
  for (std::size_t i = 0; i < states.size(); ++i) {
    if (states[i] != c4::State::kOperationEnabled) {
      EXPECT_EQ(volts[i], 0.0) << "cycle " << i << " state " << static_cast<int>(states[i]);
    }
  }
  EXPECT_NEAR(volts.back(), 1.5, 1e-6);
  EXPECT_EQ(m.seen, c4::State::kOperationEnabled) << "TPDO1 reports the state";
  // Disable operation: back to Switched on, 0 V.
  m.cw = c4::cw::kCmdDisableOperation;
  EXPECT_EQ(m.step(1500, false), 0.0);
  EXPECT_EQ(drive.state(), c4::State::kSwitchedOn);
}

TEST_F(Fixture, OperationCriticalObjectsAreNotWritableInOperationEnabled) {
  // Objects that scale or supervise the motion are written at standstill only: in Operation
  // enabled each write is refused with 0x08000022 (counted), the value stays; a live value
  // (0x6040 is kRww: RPDO only) and reads are unaffected. Disabled again, the writes pass.
  m.bring_up(1000);
  EXPECT_NEAR(m.step(1500), 1.5, 1e-6);
  struct W {
    std::uint16_t index;
    std::uint8_t sub, size;
    std::uint32_t value;
  };
  const W writes[] = {{0x2012, 0, 4, 2000}, {0x2011, 0, 2, 100},
                      {0x6060, 0, 1, 10},   {0x1016, 1, 4, (0x41u << 16) | 500u},
                      {0x1019, 0, 1, 120},  {0x608F, 1, 4, 1024},
                      {0x6076, 0, 4, 2000}};
  std::uint32_t refused = 0;
  for (const W& w : writes) {
    const std::uint32_t before = m.read(w.index, w.sub).data;
    const dp::sdo::Message r = m.write(w.index, w.sub, w.size, w.value);
    EXPECT_EQ(r.kind, dp::sdo::Kind::kAbort) << std::hex << w.index;
    EXPECT_EQ(r.data, dp::sdo::abort_code::kDeviceState) << std::hex << w.index;
    EXPECT_EQ(m.read(w.index, w.sub).data, before) << std::hex << w.index;
    ++refused;
  }
  EXPECT_EQ(drive.counters().sdo_refused_in_motion, refused);
  EXPECT_NEAR(m.step(1500), 1.5, 1e-6) << "the voltage scaling did not change";
  m.cw = c4::cw::kCmdDisableOperation;
  m.step(0, false);
  ASSERT_EQ(drive.state(), c4::State::kSwitchedOn);
  EXPECT_EQ(m.write(0x2012, 0, 4, 2000).kind, dp::sdo::Kind::kDownloadResponse);
  EXPECT_EQ(m.read(0x2012, 0).data, 2000u);
  EXPECT_EQ(drive.counters().sdo_refused_in_motion, refused);
}

TEST(DriveNodeE2E, CorruptedRepeatedAndLateCommandsAreCountedAndNotActedOn) {
  DriveNode drive(config(/*hold_stale=*/0));
  Master m{drive};
  drive.boot();
  m.take_outputs();
  m.bring_up();
  EXPECT_NEAR(m.step(1000), 1.0, 1e-6);

  dp::Frame bad = m.command(5000);
  bad.data[4] ^= 0x10;  // one bit flipped on the bus
  m.begin();
  EXPECT_FALSE(drive.on_frame(bad, m.cycle)) << "a corrupted frame does not end the cycle";
  m.take_outputs();
  EXPECT_EQ(m.end(), 0.0) << "the corrupted 5 V is never applied";
  EXPECT_EQ(drive.counters().rejected.e2e_wrong_crc, 1u);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kProtocol), 1u);

  // The cycle's frame, then a duplicate of it in the same cycle: repeated, not used again.
  const dp::Frame good = m.command(2000);
  m.begin();
  EXPECT_TRUE(drive.on_frame(good, m.cycle)) << "the cycle's own frame ends it";
  EXPECT_FALSE(drive.on_frame(good, m.cycle)) << "a duplicate does not end it again";
  m.take_outputs();
  EXPECT_NEAR(m.end(), 2.0, 1e-6) << "a cycle lost before is tolerated";
  EXPECT_EQ(drive.counters().rejected.e2e_repeated, 1u);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kProtocol), 2u);

  // The same frame one cycle later, and one of 6 cycles ago: late, never applied.
  const auto back = [](std::uint8_t s, unsigned n) {  // the SYNC counter n cycles before s
    return static_cast<std::uint8_t>((s + 240u - 1u - n) % 240u + 1u);
  };
  const dp::Frame old6 = m.command_for(back(m.sync, 5), 3000);
  m.begin();
  EXPECT_FALSE(drive.on_frame(good, m.cycle)) << "the last cycle's frame does not end this one";
  EXPECT_FALSE(drive.on_frame(old6, m.cycle));
  m.take_outputs();
  EXPECT_EQ(m.end(), 0.0) << "no command of this cycle: hold_stale 0 gives 0 V";
  EXPECT_EQ(drive.counters().rejected.e2e_late, 2u);
  const dp::Frame& last = m.from_drive.back();
  std::uint8_t node = 0;
  dp::emcy::Emergency e;
  ASSERT_TRUE(dp::emcy::decode_emcy(last, node, e));
  EXPECT_EQ(e.manufacturer[0], static_cast<std::uint8_t>(dp::E2EStatus::kLate));
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kProtocol), 3u) << "one EMCY per cycle at most";

  // A frame ahead of the cycle (no correct controller can send one): wrong sequence.
  const dp::Frame ahead =
      m.command_for(dp::sync::next_counter(m.next_sync(), dp::sync::kMaxOverflow), 4000);
  m.begin();
  EXPECT_FALSE(drive.on_frame(ahead, m.cycle));
  m.take_outputs();
  EXPECT_EQ(m.end(), 0.0);
  EXPECT_EQ(drive.counters().rejected.e2e_wrong_sequence, 1u);
  EXPECT_EQ(drive.counters().rejected.total(), 5u);
  EXPECT_EQ(drive.state(), c4::State::kOperationEnabled) << "rejects alone do not fault";
}

TEST(DriveNodeE2E, TheFeedbackOfCycleKCarriesTheCounterOfSyncKAcrossTheWrap) {
  DriveNode drive(config());
  Master m{drive};
  drive.boot();
  m.take_outputs();
  m.bring_up();
  // 250 cycles: the SYNC counter wraps 240 -> 1 once; a_k = s_k mod 15 runs on by +1.
  int previous = -1;
  for (int k = 0; k < 250; ++k) {
    m.begin();
    const dp::Frame* tpdo1 = nullptr;
    for (std::size_t i = 0; i < m.from_drive.size(); ++i) {
      if (m.from_drive[i].id == dp::cob_id(dp::FunctionCode::kTpdo1, kNode)) {
        tpdo1 = &m.from_drive[i];
      }
    }
    ASSERT_NE(tpdo1, nullptr);
    const int counter = tpdo1->data[1] & 0x0F;
    EXPECT_EQ(counter, m.sync % 15) << "cycle " << k;
    if (previous >= 0) {
      EXPECT_EQ(counter, (previous + 1) % 15) << "cycle " << k;
    }
    previous = counter;
    m.from_drive.clear();
    const dp::Frame f = m.command_for(m.sync, 1000);
    EXPECT_TRUE(drive.on_frame(f, m.cycle));
    m.take_outputs();
    EXPECT_NEAR(m.end(), 1.0, 1e-6) << "cycle " << k;
  }
  EXPECT_EQ(drive.counters().rejected.total(), 0u);
}

TEST_F(Fixture, AnRpdo1OutsideOperationalEndsItsCycleOnlyWhenBound) {
  // Pre-operational: no PDO is processed, but the controller's answer to the cycle still ends
  // it (the bus must not wait for a command the drive cannot use yet); a late one does not.
  m.begin();
  const dp::Frame f = m.command_for(m.sync, 1000);
  EXPECT_TRUE(drive.on_frame(f, m.cycle));
  m.end();
  m.begin();
  EXPECT_FALSE(drive.on_frame(f, m.cycle)) << "late";
  EXPECT_EQ(m.end(), 0.0);
  EXPECT_EQ(drive.counters().rejected.not_operational, 2u);
  EXPECT_EQ(drive.counters().commands_accepted, 0u);
}

TEST_F(Fixture, SyncCounterOverflowMustBeAMultipleOf15) {
  EXPECT_EQ(m.read(0x1019, 0).data, 240u);
  for (std::uint32_t v : {0u, 1u, 2u, 14u, 16u, 100u, 239u}) {
    EXPECT_EQ(m.write(0x1019, 0, 1, v).data, dp::sdo::abort_code::kValueRange) << v;
  }
  for (std::uint32_t v : {15u, 30u, 120u, 240u}) {
    EXPECT_EQ(m.write(0x1019, 0, 1, v).kind, dp::sdo::Kind::kDownloadResponse) << v;
    EXPECT_EQ(m.read(0x1019, 0).data, v);
  }
}

TEST(DriveNodeE2E, StaleCycleHoldsTheLastSetpointForTheConfiguredCyclesThenZero) {
  DriveNode drive(config(/*hold_stale=*/1));
  Master m{drive};
  drive.boot();
  m.take_outputs();
  m.bring_up();
  EXPECT_NEAR(m.step(1000), 1.0, 1e-6);
  const std::uint32_t stale0 = drive.counters().stale_cycles;
  EXPECT_NEAR(m.cycle_with(nullptr), 1.0, 1e-6) << "one stale cycle: held";
  EXPECT_EQ(m.cycle_with(nullptr), 0.0) << "two: 0 V";
  EXPECT_EQ(drive.counters().stale_cycles, stale0 + 2u);
  EXPECT_EQ(drive.rpdo_e2e().no_new_data, stale0 + 2u);
}

TEST_F(Fixture, ModeMismatchRejectsTheWholeFrame) {
  m.bring_up();
  m.step(1000);
  m.cw = c4::cw::kCmdDisableVoltage;  // inside a mismatched frame, the controlword must not act
  const dp::Frame torque = m.command(100, dp::SetpointKind::kTorque);
  m.cycle_with(&torque);
  EXPECT_EQ(drive.counters().rejected.mode_mismatch, 1u);
  EXPECT_EQ(drive.state(), c4::State::kOperationEnabled);
}

TEST_F(Fixture, VoltageIsClampedToTheLimitAndSetsTheInternalLimitBit) {
  // The limit is written at standstill (in Operation enabled it is refused: 0x08000022).
  EXPECT_EQ(m.write(0x2011, 0, 2, 2000).kind, dp::sdo::Kind::kDownloadResponse);  // 2 V
  m.bring_up();
  EXPECT_NEAR(m.step(5000), 2.0, 1e-9);
  EXPECT_NEAR(m.step(-5000), -2.0, 1e-9);
  EXPECT_TRUE(drive.voltage_limited());
  EXPECT_NE(drive.statusword() & c4::sw::kInternalLimitActive, 0);
  m.step(-5000);
  EXPECT_TRUE(m.last_fb.warning_or_limit) << "TPDO1 byte 1 bit 7";
  EXPECT_NEAR(m.step(1000), 1.0, 1e-9);
  EXPECT_FALSE(drive.voltage_limited());
}

TEST_F(Fixture, VoltageResolutionObjectScalesSetpointAndLimit) {
  m.bring_up(20000);  // 20 mV per LSB: limit 10000 LSB = 200 V
  EXPECT_NEAR(m.step(1000), 20.0, 1e-9);
  EXPECT_NEAR(m.step(12000), 200.0, 1e-9);
  EXPECT_TRUE(drive.voltage_limited());
}

TEST_F(Fixture, TorqueModeDrivesTheCurrentThroughTheArmature) {
  EXPECT_EQ(m.write(0x6060, 0, 1, 10).kind, dp::sdo::Kind::kDownloadResponse);
  m.nmt(nmt::Command::kStart);
  for (int i = 0; i < 10; ++i) {
    m.cw = c4::controlword_toward_operation_enabled(m.seen, m.cw);
    const dp::Frame f = m.command(500, dp::SetpointKind::kTorque);
    m.cycle_with(&f);
  }
  ASSERT_EQ(drive.state(), c4::State::kOperationEnabled);
  m.sensors.motor_velocity_rad_s = 3.0;
  const dp::Frame f = m.command(500, dp::SetpointKind::kTorque);  // 0.5 N m (rated 1 N m)
  // i = 0.5 / 2 = 0.25 A: v = R_a i + k_v w = 2.5 + 6 = 8.5 V.
  EXPECT_NEAR(m.cycle_with(&f), 8.5, 1e-9);
}

TEST_F(Fixture, LostControllerHeartbeatFaultsTheDriveWithEmcy8130) {
  EXPECT_EQ(m.write(0x1016, 1, 4, nmt::consumer_entry(kCtrl, 5)).kind,
            dp::sdo::Kind::kDownloadResponse);
  m.alive = true;
  m.bring_up();
  for (int i = 0; i < 20; ++i) EXPECT_NEAR(m.step(1000), 1.0, 1e-6);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kHeartbeat), 0u);
  m.alive = false;
  double v = 1.0;
  for (int i = 0; i < 8; ++i) v = m.step(1000);  // no heartbeat any more
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kHeartbeat), 1u);
  EXPECT_EQ(drive.state(), c4::State::kFault);
  EXPECT_EQ(v, 0.0);
  EXPECT_EQ(drive.error_code(), dp::emcy::code::kHeartbeat);
  EXPECT_EQ(drive.counters().faults, 1u);
  m.step(1000);
  ASSERT_TRUE(m.status_received);
  EXPECT_EQ(m.last_status.error_code, dp::emcy::code::kHeartbeat) << "TPDO2 carries 0x603F";
  // A reset while the heartbeat is still missing is refused; once it is back, it works.
  for (int i = 0; i < 4; ++i) m.step(0);
  EXPECT_EQ(drive.state(), c4::State::kFault);
  m.alive = true;
  for (int i = 0; i < 10 && drive.state() != c4::State::kOperationEnabled; ++i) m.step(0);
  EXPECT_EQ(drive.state(), c4::State::kOperationEnabled);
  EXPECT_EQ(drive.error_code(), 0u);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kNoError), 1u) << "EMCY on the reset of the error";
  EXPECT_EQ(drive.counters().faults, 1u);
}

TEST_F(Fixture, MissingCommandsInOperationEnabledFaultWithRpdoTimeout) {
  m.bring_up();
  for (int i = 0; i < 19; ++i) m.cycle_with(nullptr);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kRpdoTimeout), 0u);
  m.cycle_with(nullptr);
  EXPECT_EQ(m.count_emcy(dp::emcy::code::kRpdoTimeout), 1u);
  m.cycle_with(nullptr);
  EXPECT_EQ(drive.state(), c4::State::kFault);
}

TEST_F(Fixture, FeedbackCarriesEncoderCountsAndScaledVelocity) {
  m.nmt(nmt::Command::kStart);
  m.sensors.encoder_counts = 5'000'000'000LL;   // beyond int32: saturates, never wraps
  m.sensors.motor_velocity_rad_s = 2.0 * M_PI;  // one revolution per second = 4096 counts/s
  m.step(0);
  m.step(0);
  EXPECT_EQ(m.last_fb.position_counts, INT32_MAX);
  EXPECT_NEAR(dp::velocity_from_raw(m.last_fb.velocity_raw), 4096.0, 15.625 / 2);
}

TEST_F(Fixture, CyclePathDoesNotAllocate) {
  m.bring_up();
  const dp::Frame f = m.command(1000);
  dp::Frame hb;
  nmt::encode_heartbeat(kCtrl, nmt::NodeState::kOperational, hb);
  dservo::alloc_count::Window allocations;  // the counting operator new of dservo_alloc_count
  allocations.start();
  for (std::uint32_t k = 100; k < 200; ++k) {
    drive.on_sync(k, static_cast<std::uint8_t>(k % 240u + 1u), m.sensors);
    drive.clear_outputs();
    drive.on_frame(hb, k);
    drive.on_frame(f, k);
    drive.end_cycle(k);
    drive.clear_outputs();
  }
  allocations.stop();
  EXPECT_EQ(allocations.count(), 0);
}
