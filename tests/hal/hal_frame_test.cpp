#include <gtest/gtest.h>

#include "dservo/hal/can.h"

namespace dservo::hal {
namespace {

CanFrame std_frame(std::uint32_t id, std::uint8_t len = 0) {
  CanFrame f;
  f.id = id;
  f.len = len;
  return f;
}

TEST(CanFrame, DlcAndLengthFollowIso11898) {
  EXPECT_EQ(can_dlc_to_len(8), 8);
  EXPECT_EQ(can_dlc_to_len(9), 12);
  EXPECT_EQ(can_dlc_to_len(15), 64);
  EXPECT_EQ(can_len_to_dlc(13), 10);  // 13 bytes need the 16-byte DLC
  EXPECT_EQ(can_len_to_dlc(64), 15);
  EXPECT_TRUE(can_len_valid(8, false));
  EXPECT_FALSE(can_len_valid(12, false));
  EXPECT_TRUE(can_len_valid(12, true));
  EXPECT_FALSE(can_len_valid(13, true));
  EXPECT_FALSE(can_len_valid(65, true));
}

TEST(CanFrame, CheckFrameRejectsWhatTheWireCannotCarry) {
  EXPECT_EQ(check_frame(std_frame(0x7ff, 8), false), Status::ok);
  EXPECT_EQ(check_frame(std_frame(0x800), false), Status::invalid_frame);
  CanFrame ext = std_frame(0x1fffffff);
  ext.flags = kCanFlagIde;
  EXPECT_EQ(check_frame(ext, false), Status::ok);
  ext.id = 0x20000000;
  EXPECT_EQ(check_frame(ext, false), Status::invalid_frame);
  CanFrame brs = std_frame(1);
  brs.flags = kCanFlagBrs;  // BRS without FDF
  EXPECT_EQ(check_frame(brs, true), Status::invalid_frame);
  CanFrame fd = std_frame(1, 64);
  fd.flags = kCanFlagFdf | kCanFlagBrs;
  EXPECT_EQ(check_frame(fd, true), Status::ok);
  EXPECT_EQ(check_frame(fd, false), Status::not_supported);
  fd.flags = kCanFlagFdf | kCanFlagRtr;
  fd.len = 0;
  EXPECT_EQ(check_frame(fd, true), Status::invalid_frame);
  CanFrame err = std_frame(kCanErrBusOff, 8);
  err.flags = kCanFlagErr;
  EXPECT_EQ(check_frame(err, true), Status::invalid_frame);
  CanFrame long_classic = std_frame(1, 9);
  EXPECT_EQ(check_frame(long_classic, true), Status::invalid_frame);
}

TEST(CanFilter, MatchesByMaskAndFormat) {
  const CanFilter f{0x120, 0x7f0, 0};
  EXPECT_TRUE(can_filter_matches(f, std_frame(0x12f)));
  EXPECT_FALSE(can_filter_matches(f, std_frame(0x130)));
  CanFrame ext = std_frame(0x120);
  ext.flags = kCanFlagIde;
  EXPECT_FALSE(can_filter_matches(f, ext)) << "a standard filter never matches extended ids";
  const CanFilter fe{0x120, 0x1ffffff0, kCanFilterIde};
  EXPECT_TRUE(can_filter_matches(fe, ext));
  EXPECT_FALSE(can_filter_matches(fe, std_frame(0x120)));
  const CanFilter all{0, 0, 0};
  EXPECT_TRUE(can_filter_matches(all, std_frame(0x555)));
}

TEST(CanFilterTable, EmptyAcceptsAllAndFullTableRefusesMore) {
  CanFilterTable t;
  EXPECT_TRUE(t.accepts(std_frame(0x123)));
  CanFrame err = std_frame(kCanErrCtrl, 8);
  err.flags = kCanFlagErr;
  EXPECT_FALSE(t.accepts(err)) << "error frames bypass the table, they never pass it";
  ASSERT_EQ(t.add(CanFilter{0x100, 0x7ff, 0}), Status::ok);
  EXPECT_TRUE(t.accepts(std_frame(0x100)));
  EXPECT_FALSE(t.accepts(std_frame(0x101)));
  EXPECT_EQ(t.add(CanFilter{0x800, 0x7ff, 0}), Status::invalid_argument);
  for (std::size_t i = 1; i < kCanMaxFilters; ++i) {
    ASSERT_EQ(t.add(CanFilter{static_cast<std::uint32_t>(i), 0x7ff, 0}), Status::ok);
  }
  EXPECT_EQ(t.add(CanFilter{0x200, 0x7ff, 0}), Status::no_space);
  EXPECT_EQ(t.size(), kCanMaxFilters);
}

CanFrame error_frame(std::uint32_t cls, std::uint8_t ctrl, std::uint8_t tec, std::uint8_t rec) {
  CanFrame f;
  f.flags = kCanFlagErr;
  f.id = cls;
  f.len = 8;
  f.data[1] = ctrl;
  f.data[6] = tec;
  f.data[7] = rec;
  return f;
}

TEST(CanErrorFrames, DecodeWarningPassiveBusOffAndRestart) {
  CanBusState state = CanBusState::error_active;
  CanErrorCounters c;
  apply_error_frame(error_frame(kCanErrCtrl | kCanErrCounters, kCanErrCtrlTxWarning, 97, 3), state,
                    c);
  EXPECT_EQ(state, CanBusState::error_warning);
  EXPECT_EQ(c.tx_errors, 97);
  EXPECT_EQ(c.rx_errors, 3);
  apply_error_frame(error_frame(kCanErrCtrl | kCanErrCounters, kCanErrCtrlRxPassive, 97, 130),
                    state, c);
  EXPECT_EQ(state, CanBusState::error_passive);
  EXPECT_EQ(c.rx_errors, 130);
  apply_error_frame(error_frame(kCanErrBusOff, 0, 0, 0), state, c);
  EXPECT_EQ(state, CanBusState::bus_off);
  apply_error_frame(error_frame(kCanErrRestarted, 0, 0, 0), state, c);
  EXPECT_EQ(state, CanBusState::error_active);
  apply_error_frame(error_frame(kCanErrCtrl, kCanErrCtrlRxOverflow, 0, 0), state, c);
  EXPECT_EQ(c.rx_dropped, 1u);
  EXPECT_EQ(c.error_frames, 5u);
  CanFrame data = std_frame(kCanErrBusOff, 8);  // a data frame with the same id: no effect
  apply_error_frame(data, state, c);
  EXPECT_EQ(state, CanBusState::error_active);
  EXPECT_EQ(c.error_frames, 5u);
}

TEST(HalStatus, EveryStatusAndStateHasAName) {
  EXPECT_STREQ(to_string(Status::timeout), "timeout");
  EXPECT_STREQ(to_string(Status::io_error), "i/o error");
  EXPECT_STREQ(to_string(CanBusState::bus_off), "bus-off");
}

}  // namespace
}  // namespace dservo::hal
