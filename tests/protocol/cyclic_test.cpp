// Cyclic frames: encode -> unpack identity over the ranges and extremes, saturation of
// physical values, id/length checks, and the byte layout written in README.md.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "dservo/protocol/cyclic.hpp"

namespace dp = dservo::protocol;
using dp::cia402::State;

TEST(Feedback, RoundTripsOverRangesAndExtremesForEveryNodeAndState) {
  const int32_t positions[] = {0, 1, -1, 123456789, -987654321, INT32_MAX, INT32_MIN};
  const int16_t velocities[] = {0, 1, -1, 32767, -32767, 1000, -20000};
  for (uint8_t node = 1; node <= 6; ++node) {
    dp::E2ESender tx;
    for (uint8_t s = 0; s < dp::cia402::kStateCount; ++s) {
      for (int32_t p : positions) {
        for (int16_t v : velocities) {
          for (bool w : {false, true}) {
            dp::Feedback in{p, v, static_cast<State>(s), w};
            dp::Frame f;
            ASSERT_EQ(dp::encode_feedback(node, in, tx, f), dp::CodecStatus::kOk);
            EXPECT_EQ(f.id, 0x180u + node);
            EXPECT_EQ(f.len, 8);
            dp::Feedback out;
            ASSERT_EQ(dp::unpack_feedback(node, f, out), dp::CodecStatus::kOk);
            EXPECT_EQ(out.position_counts, p);
            EXPECT_EQ(out.velocity_raw, v);
            EXPECT_EQ(out.state, in.state);
            EXPECT_EQ(out.warning_or_limit, w);
          }
        }
      }
    }
  }
}

TEST(Feedback, LayoutIsLittleEndianAsDocumented) {
  dp::E2ESender tx;
  tx.counter = 9;
  dp::Feedback in{0x12345678, static_cast<int16_t>(-2), State::kFault, true};
  dp::Frame f;
  dp::encode_feedback(1, in, tx, f);
  EXPECT_EQ(f.data[1], 0x80 | (7 << 4) | 9);
  EXPECT_EQ(f.data[2], 0x78);
  EXPECT_EQ(f.data[3], 0x56);
  EXPECT_EQ(f.data[4], 0x34);
  EXPECT_EQ(f.data[5], 0x12);
  EXPECT_EQ(f.data[6], 0xFE);
  EXPECT_EQ(f.data[7], 0xFF);
}

TEST(Feedback, MostNegativeVelocitySaturatesToTheSymmetricRange) {
  dp::E2ESender tx;
  dp::Feedback in{0, INT16_MIN, State::kSwitchedOn, false};
  dp::Frame f;
  dp::encode_feedback(1, in, tx, f);
  dp::Feedback out;
  dp::unpack_feedback(1, f, out);
  EXPECT_EQ(out.velocity_raw, -32767);
}

TEST(Feedback, UnpackRejectsWrongIdLengthAndNode) {
  dp::E2ESender tx;
  dp::Frame f;
  dp::encode_feedback(2, dp::Feedback{}, tx, f);
  dp::Feedback out;
  EXPECT_EQ(dp::unpack_feedback(3, f, out), dp::CodecStatus::kWrongId);
  EXPECT_EQ(dp::unpack_feedback(0, f, out), dp::CodecStatus::kInvalidNodeId);
  f.len = 7;
  EXPECT_EQ(dp::unpack_feedback(2, f, out), dp::CodecStatus::kWrongLength);
  EXPECT_EQ(dp::encode_feedback(128, dp::Feedback{}, tx, f), dp::CodecStatus::kInvalidNodeId);
}

