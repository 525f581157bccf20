// Round trips over the whole range of every field of every frame: a frame a decoder accepts
// re-encodes to the same bytes (up to the bytes a frame leaves undefined, which the encoder
// writes as 0: firmware/protocol/README.md, "Reserved values"), and a frame it refuses is
// refused for a stated reason: a reserved value. Each field is swept over all its values with
// the others held; the accepted count is what the README says.
#include <gtest/gtest.h>

#include <cstdint>

#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dp = dservo::protocol;
namespace emcy = dp::emcy;
namespace nmt = dp::nmt;
namespace sdo = dp::sdo;

namespace {

dp::Frame frame(uint32_t id, uint8_t len) {
  dp::Frame f;
  f.id = id;
  f.len = len;
  return f;
}

// A protected frame with a correct CRC for its id (the encoders stamp the same one).
dp::Frame seal(dp::Frame f) {
  f.data[0] = dp::e2e_crc(dp::e2e_data_id(f.id), f);
  return f;
}

dp::E2ESender sender_for(const dp::Frame& f) {
  dp::E2ESender s;
  s.counter = static_cast<uint8_t>(f.data[1] & 0x0Fu);
  return s;
}

}  // namespace

TEST(RoundTrip, EmcyEveryErrorCodeRegisterAndManufacturerByte) {
  const auto check = [](const dp::Frame& f, bool expect_ok) {
    uint8_t node = 0;
    emcy::Emergency e;
    const bool ok = emcy::decode_emcy(f, node, e);
    EXPECT_EQ(ok, expect_ok) << std::hex << "register 0x" << int(f.data[2]);
    if (!ok) return;
    dp::Frame g;
    ASSERT_TRUE(emcy::encode_emcy(node, e, g));
    EXPECT_EQ(g, f);
  };
  dp::Frame f = frame(0x085, 8);
  for (uint32_t code = 0; code <= 0xFFFF; ++code) {
    dp::bytes::put_u16(f.data, 0, static_cast<uint16_t>(code));
    check(f, true);
  }
  int accepted = 0;
  for (uint32_t reg = 0; reg <= 0xFF; ++reg) {
    f.data[2] = static_cast<uint8_t>(reg);
    const bool reserved = (reg & emcy::reg::kReserved) != 0;
    check(f, !reserved);
    accepted += reserved ? 0 : 1;
  }
  EXPECT_EQ(accepted, 128);  // exactly the registers with bit 6 clear
  f.data[2] = 0x81;
  for (std::size_t byte = 3; byte < 8; ++byte) {
    for (uint32_t v = 0; v <= 0xFF; ++v) {
      f.data[byte] = static_cast<uint8_t>(v);
      check(f, true);
    }
  }
  for (uint32_t id = 0x081; id <= 0x0FF; ++id) {
    f.id = id;
    check(f, true);
  }
}

TEST(RoundTrip, FeedbackEveryVelocityStateFlagAndCounter) {
  dp::Frame f = frame(0x183, dp::kFeedbackLen);
  dp::bytes::put_u32(f.data, 2, 0x80000000u);  // INT32_MIN: the full position range is valid
  const auto check = [](const dp::Frame& unsealed, bool expect_ok) {
    const dp::Frame sf = seal(unsealed);
    dp::Feedback fb;
    const dp::CodecStatus st = dp::unpack_feedback(3, sf, fb);
    EXPECT_EQ(st, expect_ok ? dp::CodecStatus::kOk : dp::CodecStatus::kInvalidField);
    if (st != dp::CodecStatus::kOk) return;
    dp::E2ESender tx = sender_for(sf);
    dp::Frame g;
    ASSERT_EQ(dp::encode_feedback(3, fb, tx, g), dp::CodecStatus::kOk);
    EXPECT_EQ(g, sf);
  };
  int accepted = 0;
  for (uint32_t v = 0; v <= 0xFFFF; ++v) {
    dp::bytes::put_u16(f.data, 6, static_cast<uint16_t>(v));
    check(f, v != 0x8000u);
    accepted += v != 0x8000u ? 1 : 0;
  }
  EXPECT_EQ(accepted, 65535);
  for (uint32_t b1 = 0; b1 <= 0xFF; ++b1) {
    if ((b1 & 0x0Fu) == 0x0Fu) continue;  // counter 15 is never sent (the E2E check refuses it)
    f.data[1] = static_cast<uint8_t>(b1);
    check(f, true);
  }
  for (uint64_t p = 0; p <= 0xFFFFFFFFull; p += 0x10001ull) {
    dp::bytes::put_u32(f.data, 2, static_cast<uint32_t>(p));
    check(f, true);
  }
}

