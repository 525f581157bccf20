// System bus frames: byte layouts written out by hand here (independent of the encoders), round
// trips over extremes, every single-bit flip detected, range and reserved-bit rejection, the
// receive path writing its output only when valid, scaling, the SYNC start rule and its
// horizon, slots, and the mapping in controller_od matching the encoders bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/system.hpp"

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;
namespace cod = dservo::protocol::controller_od;

namespace {

constexpr uint8_t kNode = 0x42;

uint8_t crc_of(const dp::Frame& f) {
  return dp::e2e_crc(dp::e2e_data_id(f.id), f);
}

}  // namespace

TEST(SystemFrames, CommandLayoutByteByByte) {
  dp::E2ESender tx;
  tx.counter = 9;
  dp::Frame f;
  ASSERT_EQ(sys::encode_command(kNode, {0x001F, 1, 200, 0xA}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x242u);
  EXPECT_EQ(f.len, 6);
  EXPECT_EQ(f.data[1], 0xA9);  // set-point id 0xA in the high nibble, counter 9
  EXPECT_EQ(f.data[2], 0x1F);
  EXPECT_EQ(f.data[3], 0x00);
  EXPECT_EQ(f.data[4], 0x01);
  EXPECT_EQ(f.data[5], 200);
  // CRC-8 SAE J1850 over Data ID 0xD242 (low, high) then bytes 1..5.
  const uint8_t in[] = {0x42, 0xD2, 0xA9, 0x1F, 0x00, 0x01, 200};
  EXPECT_EQ(f.data[0], dp::crc8_sae_j1850(in, sizeof in));
  EXPECT_EQ(tx.counter, 10);
}

TEST(SystemFrames, KnotAndStatusLayoutsByteByByte) {
  dp::E2ESender tx;
  dp::Frame f;
  ASSERT_EQ(sys::encode_knot_position(kNode, {0x5, -2, 0x1234}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x442u);
  EXPECT_EQ(f.data[1], 0x50);
  const uint8_t pos[] = {0xFE, 0xFF, 0xFF, 0xFF};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(f.data[2 + i], pos[i]);
  EXPECT_EQ(f.data[6], 0x34);
  EXPECT_EQ(f.data[7], 0x12);
  ASSERT_EQ(sys::encode_knot_velocity(kNode, {0xE, 1000000, -5}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x542u);
  EXPECT_EQ(f.data[1], 0xE1);
  EXPECT_EQ(f.data[2], 0x40);  // 1000000 = 0x000F4240
  EXPECT_EQ(f.data[3], 0x42);
  EXPECT_EQ(f.data[4], 0x0F);
  EXPECT_EQ(f.data[5], 0x00);
  EXPECT_EQ(f.data[6], 0xFB);
  EXPECT_EQ(f.data[7], 0xFF);
  ASSERT_EQ(sys::encode_status(kNode, {3, 0x1237, 8, -100, 0x11}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x1C2u);
  EXPECT_EQ(f.data[1], 0x32);
  EXPECT_EQ(f.data[2], 0x37);
  EXPECT_EQ(f.data[3], 0x12);
  EXPECT_EQ(f.data[4], 8);
  EXPECT_EQ(f.data[5], 0x9C);
  EXPECT_EQ(f.data[6], 0xFF);
  EXPECT_EQ(f.data[7], 0x11);
  ASSERT_EQ(sys::encode_setpoint(kNode, {7, 12345678, 1200}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x342u);
  EXPECT_EQ(f.data[1], 0x73);
  EXPECT_EQ(f.data[6], 0xB0);  // 1200 = 0x04B0
  EXPECT_EQ(f.data[7], 0x04);
  ASSERT_EQ(sys::encode_position(kNode, {9, -7, 0x8611}, tx, f), dp::CodecStatus::kOk);
  EXPECT_EQ(f.id, 0x2C2u);
  EXPECT_EQ(f.data[1], 0x94);
  EXPECT_EQ(f.data[6], 0x11);
  EXPECT_EQ(f.data[7], 0x86);
  EXPECT_EQ(f.data[0], crc_of(f));
}

TEST(SystemFrames, RoundTripsOverExtremes) {
  dp::E2ESender tx;
  dp::Frame f;
  for (int32_t p : {0, INT32_MAX, -INT32_MAX, 1, -1}) {
    for (int16_t t : {int16_t{0}, int16_t{32767}, int16_t{-32767}}) {
      sys::KnotPosition a{static_cast<uint8_t>(p & 0xF), p, t}, b{};
      ASSERT_EQ(sys::encode_knot_position(kNode, a, tx, f), dp::CodecStatus::kOk);
      ASSERT_EQ(sys::unpack_knot_position(kNode, f, b), dp::CodecStatus::kOk);
      EXPECT_EQ(b.position, p);
      EXPECT_EQ(b.torque_offset, t);
      EXPECT_EQ(b.tag_low, a.tag_low);
      sys::KnotVelocity va{15, p, t}, vb{};
      ASSERT_EQ(sys::encode_knot_velocity(kNode, va, tx, f), dp::CodecStatus::kOk);
      ASSERT_EQ(sys::unpack_knot_velocity(kNode, f, vb), dp::CodecStatus::kOk);
      EXPECT_EQ(vb.velocity, p);
      EXPECT_EQ(vb.acceleration, t);
      sys::Status sa{15, static_cast<uint16_t>(p), static_cast<int8_t>(t & 0x7F), t, 0xBF}, sb{};
      ASSERT_EQ(sys::encode_status(kNode, sa, tx, f), dp::CodecStatus::kOk);
      ASSERT_EQ(sys::unpack_status(kNode, f, sb), dp::CodecStatus::kOk);
      EXPECT_EQ(sb.statusword, sa.statusword);
      EXPECT_EQ(sb.following_error, t);
      EXPECT_EQ(sb.error_register, 0xBF);
      EXPECT_EQ(sb.gap_counter, 15);
    }
  }
  sys::Command c{0xFFFF, 8, 240, 15}, c2{};
  ASSERT_EQ(sys::encode_command(kNode, c, tx, f), dp::CodecStatus::kOk);
  ASSERT_EQ(sys::unpack_command(kNode, f, c2), dp::CodecStatus::kOk);
  EXPECT_EQ(c2.controlword, 0xFFFF);
  EXPECT_EQ(c2.mode, 8);
  EXPECT_EQ(c2.start_sync, 240);
  EXPECT_EQ(c2.setpoint_id, 15);
  sys::PositionReport r{15, INT32_MIN, 0xFFFF}, r2{};
  ASSERT_EQ(sys::encode_position(kNode, r, tx, f), dp::CodecStatus::kOk);
  ASSERT_EQ(sys::unpack_position(kNode, f, r2), dp::CodecStatus::kOk);
  EXPECT_EQ(r2.position_actual, INT32_MIN);  // an actual position uses the full int32 range
}

TEST(SystemFrames, EncodersRefuseOutOfRangeFields) {
  dp::E2ESender tx;
  dp::Frame f;
  EXPECT_EQ(sys::encode_command(kNode, {0, 2, 0, 0}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_command(kNode, {0, 1, 241, 0}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_command(kNode, {0, 1, 0, 16}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_setpoint(kNode, {0, INT32_MIN, 0}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_knot_position(kNode, {0, 0, INT16_MIN}, tx, f),
            dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_knot_velocity(kNode, {16, 0, 0}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_status(kNode, {0, 0, 0, 0, 0x40}, tx, f), dp::CodecStatus::kInvalidField);
  EXPECT_EQ(sys::encode_command(0, {}, tx, f), dp::CodecStatus::kInvalidNodeId);
  EXPECT_EQ(tx.counter, 0);  // nothing was sent
}

TEST(SystemFrames, ReceiveRejectsBadFramesAndWritesNothing) {
  dp::E2ESender tx;
  const auto cfg = sys::command_checker_config(kNode);
  dp::E2ECheckerState st;
  sys::e2e_expect_counter_zero(st);  // as after NMT Start: the first frame is delivered
  dp::Frame f;
  ASSERT_EQ(sys::encode_command(kNode, {0x000F, 1, 0, 3}, tx, f), dp::CodecStatus::kOk);
  sys::Command out{0x1111, 0, 0, 0};
  auto r = sys::receive_command(kNode, cfg, st, f, out);
  EXPECT_EQ(r.status, dp::CodecStatus::kOk);
  EXPECT_EQ(r.e2e, dp::E2EStatus::kOk);
  EXPECT_EQ(out.controlword, 0x000F);
  // Every single-bit flip of every byte is rejected, output untouched.
  ASSERT_EQ(sys::encode_command(kNode, {0x0006, 8, 17, 4}, tx, f), dp::CodecStatus::kOk);
  for (int byte = 0; byte < f.len; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      dp::Frame g = f;
      g.data[static_cast<std::size_t>(byte)] ^= static_cast<uint8_t>(1u << bit);
      dp::E2ECheckerState s2 = st;
      sys::Command o2{0x2222, 0, 0, 0};
      const auto rr = sys::receive_command(kNode, cfg, s2, g, o2);
      EXPECT_NE(rr.status, dp::CodecStatus::kOk) << byte << ":" << bit;
      EXPECT_EQ(o2.controlword, 0x2222);
    }
  }
  // A frame of another node's id: not this stream, checker untouched.
  dp::Frame other;
  dp::E2ESender tx2;
  ASSERT_EQ(sys::encode_command(0x43, {0, 1, 0, 0}, tx2, other), dp::CodecStatus::kOk);
  EXPECT_EQ(sys::receive_command(kNode, cfg, st, other, out).status, dp::CodecStatus::kWrongId);
  // Payload of node 0x43 under node 0x42's id: CRC fails (the Data ID differs).
  other.id = 0x242;
  EXPECT_EQ(sys::receive_command(kNode, cfg, st, other, out).e2e, dp::E2EStatus::kWrongCrc);
  // A CRC-good frame with an unsupported mode (made by hand): range check rejects it.
  dp::Frame bad = f;
  bad.data[4] = 3;
  bad.data[1] = static_cast<uint8_t>((bad.data[1] & 0xF0u) | ((st.last_counter + 1u) % 15u));
  bad.data[0] = crc_of(bad);
  sys::Command o3{0x3333, 0, 0, 0};
  EXPECT_EQ(sys::receive_command(kNode, cfg, st, bad, o3).status, dp::CodecStatus::kInvalidField);
  EXPECT_EQ(o3.controlword, 0x3333);
  // Reserved bit 6 of the error register in TPDO1, CRC good.
  dp::E2ESender ts;
  ASSERT_EQ(sys::encode_status(kNode, {0, 0x0237, 1, 0, 0}, ts, f), dp::CodecStatus::kOk);
  f.data[7] = 0x40;
  f.data[0] = crc_of(f);
  sys::Status so;
  EXPECT_EQ(sys::unpack_status(kNode, f, so), dp::CodecStatus::kInvalidField);
  // Wrong length.
  f.len = 7;
  EXPECT_EQ(sys::unpack_status(kNode, f, so), dp::CodecStatus::kWrongLength);
}

TEST(SystemFrames, MappingsInTheDictionaryDescribeTheEncodedBits) {
  // Each PDO's mapping (0x16xx, 0x1Axx) lays its fields in order from bit 0; encode a frame
  // whose every field holds a distinct value and read it back at the mapped bit offsets.
  auto field = [](const dp::Frame& f, unsigned at, unsigned bits) {
    uint64_t raw = 0;
    for (unsigned k = 0; k < bits; ++k) {
      const unsigned b = at + k;
      if ((static_cast<unsigned>(f.data[b / 8]) >> (b % 8)) & 1u) raw |= uint64_t{1} << k;
    }
    return raw;
  };
  dp::E2ESender tx;
  tx.counter = 11;
  struct Expect {
    uint16_t index;
    uint8_t sub;
    uint64_t value;
  };
  auto check = [&](const cod::PdoMapping& m, const dp::Frame& f, std::initializer_list<Expect> e) {
    EXPECT_EQ(m.total_bits, 8u * f.len) << std::hex << m.map_index;
    EXPECT_EQ(m.cob_base + kNode, f.id);
    unsigned at = 0;
    for (uint8_t i = 0; i < m.count; ++i) {
      const auto& mf = m.fields[i];
      bool found = false;
      for (const Expect& x : e) {
        if (x.index == mf.index && x.sub == mf.subindex) {
          found = true;
          EXPECT_EQ(field(f, at, mf.bits), x.value) << std::hex << mf.index << "." << int(mf.subindex);
        }
      }
      EXPECT_TRUE(found) << std::hex << mf.index;
      at += mf.bits;
    }
  };
  dp::Frame f;
  ASSERT_EQ(sys::encode_command(kNode, {0xBEEF, 8, 99, 6}, tx, f), dp::CodecStatus::kOk);
  check(cod::rpdo_mapping(0), f,
        {{0x2F10, 1, f.data[0]}, {0x2F10, 2, 11}, {0x2107, 1, 6}, {0x6040, 0, 0xBEEF},
         {0x6060, 0, 8}, {0x2101, 0, 99}});
  ASSERT_EQ(sys::encode_setpoint(kNode, {5, 0x01020304, 0xA0B0}, tx, f), dp::CodecStatus::kOk);
  check(cod::rpdo_mapping(1), f,
        {{0x2F11, 1, f.data[0]}, {0x2F11, 2, 12}, {0x2107, 2, 5}, {0x607A, 0, 0x01020304},
         {0x2100, 0, 0xA0B0}});
  ASSERT_EQ(sys::encode_knot_position(kNode, {9, 0x11223344, 0x0506}, tx, f), dp::CodecStatus::kOk);
  check(cod::rpdo_mapping(2), f,
        {{0x2F12, 1, f.data[0]}, {0x2F12, 2, 13}, {0x2108, 1, 9}, {0x607A, 0, 0x11223344},
         {0x60B2, 0, 0x0506}});
  ASSERT_EQ(sys::encode_knot_velocity(kNode, {4, 0x0A0B0C0D, 0x0708}, tx, f), dp::CodecStatus::kOk);
  check(cod::rpdo_mapping(3), f,
        {{0x2F13, 1, f.data[0]}, {0x2F13, 2, 14}, {0x2108, 2, 4}, {0x60B1, 0, 0x0A0B0C0D},
         {0x2102, 0, 0x0708}});
  ASSERT_EQ(sys::encode_status(kNode, {7, 0x4321, 1, 0x0102, 0x81}, tx, f), dp::CodecStatus::kOk);
  check(cod::tpdo_mapping(0), f,
        {{0x2F20, 1, f.data[0]}, {0x2F20, 2, 0}, {0x2106, 0, 7}, {0x6041, 0, 0x4321},
         {0x6061, 0, 1}, {0x2105, 0, 0x0102}, {0x1001, 0, 0x81}});
  ASSERT_EQ(sys::encode_position(kNode, {3, 0x55667788, 0x8130}, tx, f), dp::CodecStatus::kOk);
  check(cod::tpdo_mapping(1), f,
        {{0x2F21, 1, f.data[0]}, {0x2F21, 2, 1}, {0x2107, 3, 3}, {0x6064, 0, 0x55667788},
         {0x603F, 0, 0x8130}});
  // DLCs: RPDO1 is 6 bytes, every other PDO 8.
  EXPECT_EQ(cod::rpdo_mapping(0).total_bits, 48);
}

TEST(SystemScaling, RoundsSaturatesAndRefusesNaN) {
  EXPECT_EQ(sys::position_to_raw(1.23456789).raw, 12345679);
  EXPECT_EQ(sys::position_to_raw(-1.23456789).raw, -12345679);
  EXPECT_EQ(sys::position_to_raw(300.0).status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(sys::position_to_raw(-300.0).raw, -INT32_MAX);
  EXPECT_EQ(sys::position_to_raw(std::nan("")).status, dp::ScaleStatus::kNotANumber);
  EXPECT_EQ(sys::velocity_to_raw(1.9).raw, 1900000);
  EXPECT_EQ(sys::acceleration_to_raw(4.8).raw, 4800);
  EXPECT_EQ(sys::acceleration_to_raw(40.0).raw, 32767);
  EXPECT_EQ(sys::acceleration_to_raw(40.0).status, dp::ScaleStatus::kSaturated);
  EXPECT_EQ(sys::following_error_to_raw(0.1).raw, 32767);
  EXPECT_EQ(sys::following_error_to_raw(-2.5e-6).raw, -3);  // half away from zero
  EXPECT_EQ(sys::torque_offset_to_raw(12.345, 10000).raw, 1235);
  EXPECT_EQ(sys::torque_offset_to_raw(12.345, 0).status, dp::ScaleStatus::kNotANumber);
  EXPECT_NEAR(sys::torque_offset_from_raw(1235, 10000), 12.35, 1e-12);
  EXPECT_NEAR(sys::position_from_raw(12345679), 1.2345679, 1e-15);
  EXPECT_EQ(sys::torque_offset_from_raw(1, 2000000), 0.0);
}

TEST(SyncTimeBase, ForwardDistanceAndAddWrapAtTheOverflow) {
  EXPECT_EQ(sys::sync_forward(238, 2, 240), 4);
  EXPECT_EQ(sys::sync_forward(5, 5, 240), 0);
  EXPECT_EQ(sys::sync_forward(6, 5, 240), 239);
  EXPECT_EQ(sys::sync_add(239, 3, 240), 2);
  EXPECT_EQ(sys::sync_add(1, 240, 240), 1);
  EXPECT_EQ(sys::sync_forward(0, 5, 240), 240);  // counters are 1..O
  for (uint8_t a = 1; a <= 240; ++a) {
    for (uint32_t n : {0u, 1u, 17u, 119u, 239u}) {
      EXPECT_EQ(sys::sync_forward(a, sys::sync_add(a, n, 240), 240), n);
    }
  }
}

TEST(SyncTimeBase, StartRuleAcceptsTheFutureHalfAndRefusesALateStart) {
  // Accepted up to 119 cycles ahead (O = 240), refused once the start counter has passed.
  EXPECT_EQ(sys::start_rule(10, 0, 240).decision, sys::StartDecision::kAccepted);
  EXPECT_EQ(sys::start_rule(10, 0, 240).delay_cycles, 0);
  EXPECT_EQ(sys::start_rule(10, 10, 240).delay_cycles, 0);
  EXPECT_EQ(sys::start_rule(230, 5, 240).delay_cycles, 15);
  EXPECT_EQ(sys::start_rule(10, 129, 240).delay_cycles, 119);
  EXPECT_EQ(sys::start_rule(10, 130, 240).decision, sys::StartDecision::kLate);
  EXPECT_EQ(sys::start_rule(10, 9, 240).decision, sys::StartDecision::kLate);  // one cycle late
  EXPECT_EQ(sys::start_rule(10, 241, 240).decision, sys::StartDecision::kInvalid);
  EXPECT_EQ(sys::start_rule(10, 20, 16).decision, sys::StartDecision::kInvalid);
  // Three joints given one start counter, taking the command over at different SYNCs (the
  // frames went out in their slots over several cycles): all start at the same cycle.
  const uint8_t start = 7;
  std::set<unsigned> start_cycles;
  for (uint8_t taken : {uint8_t{238}, uint8_t{240}, uint8_t{3}}) {
    const auto r = sys::start_rule(taken, start, 240);
    ASSERT_EQ(r.decision, sys::StartDecision::kAccepted);
    start_cycles.insert(sys::sync_add(taken, r.delay_cycles, 240));
  }
  EXPECT_EQ(start_cycles.size(), 1u);
  EXPECT_EQ(*start_cycles.begin(), start);
}

TEST(Slots, OwnSlotFromTheStartValueAndTheSecondFrame) {
  int count = 0;
  for (uint8_t c = 1; c <= 240; ++c) {
    if (sys::own_slot(c, 6, 0x42)) {
      ++count;
      EXPECT_EQ((c - 0x42 + 240) % 6, 0);
    }
  }
  EXPECT_EQ(count, 40);
  // Consecutive node ids never share a slot while they are at most S.
  for (uint8_t c = 1; c <= 240; ++c) {
    int owners = 0;
    for (uint8_t n = 0x41; n <= 0x46; ++n) owners += sys::own_slot(c, 6, n) ? 1 : 0;
    EXPECT_EQ(owners, 1);
  }
  EXPECT_EQ(sys::second_slot_frame({true, true, true}), sys::SlotFrame::kEmcy);
  EXPECT_EQ(sys::second_slot_frame({false, true, true}), sys::SlotFrame::kSdoResponse);
  EXPECT_EQ(sys::second_slot_frame({false, false, true}), sys::SlotFrame::kHeartbeat);
  EXPECT_EQ(sys::second_slot_frame({}), sys::SlotFrame::kPositionReport);
}

TEST(Slots, KnotFramesAreSpreadEvenlyAndCompleteBeforeTheirSegment) {
  for (uint8_t n : {uint8_t{1}, uint8_t{3}, uint8_t{6}}) {
    for (uint8_t p : {uint8_t{1}, uint8_t{2}, uint8_t{4}, uint8_t{8}}) {
      int per_cycle[8] = {};
      for (uint8_t k = 0; k < n; ++k) {
        for (bool b : {false, true}) {
          const uint8_t off = sys::knot_frame_offset(k, b, n, p);
          ASSERT_LT(off, p);
          ++per_cycle[off];
          // Sent at tag - 2P + offset: at least one cycle before the SYNC tag - P.
          const uint8_t tag = 100;
          const uint8_t sent = sys::knot_send_counter(tag, k, b, n, p, 240);
          const uint8_t lead = sys::sync_forward(sent, static_cast<uint8_t>(tag - p), 240);
          EXPECT_GE(lead, 1) << int(n) << " " << int(p);
          EXPECT_LE(sys::sync_forward(sent, tag, 240), 3 * p);  // within the stream window
        }
      }
      const int most = (2 * n + p - 1) / p;
      for (int c = 0; c < p; ++c) EXPECT_LE(per_cycle[c], most) << int(n) << " " << int(p);
    }
  }
}
