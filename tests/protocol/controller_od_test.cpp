// The joint controller's object dictionary through its SDO server: every object readable with
// its default (node-relative COB-IDs), the writes the state forbids refused with 0x08000022,
// RPDO-only objects refused with 0x08000020, value sets and cross-object rules with their
// abort codes, and the drive's server unchanged (state rules only in the new overload).
#include <gtest/gtest.h>

#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/object_dictionary.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dp = dservo::protocol;
namespace sdo = dservo::protocol::sdo;
namespace od = dservo::protocol::od;
namespace cod = dservo::protocol::controller_od;

namespace {

struct Server {
  uint8_t node = 0x44;
  cod::Store store;
  od::DeviceState state = od::DeviceState::kPreOperational;
  int written = -2;
  Server() { cod::reset_to_defaults(store, node); }
  sdo::Message ask(const sdo::Message& req) {
    dp::Frame rq, rs;
    EXPECT_TRUE(sdo::encode_request(node, req, rq));
    EXPECT_TRUE(sdo::serve(node, cod::table(), store.values.data(), state, rq, rs, &written));
    EXPECT_EQ(rs.id, 0x580u + node);
    sdo::Message m;
    EXPECT_EQ(sdo::decode_response(node, rs, m), sdo::DecodeStatus::kOk);
    return m;
  }
  sdo::Message read(uint16_t i, uint8_t s) { return ask({sdo::Kind::kUploadRequest, i, s, 0, 0}); }
  uint32_t write(uint16_t i, uint8_t s, uint8_t size, uint32_t v) {
    const auto m = ask({sdo::Kind::kDownloadRequest, i, s, size, v});
    return m.kind == sdo::Kind::kAbort ? m.data : 0u;
  }
};

}  // namespace

TEST(ControllerOd, EveryObjectReadsItsDefaultAndCobIdsFollowTheNode) {
  Server s;
  for (const od::Entry& e : cod::entries()) {
    const auto m = s.read(e.index, e.subindex);
    ASSERT_EQ(m.kind, sdo::Kind::kUploadResponse) << std::hex << e.index << "." << int(e.subindex);
    EXPECT_EQ(m.size, od::size_bytes(e.type));
    EXPECT_EQ(od::value_from_raw(e.type, m.data), od::default_for_node(e, s.node))
        << std::hex << e.index;
  }
  EXPECT_EQ(s.read(0x1400, 1).data, 0x244u);
  EXPECT_EQ(s.read(0x1403, 1).data, 0x544u);
  EXPECT_EQ(s.read(0x1800, 1).data, 0x1C4u);
  EXPECT_EQ(s.read(0x1801, 1).data, 0x2C4u);
  EXPECT_EQ(s.read(0x1800, 6).data, 0x44u);  // own slot: SYNC start value = node id
  EXPECT_EQ(s.read(0x1016, 1).data, 0x007F00FAu);
  EXPECT_EQ(s.read(0x6502, 0).data, 0x81u);
  EXPECT_EQ(s.read(0x1234, 0).data, sdo::abort_code::kObjectDoesNotExist);
  EXPECT_EQ(s.read(0x1800, 3).data, sdo::abort_code::kSubindexDoesNotExist);
}