TEST(RoundTrip, DriveStatusEveryStatuswordModeAndErrorCode) {
  dp::Frame f = frame(0x282, dp::kDriveStatusLen);
  const auto check = [](const dp::Frame& unsealed, bool expect_ok) {
    const dp::Frame sf = seal(unsealed);
    dp::DriveStatus st;
    const dp::CodecStatus c = dp::unpack_drive_status(2, sf, st);
    EXPECT_EQ(c, expect_ok ? dp::CodecStatus::kOk : dp::CodecStatus::kInvalidField);
    if (c != dp::CodecStatus::kOk) return;
    dp::E2ESender tx = sender_for(sf);
    dp::Frame g;
    ASSERT_EQ(dp::encode_drive_status(2, st, tx, g), dp::CodecStatus::kOk);
    EXPECT_EQ(g, sf);
  };
  for (uint32_t w = 0; w <= 0xFFFF; ++w) {
    dp::bytes::put_u16(f.data, 2, static_cast<uint16_t>(w));
    check(f, true);
    dp::bytes::put_u16(f.data, 5, static_cast<uint16_t>(w));
    check(f, true);
  }
  for (uint32_t m = 0; m <= 0xFF; ++m) {
    f.data[4] = static_cast<uint8_t>(m);
    check(f, true);
  }
  int accepted = 0;
  for (uint32_t b1 = 0; b1 <= 0xFF; ++b1) {
    if ((b1 & 0x0Fu) == 0x0Fu) continue;
    f.data[1] = static_cast<uint8_t>(b1);
    const bool ok = (b1 & 0xF0u) == 0;  // bits 4..7 reserved
    check(f, ok);
    accepted += ok ? 1 : 0;
  }
  EXPECT_EQ(accepted, 15);
}

TEST(RoundTrip, CommandEveryControlwordKindAndSetpoint) {
  dp::Frame f = frame(0x204, dp::kCommandLen);
  const auto check = [](const dp::Frame& unsealed, bool expect_ok) {
    const dp::Frame sf = seal(unsealed);
    dp::Command c;
    const dp::CodecStatus st = dp::unpack_command(4, sf, c);
    EXPECT_EQ(st, expect_ok ? dp::CodecStatus::kOk : dp::CodecStatus::kInvalidField);
    if (st != dp::CodecStatus::kOk) return;
    dp::E2ESender tx = sender_for(sf);
    dp::Frame g;
    ASSERT_EQ(dp::encode_command(4, c, tx, g), dp::CodecStatus::kOk);
    EXPECT_EQ(g, sf);
  };
  for (uint32_t w = 0; w <= 0xFFFF; ++w) {
    dp::bytes::put_u16(f.data, 2, static_cast<uint16_t>(w));
    check(f, true);
  }
  for (uint32_t sp = 0; sp <= 0xFFFF; ++sp) {
    dp::bytes::put_u16(f.data, 4, static_cast<uint16_t>(sp));
    check(f, sp != 0x8000u);
  }
  int accepted = 0;
  for (uint32_t b1 = 0; b1 <= 0xFF; ++b1) {
    if ((b1 & 0x0Fu) == 0x0Fu) continue;
    f.data[1] = static_cast<uint8_t>(b1);
    const bool ok = (b1 >> 4) <= 1;  // kinds 0 (voltage) and 1 (torque)
    check(f, ok);
    accepted += ok ? 1 : 0;
  }
  EXPECT_EQ(accepted, 30);
}

TEST(RoundTrip, NmtEveryCommandByteAndNodeByte) {
  int accepted = 0;
  for (uint32_t cs = 0; cs <= 0xFF; ++cs) {
    for (uint32_t node = 0; node <= 0xFF; ++node) {
      dp::Frame f = frame(0x000, 2);
      f.data[0] = static_cast<uint8_t>(cs);
      f.data[1] = static_cast<uint8_t>(node);
      nmt::NmtRequest r;
      if (!nmt::decode_nmt(f, r)) continue;
      ++accepted;
      dp::Frame g;
      ASSERT_TRUE(nmt::encode_nmt(r, g));
      EXPECT_EQ(g, f);
    }
  }
  EXPECT_EQ(accepted, 5 * 128);  // five commands, node 0 (all) and 1..127
}