TEST(DriveStatus, RoundTripsOverRangesAndExtremes) {
  const uint16_t words[] = {0x0000, 0x0237, 0x0218, 0xFFFF, 0x8000};
  const int8_t modes[] = {-128, -1, 0, 10, 127};
  const uint16_t errors[] = {0x0000, 0x8611, 0x2310, 0xFFFF};
  dp::E2ESender tx;
  for (uint16_t w : words)
    for (int8_t m : modes)
      for (uint16_t e : errors) {
        dp::Frame f;
        ASSERT_EQ(dp::encode_drive_status(5, dp::DriveStatus{w, m, e}, tx, f),
                  dp::CodecStatus::kOk);
        EXPECT_EQ(f.id, 0x285u);
        EXPECT_EQ(f.len, 7);
        dp::DriveStatus out;
        ASSERT_EQ(dp::unpack_drive_status(5, f, out), dp::CodecStatus::kOk);
        EXPECT_EQ(out.statusword, w);
        EXPECT_EQ(out.mode_display, m);
        EXPECT_EQ(out.error_code, e);
      }
}

TEST(Command, RoundTripsBothSetpointKindsOverRangesAndExtremes) {
  const int16_t setpoints[] = {0, 1, -1, 32767, -32767, 10000, -10000};
  const uint16_t words[] = {0x0000, 0x0006, 0x0007, 0x000F, 0x0080, 0xFFFF};
  for (uint8_t node = 1; node <= 6; ++node) {
    dp::E2ESender tx;
    for (auto kind : {dp::SetpointKind::kVoltage, dp::SetpointKind::kTorque})
      for (int16_t sp : setpoints)
        for (uint16_t w : words) {
          dp::Frame f;
          ASSERT_EQ(dp::encode_command(node, dp::Command{w, kind, sp}, tx, f),
                    dp::CodecStatus::kOk);
          EXPECT_EQ(f.id, 0x200u + node);
          EXPECT_EQ(f.len, 6);
          dp::Command out;
          ASSERT_EQ(dp::unpack_command(node, f, out), dp::CodecStatus::kOk);
          EXPECT_EQ(out.kind, kind);
          EXPECT_EQ(out.setpoint_raw, sp);
          EXPECT_EQ(out.controlword, w);
        }
  }
}

TEST(Command, MostNegativeSetpointSaturatesAndIsRejectedOnReceive) {
  dp::E2ESender tx;
  dp::Frame f;
  dp::encode_command(1, dp::Command{0x000F, dp::SetpointKind::kVoltage, INT16_MIN}, tx, f);
  dp::Command out;
  ASSERT_EQ(dp::unpack_command(1, f, out), dp::CodecStatus::kOk);
  EXPECT_EQ(out.setpoint_raw, -32767);
  // A raw 0x8000 on the bus is outside the defined range: rejected, not wrapped.
  f.data[4] = 0x00;
  f.data[5] = 0x80;
  EXPECT_EQ(dp::unpack_command(1, f, out), dp::CodecStatus::kInvalidField);
}