TEST(ControllerOd, WritesThatWouldChangeAMovingJointAreRefusedByState) {
  Server s;
  struct W {
    uint16_t index;
    uint8_t sub, size;
    uint32_t value;
  };
  // Scales, periods, supervision and heartbeats: writable at standstill, not in motion.
  const W standstill_only[] = {
      {0x60C2, 1, 1, 2}, {0x1017, 0, 2, 50}, {0x1016, 1, 4, 0x007F0064}, {0x2104, 0, 4, 1000},
      {0x6065, 0, 4, 5000}, {0x6066, 0, 2, 20}, {0x2103, 0, 1, 5}, {0x605A, 0, 2, 2},
      {0x605E, 0, 2, 1}, {0x607D, 2, 4, 30000000}, {0x6085, 0, 4, 10000}, {0x1800, 2, 1, 3},
      {0x210A, 0, 4, 100000}, {0x1029, 1, 1, 1}};
  s.state = od::DeviceState::kMotion;
  for (const W& w : standstill_only) {
    const int64_t before = cod::value_or(s.store, w.index, w.sub, -99);
    EXPECT_EQ(s.write(w.index, w.sub, w.size, w.value), sdo::abort_code::kDeviceState)
        << std::hex << w.index;
    EXPECT_EQ(cod::value_or(s.store, w.index, w.sub, -99), before);
    EXPECT_EQ(s.written, -1);
  }
  s.state = od::DeviceState::kOperational;
  for (const W& w : standstill_only) {
    EXPECT_EQ(s.write(w.index, w.sub, w.size, w.value), 0u) << std::hex << w.index;
    EXPECT_EQ(cod::value_or(s.store, w.index, w.sub, -99), static_cast<int64_t>(w.value));
    EXPECT_GE(s.written, 0);
  }
  // Profile parameters for the next set-point: writable in motion.
  s.state = od::DeviceState::kMotion;
  EXPECT_EQ(s.write(0x6081, 0, 4, 2000000), 0u);
  EXPECT_EQ(s.write(0x6086, 0, 2, 0), 0u);
  EXPECT_EQ(s.write(0x6067, 0, 4, 100), 0u);
  // The SYNC overflow only in pre-operational.
  s.state = od::DeviceState::kOperational;
  EXPECT_EQ(s.write(0x1019, 0, 1, 120), sdo::abort_code::kDeviceState);
  s.state = od::DeviceState::kPreOperational;
  EXPECT_EQ(s.write(0x1019, 0, 1, 120), 0u);
}

TEST(ControllerOd, ProcessDataIsWrittenOnlyByItsRpdo) {
  Server s;
  s.state = od::DeviceState::kOperational;
  for (uint16_t idx : {uint16_t{0x6040}, uint16_t{0x607A}, uint16_t{0x60B1}, uint16_t{0x60B2},
                       uint16_t{0x6060}, uint16_t{0x2100}, uint16_t{0x2101}, uint16_t{0x2102}}) {
    bool exists = false;
    const int at = od::find_entry(cod::table(), idx, 0, &exists);
    ASSERT_GE(at, 0) << std::hex << idx;
    const uint8_t size = od::size_bytes(cod::entries()[static_cast<std::size_t>(at)].type);
    EXPECT_EQ(s.write(idx, 0, size, 1), sdo::abort_code::kCannotStore) << std::hex << idx;
  }
  EXPECT_EQ(s.write(0x6041, 0, 2, 1), sdo::abort_code::kReadOnly);
  EXPECT_EQ(s.write(0x1600, 1, 4, 0), sdo::abort_code::kReadOnly);  // fixed mapping
  EXPECT_EQ(s.read(0x6040, 0).kind, sdo::Kind::kUploadResponse);
}

