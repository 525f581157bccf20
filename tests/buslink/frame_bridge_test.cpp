// The one frame bridge and its acceptance rule, and the filter tables from cob_id
// (firmware/buslink/include/dservo/buslink/frame_bridge.hpp, filters.hpp).
#include "dservo/buslink/frame_bridge.hpp"

#include <gtest/gtest.h>

#include <string>

#include "dservo/buslink/filters.hpp"

namespace {

namespace bl = dservo::buslink;
namespace dp = dservo::protocol;
namespace hal = dservo::hal;

hal::CanFrame classic(uint32_t id, uint8_t len) {
  hal::CanFrame h;
  h.id = id;
  h.len = len;
  for (std::size_t i = 0; i < h.data.size(); ++i) h.data[i] = static_cast<uint8_t>(0xA0 + i);
  return h;
}

TEST(FrameBridge, AClassicBaseFormatDataFrameBecomesAProtocolFrame) {
  dp::Frame f;
  ASSERT_TRUE(bl::to_protocol(classic(0x181, 8), f));
  EXPECT_EQ(f.id, 0x181u);
  EXPECT_EQ(f.len, 8u);
  for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], 0xA0 + i);
  ASSERT_TRUE(bl::to_protocol(classic(0x7FF, 3), f));
  EXPECT_EQ(f.data[3], 0u) << "bytes beyond len are zero";
  ASSERT_TRUE(bl::to_protocol(classic(0x080, 0), f));
  EXPECT_EQ(f.len, 0u);
}

TEST(FrameBridge, AnythingElseIsRejectedCountedByReasonAndLeftUntouched) {
  struct Case {
    hal::CanFrame h;
    bl::FrameCheck why;
  };
  hal::CanFrame ext = classic(0x181, 8), rtr = classic(0x181, 0), fd = classic(0x181, 8),
                err = classic(0x004, 8), big = classic(0x800, 1), fd_long = classic(0x181, 12);
  ext.flags = hal::kCanFlagIde;
  rtr.flags = hal::kCanFlagRtr;
  fd.flags = hal::kCanFlagFdf;
  err.flags = hal::kCanFlagErr;
  fd_long.flags = 0;  // 12 bytes without the FD flag: not a classic frame either
  const Case cases[] = {{ext, bl::FrameCheck::kExtended}, {rtr, bl::FrameCheck::kRemote},
                        {fd, bl::FrameCheck::kFd},        {err, bl::FrameCheck::kError},
                        {big, bl::FrameCheck::kBadId},    {fd_long, bl::FrameCheck::kTooLong}};
  bl::FrameBridge bridge;
  for (const Case& c : cases) {
    EXPECT_EQ(bl::check_protocol_frame(c.h), c.why);
    dp::Frame f;
    f.id = 0x123;
    EXPECT_FALSE(bridge.to_protocol(c.h, f));
    EXPECT_EQ(f.id, 0x123u) << "untouched";
  }
  const bl::BridgeCounters& n = bridge.counters();
  EXPECT_EQ(n.rejected, 6u);
  EXPECT_EQ(n.extended, 1u);
  EXPECT_EQ(n.remote, 1u);
  EXPECT_EQ(n.fd, 1u);
  EXPECT_EQ(n.error, 1u);
  EXPECT_EQ(n.bad_id, 1u);
  EXPECT_EQ(n.too_long, 1u);
  dp::Frame f;
  EXPECT_TRUE(bridge.to_protocol(classic(0x181, 8), f));
  EXPECT_EQ(bridge.counters().rejected, 6u) << "a good frame is not counted";

  char line[256];
  ASSERT_GT(bl::describe(bridge.counters(), line, sizeof line), 0u);
  const std::string text = line;
  EXPECT_EQ(text.rfind("6 frames on the bus were not classic base-format data frames", 0), 0u)
      << text;
  EXPECT_NE(text.find("(extended 1, remote 1, fd 1, error 1, id > 0x7FF 1, longer than 8 1)"),
            std::string::npos)
      << text;
  EXPECT_EQ(bl::describe(bl::BridgeCounters{}, line, sizeof line), 0u) << "nothing to say";
  char tiny[8];
  EXPECT_EQ(bl::describe(bridge.counters(), tiny, sizeof tiny), 7u) << "cut, still terminated";
  EXPECT_EQ(std::string(tiny), "6 frame");
}

TEST(FrameBridge, ToHalCopiesAProtocolFrameAndRefusesWhatTheProtocolNeverMakes) {
  dp::Frame f;
  f.id = 0x201;
  f.len = 6;
  for (std::size_t i = 0; i < 6; ++i) f.data[i] = static_cast<uint8_t>(i + 1);
  hal::CanFrame h;
  ASSERT_TRUE(bl::to_hal(f, h));
  EXPECT_EQ(h.id, 0x201u);
  EXPECT_EQ(h.len, 6u);
  EXPECT_EQ(h.flags, 0u);
  EXPECT_EQ(h.data[5], 6u);
  EXPECT_EQ(h.data[6], 0u);
  dp::Frame back;
  ASSERT_TRUE(bl::to_protocol(h, back));
  EXPECT_EQ(back, f);
  dp::Frame bad = f;
  bad.id = 0x800;
  EXPECT_FALSE(bl::to_hal(bad, h));
  bad = f;
  bad.len = 9;
  EXPECT_FALSE(bl::to_hal(bad, h));
}

TEST(Filters, AControllerListensToTheBroadcastsAndItsOwnDriveOnly) {
  // CiA 301 predefined connection set, drive node 3.
  const bl::CobIdList l = bl::controller_listens_to(3);
  ASSERT_EQ(l.count, 7u);
  const uint32_t expected[] = {0x000, 0x080, 0x083, 0x183, 0x283, 0x583, 0x703};
  for (std::size_t i = 0; i < 7; ++i) EXPECT_EQ(l.ids[i], expected[i]) << i;

  hal::CanFilterTable t;
  ASSERT_EQ(bl::filter_table(l, t), hal::Status::ok);
  EXPECT_EQ(t.size(), 7u);
  for (uint32_t id : expected) EXPECT_TRUE(t.accepts(classic(id, 1))) << std::hex << id;
  for (uint32_t id : {0x184u, 0x203u, 0x603u, 0x743u, 0x081u}) {
    EXPECT_FALSE(t.accepts(classic(id, 1))) << std::hex << id;
  }
  hal::CanFrame ext = classic(0x183, 8);
  ext.flags = hal::kCanFlagIde;
  EXPECT_FALSE(t.accepts(ext)) << "base-format filters";
}

}  // namespace