TEST(RoundTrip, SyncEveryLengthAndCounter) {
  int accepted = 0;
  for (uint8_t len = 0; len <= 8; ++len) {
    for (uint32_t c = 0; c <= 0xFF; ++c) {
      dp::Frame f = frame(0x080, len);
      f.data[0] = static_cast<uint8_t>(c);
      dp::sync::Sync s;
      if (!dp::sync::decode_sync(f, s)) continue;
      ++accepted;
      dp::Frame g;
      ASSERT_TRUE(dp::sync::encode_sync(s, g));
      EXPECT_EQ(g, f);
    }
  }
  EXPECT_EQ(accepted, 256 + 240);  // DLC 0 with any (unsent) byte, DLC 1 with 1..240
}

TEST(RoundTrip, HeartbeatEveryStateByte) {
  int accepted = 0;
  for (uint32_t b = 0; b <= 0xFF; ++b) {
    dp::Frame f = frame(0x705, 1);
    f.data[0] = static_cast<uint8_t>(b);
    nmt::Heartbeat hb;
    if (!nmt::decode_heartbeat(f, hb)) continue;
    ++accepted;
    dp::Frame g;
    ASSERT_TRUE(nmt::encode_heartbeat(hb.node_id, hb.state, g));
    EXPECT_EQ(g, f);
  }
  EXPECT_EQ(accepted, 4);  // boot-up, stopped, operational, pre-operational; bit 7 refused
}

namespace {
// The bytes a decoded SDO frame keeps (README "Reserved values"): the rest re-encode as 0.
dp::Frame sdo_defined_part(const dp::Frame& f, const sdo::Message& m) {
  dp::Frame g = f;
  const bool no_data = m.kind == sdo::Kind::kUploadRequest || m.kind == sdo::Kind::kDownloadResponse;
  const std::size_t keep = no_data ? 0 : (m.size == 0 ? 4 : m.size);
  for (std::size_t i = 4 + keep; i < 8; ++i) g.data[i] = 0;
  return g;
}
}  // namespace

TEST(RoundTrip, SdoEveryCommandSpecifierBothDirections) {
  const uint8_t data[4] = {0xA5, 0x5A, 0xC3, 0x3C};
  int requests = 0, responses = 0;
  for (uint32_t cs = 0; cs <= 0xFF; ++cs) {
    dp::Frame f = frame(0x607, 8);
    f.data[0] = static_cast<uint8_t>(cs);
    f.data[1] = 0x17;
    f.data[2] = 0x10;
    f.data[3] = 0x02;
    for (int i = 0; i < 4; ++i) f.data[4 + static_cast<std::size_t>(i)] = data[i];
    sdo::Message m;
    if (sdo::decode_request(7, f, m) == sdo::DecodeStatus::kOk) {
      ++requests;
      dp::Frame g;
      ASSERT_TRUE(sdo::encode_request(7, m, g)) << std::hex << cs;
      EXPECT_EQ(g, sdo_defined_part(f, m)) << std::hex << cs;
      sdo::Message again;
      ASSERT_EQ(sdo::decode_request(7, g, again), sdo::DecodeStatus::kOk);
      EXPECT_EQ(again.kind, m.kind);
      EXPECT_EQ(again.size, m.size);
      EXPECT_EQ(again.data, m.data);
    }
    f.id = 0x587;
    if (sdo::decode_response(7, f, m) == sdo::DecodeStatus::kOk) {
      ++responses;
      dp::Frame g;
      ASSERT_TRUE(sdo::encode_response(7, m, g)) << std::hex << cs;
      EXPECT_EQ(g, sdo_defined_part(f, m)) << std::hex << cs;
    }
  }
  // Requests: upload 0x40; downloads 0x22 (no size) and 0x23/27/2B/2F; abort 0x80.
  EXPECT_EQ(requests, 7);
  // Responses: upload 0x42 (no size) and 0x43/47/4B/4F; download response 0x60; abort 0x80.
  EXPECT_EQ(responses, 7);
}