TEST(Command, UndefinedSetpointKindIsRejected) {
  dp::E2ESender tx;
  dp::Frame f;
  dp::encode_command(1, dp::Command{}, tx, f);
  f.data[1] = static_cast<uint8_t>((f.data[1] & 0x0F) | 0x20);
  dp::Command out;
  EXPECT_EQ(dp::unpack_command(1, f, out), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(dp::encode_command(1, dp::Command{0, static_cast<dp::SetpointKind>(3), 0}, tx, f),
            dp::CodecStatus::kInvalidField);
}

TEST(Command, SetpointKindMustMatchTheModeOfOperation) {
  EXPECT_TRUE(dp::setpoint_matches_mode(dp::SetpointKind::kVoltage, -1));
  EXPECT_TRUE(dp::setpoint_matches_mode(dp::SetpointKind::kTorque, 10));
  EXPECT_FALSE(dp::setpoint_matches_mode(dp::SetpointKind::kVoltage, 10));
  EXPECT_FALSE(dp::setpoint_matches_mode(dp::SetpointKind::kTorque, -1));
  EXPECT_FALSE(dp::setpoint_matches_mode(dp::SetpointKind::kTorque, 0));
}

TEST(Command, ReceiveDeliversOnlyCheckedFrames) {
  dp::E2ESender tx;
  const auto cfg = dp::command_checker_config(3);
  dp::E2ECheckerState st;
  dp::Command out{0x1234, dp::SetpointKind::kTorque, 77};
  dp::Frame f;
  dp::encode_command(3, dp::Command{0x0F, dp::SetpointKind::kVoltage, 1500}, tx, f);
  EXPECT_EQ(dp::receive_command(3, cfg, st, f, out).e2e, dp::E2EStatus::kInitial);
  EXPECT_EQ(out.controlword, 0x1234);
  EXPECT_EQ(dp::receive_command(3, cfg, st, f, out).e2e, dp::E2EStatus::kRepeated);
  EXPECT_EQ(out.controlword, 0x1234);
  dp::encode_command(3, dp::Command{0x0F, dp::SetpointKind::kVoltage, 1501}, tx, f);
  const auto r = dp::receive_command(3, cfg, st, f, out);
  EXPECT_EQ(r.status, dp::CodecStatus::kOk);
  EXPECT_EQ(out.setpoint_raw, 1501);
  EXPECT_EQ(out.controlword, 0x0F);
}

TEST(Scaling, VoltageRoundsToMillivoltsAndSaturates) {
  EXPECT_EQ(dp::voltage_to_raw(1.2344f).raw, 1234);
  EXPECT_EQ(dp::voltage_to_raw(-1.2346f).raw, -1235);
  EXPECT_EQ(dp::voltage_to_raw(32.767f).status, dp::ScaleStatus::kOk);
  const auto hi = dp::voltage_to_raw(40.0f);
  EXPECT_EQ(hi.raw, 32767);
  EXPECT_EQ(hi.status, dp::ScaleStatus::kSaturated);
  const auto lo = dp::voltage_to_raw(-1e30f);
  EXPECT_EQ(lo.raw, -32767);
  EXPECT_EQ(lo.status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(dp::voltage_to_raw(std::numeric_limits<float>::infinity()).raw, 32767);
  const auto nan = dp::voltage_to_raw(std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(nan.status, dp::ScaleStatus::kNotANumber);
  EXPECT_EQ(nan.raw, 0);
  EXPECT_FLOAT_EQ(dp::voltage_from_raw(-32767), -32.767f);
}

// 0x2012: the setpoint LSB is configurable (uV per LSB); the default keeps the 1 mV scale.
TEST(Scaling, VoltageResolutionScalesSetpointBothWays) {
  // 20 mV per LSB: 600 V is 30000 LSB, the range is +-655.34 V.
  EXPECT_EQ(dp::voltage_to_raw(600.0f, 20000).raw, 30000);
  EXPECT_EQ(dp::voltage_to_raw(-600.0f, 20000).raw, -30000);
  EXPECT_EQ(dp::voltage_to_raw(0.0299f, 20000).raw, 1);  // rounds to the nearest 20 mV
  const auto hi = dp::voltage_to_raw(700.0f, 20000);
  EXPECT_EQ(hi.raw, 32767);
  EXPECT_EQ(hi.status, dp::ScaleStatus::kSaturated);
  EXPECT_FLOAT_EQ(dp::voltage_from_raw(30000, 20000), 600.0f);
  EXPECT_FLOAT_EQ(dp::voltage_from_raw(-32767, 20000), -655.34f);
  // 1 uV per LSB: +-32.767 mV.
  EXPECT_EQ(dp::voltage_to_raw(0.001f, 1).raw, 1000);
  EXPECT_FLOAT_EQ(dp::voltage_from_raw(1000, 1), 0.001f);
  // 100000 uV (the coarsest): 0.1 V per LSB.
  EXPECT_EQ(dp::voltage_to_raw(3276.7f, 100000).raw, 32767);
  // The explicit default equals the implicit one, value for value.
  for (int raw = -32767; raw <= 32767; raw += 97) {
    const auto r = static_cast<int16_t>(raw);
    EXPECT_EQ(dp::voltage_from_raw(r, 1000), dp::voltage_from_raw(r));
    const float v = dp::voltage_from_raw(r);
    EXPECT_EQ(dp::voltage_to_raw(v, 1000).raw, dp::voltage_to_raw(v).raw);
    EXPECT_EQ(dp::voltage_to_raw(v).raw, raw);
  }
}

TEST(Scaling, VoltageResolutionOutsideItsRangeIsNeverSent) {
  for (uint32_t lsb : {0u, 100001u, 0xFFFFFFFFu}) {
    const auto r = dp::voltage_to_raw(1.0f, lsb);
    EXPECT_EQ(r.status, dp::ScaleStatus::kNotANumber) << lsb;
    EXPECT_EQ(r.raw, 0);
    EXPECT_EQ(dp::voltage_from_raw(1000, lsb), 0.0f) << lsb;
  }
  EXPECT_TRUE(dp::voltage_lsb_valid(1));
  EXPECT_TRUE(dp::voltage_lsb_valid(100000));
}

TEST(Scaling, VelocityUsesOneSixtyFourthCountPerMillisecond) {
  EXPECT_EQ(dp::velocity_to_raw(15.625f).raw, 1);
  EXPECT_EQ(dp::velocity_to_raw(-1000.0f).raw, -64);  // 1 count/ms
  EXPECT_EQ(dp::velocity_to_raw(511984.375f).raw, 32767);
  EXPECT_EQ(dp::velocity_to_raw(1e7f).status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(dp::velocity_to_raw(-1e7f).raw, -32767);
  EXPECT_EQ(dp::velocity_to_raw(std::nanf("")).status, dp::ScaleStatus::kNotANumber);
  EXPECT_FLOAT_EQ(dp::velocity_from_raw(-64), -1000.0f);
}

TEST(Scaling, TorqueIsPerMilleOfRatedTorqueAndRejectsABadRating) {
  EXPECT_EQ(dp::torque_to_raw(0.5f, 2.0f).raw, 250);
  EXPECT_EQ(dp::torque_to_raw(-100.0f, 2.0f).raw, -32767);
  EXPECT_EQ(dp::torque_to_raw(-100.0f, 2.0f).status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(dp::torque_to_raw(1.0f, 0.0f).status, dp::ScaleStatus::kNotANumber);
  EXPECT_EQ(dp::torque_to_raw(1.0f, -1.0f).status, dp::ScaleStatus::kNotANumber);
  EXPECT_EQ(dp::torque_to_raw(std::nanf(""), 1.0f).status, dp::ScaleStatus::kNotANumber);
}

TEST(Scaling, PositionSaturatesAtTheInt32Range) {
  EXPECT_EQ(dp::position_to_raw(1e12).raw, INT32_MAX);
  EXPECT_EQ(dp::position_to_raw(1e12).status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(dp::position_to_raw(-1e12).raw, INT32_MIN);
  EXPECT_EQ(dp::position_to_raw(2147483647.4).raw, INT32_MAX);
  EXPECT_EQ(dp::position_to_raw(-2.5).raw, -3);
  EXPECT_EQ(dp::position_to_raw(2.4).raw, 2);
  EXPECT_EQ(dp::position_to_raw(std::nan("")).status, dp::ScaleStatus::kNotANumber);
}

TEST(CobId, PredefinedConnectionSetAndSplit) {
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kEmcy, 1), 0x081u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kTpdo1, 6), 0x186u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kRpdo1, 6), 0x206u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kTpdo2, 6), 0x286u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kSdoTx, 127), 0x5FFu);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kSdoRx, 1), 0x601u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kHeartbeat, 0x41), 0x741u);
  EXPECT_EQ(dp::cob_id(dp::FunctionCode::kTpdo1, 0), 0u);
  dp::CobIdParts p;
  ASSERT_TRUE(dp::split_cob_id(0x2A5, p));
  EXPECT_EQ(p.function, dp::FunctionCode::kTpdo2);
  EXPECT_EQ(p.node_id, 0x25);
  EXPECT_FALSE(dp::split_cob_id(0x080, p));  // SYNC
  EXPECT_FALSE(dp::split_cob_id(0x000, p));  // NMT
  EXPECT_FALSE(dp::split_cob_id(0x481, p));  // base 0x480 (TPDO4): not used by this profile
  EXPECT_FALSE(dp::split_cob_id(0x800, p));
}