TEST(ControllerOd, ValueSetsAndCrossObjectRulesHaveTheirAbortCodes) {
  Server s;
  EXPECT_EQ(s.write(0x605A, 0, 2, 3), sdo::abort_code::kValueRange);  // current limit: no
  EXPECT_EQ(s.write(0x605A, 0, 2, 7), sdo::abort_code::kValueTooHigh);
  EXPECT_EQ(s.write(0x605A, 0, 2, 5), 0u);
  EXPECT_EQ(s.write(0x6086, 0, 2, 0xFFFE), sdo::abort_code::kValueTooLow);  // -2
  EXPECT_EQ(s.write(0x60C2, 1, 1, 7), sdo::abort_code::kParameterIncompatible);  // 240 % 7
  EXPECT_EQ(s.write(0x60C2, 1, 1, 8), 0u);
  EXPECT_EQ(s.write(0x1800, 2, 1, 7), sdo::abort_code::kParameterIncompatible);
  EXPECT_EQ(s.write(0x1800, 2, 1, 4), 0u);
  // 0x1019 must keep dividing by both periods (8 and 4 now): 100 does not, 120 does.
  EXPECT_EQ(s.write(0x1019, 0, 1, 100), sdo::abort_code::kParameterIncompatible);
  EXPECT_EQ(s.write(0x1019, 0, 1, 120), 0u);
  EXPECT_EQ(s.write(0x1800, 6, 1, 121), sdo::abort_code::kParameterIncompatible);  // > O
  // The knot window 0x2109 x 0x60C2 sub 1 (3 knots x 8 cycles now) stays shorter than one
  // counter period 0x1019: 24 divides by both periods but equals the window, 48 is longer (the
  // SYNC start value first moved below both).
  EXPECT_EQ(s.write(0x1800, 6, 1, 4), 0u);
  EXPECT_EQ(s.write(0x1019, 0, 1, 24), sdo::abort_code::kParameterIncompatible);
  EXPECT_EQ(s.write(0x1019, 0, 1, 48), 0u);
  EXPECT_EQ(s.write(0x1019, 0, 1, 120), 0u);
  EXPECT_EQ(s.write(0x60C2, 1, 1, 40), sdo::abort_code::kParameterIncompatible);  // 3 x 40 = 120
  EXPECT_EQ(s.write(0x60C2, 1, 1, 30), 0u);                                       // 3 x 30 = 90
  EXPECT_EQ(s.write(0x607D, 1, 4, 32000000), sdo::abort_code::kMaxLessThanMin);
  EXPECT_EQ(s.write(0x607D, 2, 4, static_cast<uint32_t>(-32000000)), sdo::abort_code::kMaxLessThanMin);
  EXPECT_EQ(s.write(0x607D, 1, 4, static_cast<uint32_t>(-1000)), 0u);
  EXPECT_EQ(s.write(0x2103, 0, 1, 13), sdo::abort_code::kValueTooHigh);
  EXPECT_EQ(s.write(0x2104, 0, 4, 0), sdo::abort_code::kValueTooLow);
  EXPECT_EQ(s.write(0x1017, 0, 4, 5), sdo::abort_code::kLengthTooHigh);
}

TEST(ControllerOd, DeviceStateFollowsNmtAndCia402) {
  using dp::cia402::State;
  using dp::nmt::NodeState;
  EXPECT_EQ(cod::device_state(NodeState::kPreOperational, State::kSwitchOnDisabled),
            od::DeviceState::kPreOperational);
  EXPECT_EQ(cod::device_state(NodeState::kOperational, State::kSwitchedOn),
            od::DeviceState::kOperational);
  EXPECT_EQ(cod::device_state(NodeState::kOperational, State::kOperationEnabled),
            od::DeviceState::kMotion);
  EXPECT_EQ(cod::device_state(NodeState::kPreOperational, State::kQuickStopActive),
            od::DeviceState::kMotion);
  EXPECT_EQ(cod::device_state(NodeState::kStopped, State::kFaultReactionActive),
            od::DeviceState::kMotion);
}

TEST(DriveOd, TheHistoricServerIgnoresStateAndTheNewOneAppliesIt) {
  od::Store store;
  od::reset_to_defaults(store);
  dp::Frame rq, rs;
  ASSERT_TRUE(sdo::encode_request(3, {sdo::Kind::kDownloadRequest, 0x2012, 0, 4, 20000}, rq));
  ASSERT_TRUE(sdo::serve(3, store, od::DeviceState::kMotion, rq, rs));
  sdo::Message m;
  ASSERT_EQ(sdo::decode_response(3, rs, m), sdo::DecodeStatus::kOk);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, sdo::abort_code::kDeviceState);
  ASSERT_TRUE(sdo::serve(3, store, rq, rs));  // unchanged behaviour of the drive today
  ASSERT_EQ(sdo::decode_response(3, rs, m), sdo::DecodeStatus::kOk);
  EXPECT_EQ(m.kind, sdo::Kind::kDownloadResponse);
  int64_t v = 0;
  ASSERT_TRUE(od::get(store, 0x2012, 0, v));
  EXPECT_EQ(v, 20000);
  // The drive's mode rule through the generic server: 0x06090030.
  ASSERT_TRUE(sdo::encode_request(3, {sdo::Kind::kDownloadRequest, 0x6060, 0, 1, 5}, rq));
  ASSERT_TRUE(sdo::serve(3, store, od::DeviceState::kPreOperational, rq, rs));
  ASSERT_EQ(sdo::decode_response(3, rs, m), sdo::DecodeStatus::kOk);
  EXPECT_EQ(m.data, sdo::abort_code::kValueRange);
}
