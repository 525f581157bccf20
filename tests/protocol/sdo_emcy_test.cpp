// Expedited SDO against the CiA 301 command specifiers and abort codes, served from the drive's
// object dictionary; EMCY frames and the error register.
#include <gtest/gtest.h>

#include <set>
#include <utility>

#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/object_dictionary.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dp = dservo::protocol;
namespace sdo = dservo::protocol::sdo;
namespace od = dservo::protocol::od;
namespace emcy = dservo::protocol::emcy;

namespace {

struct Server {
  uint8_t node = 2;
  od::Store store;
  Server() { od::reset_to_defaults(store); }

  sdo::Message ask(const sdo::Message& req) {
    dp::Frame rq, rs;
    EXPECT_TRUE(sdo::encode_request(node, req, rq));
    EXPECT_TRUE(sdo::serve(node, store, rq, rs));
    EXPECT_EQ(rs.id, 0x580u + node);
    sdo::Message m;
    EXPECT_EQ(sdo::decode_response(node, rs, m), sdo::DecodeStatus::kOk);
    return m;
  }
  sdo::Message read(uint16_t i, uint8_t s) { return ask({sdo::Kind::kUploadRequest, i, s, 0, 0}); }
  sdo::Message write(uint16_t i, uint8_t s, uint8_t size, uint32_t v) {
    return ask({sdo::Kind::kDownloadRequest, i, s, size, v});
  }
};

}  // namespace

TEST(Sdo, CommandSpecifierBytesAreThoseOfCiA301) {
  dp::Frame f;
  ASSERT_TRUE(sdo::encode_request(1, {sdo::Kind::kUploadRequest, 0x6041, 0, 0, 0}, f));
  EXPECT_EQ(f.id, 0x601u);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x40);
  EXPECT_EQ(f.data[1], 0x41);
  EXPECT_EQ(f.data[2], 0x60);
  const std::pair<uint8_t, uint8_t> dl[] = {{1, 0x2F}, {2, 0x2B}, {3, 0x27}, {4, 0x23}};
  for (auto [size, cs] : dl) {
    ASSERT_TRUE(sdo::encode_request(1, {sdo::Kind::kDownloadRequest, 0x1017, 0, size, 0}, f));
    EXPECT_EQ(f.data[0], cs);
  }
  const std::pair<uint8_t, uint8_t> ul[] = {{1, 0x4F}, {2, 0x4B}, {3, 0x47}, {4, 0x43}};
  for (auto [size, cs] : ul) {
    ASSERT_TRUE(sdo::encode_response(1, {sdo::Kind::kUploadResponse, 0x1017, 0, size, 0}, f));
    EXPECT_EQ(f.id, 0x581u);
    EXPECT_EQ(f.data[0], cs);
  }
  ASSERT_TRUE(sdo::encode_response(1, {sdo::Kind::kDownloadResponse, 0x1017, 0, 0, 0}, f));
  EXPECT_EQ(f.data[0], 0x60);
  ASSERT_TRUE(sdo::encode_response(1, {sdo::Kind::kAbort, 0x1234, 5, 0, 0x06020000}, f));
  EXPECT_EQ(f.data[0], 0x80);
  EXPECT_EQ(f.data[4], 0x00);
  EXPECT_EQ(f.data[5], 0x00);
  EXPECT_EQ(f.data[6], 0x02);
  EXPECT_EQ(f.data[7], 0x06);
  EXPECT_FALSE(sdo::encode_request(1, {sdo::Kind::kDownloadRequest, 0x1017, 0, 5, 0}, f));
}

TEST(Sdo, ReadsEveryObjectOfTheDictionaryWithItsSize) {
  Server s;
  for (const od::Entry& e : od::entries()) {
    const auto m = s.read(e.index, e.subindex);
    ASSERT_EQ(m.kind, sdo::Kind::kUploadResponse) << std::hex << e.index;
    EXPECT_EQ(m.size, od::size_bytes(e.type));
    EXPECT_EQ(od::value_from_raw(e.type, m.data), e.default_value) << std::hex << e.index;
  }
}

TEST(Sdo, DeviceTypeIsCiA402ServoDrive) {
  Server s;
  EXPECT_EQ(s.read(0x1000, 0).data, 0x00020192u);
}

TEST(Sdo, WriteThenReadBackSignedAndUnsigned) {
  Server s;
  EXPECT_EQ(s.write(0x1017, 0, 2, 250).kind, sdo::Kind::kDownloadResponse);
  EXPECT_EQ(s.read(0x1017, 0).data, 250u);
  EXPECT_EQ(s.write(0x2010, 0, 2, 0xFC18).kind, sdo::Kind::kDownloadResponse);  // -1000 mV
  int64_t v;
  ASSERT_TRUE(od::get(s.store, 0x2010, 0, v));
  EXPECT_EQ(v, -1000);
  EXPECT_EQ(s.write(0x6060, 0, 1, 10).kind, sdo::Kind::kDownloadResponse);
  EXPECT_EQ(s.write(0x6060, 0, 1, 0xFF).kind, sdo::Kind::kDownloadResponse);  // -1
  EXPECT_EQ(s.read(0x6060, 0).data, 0xFFu);
}

TEST(Sdo, VoltageResolutionObjectDefaultsToOneMillivoltAndChecksItsRange) {
  Server s;
  EXPECT_EQ(s.read(0x2012, 0).data, 1000u);
  EXPECT_EQ(s.read(0x2012, 0).size, 4);
  EXPECT_EQ(s.write(0x2012, 0, 4, 20000).kind, sdo::Kind::kDownloadResponse);
  int64_t v = 0;
  ASSERT_TRUE(od::get(s.store, 0x2012, 0, v));
  EXPECT_EQ(v, 20000);
  auto m = s.write(0x2012, 0, 4, 0);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x06090032u);  // too low
  m = s.write(0x2012, 0, 4, 100001);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x06090031u);  // too high
  m = s.write(0x2012, 0, 2, 500);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);  // an U32 object takes 4 bytes
  ASSERT_TRUE(od::get(s.store, 0x2012, 0, v));
  EXPECT_EQ(v, 20000);  // failed writes leave the value
  od::reset_to_defaults(s.store);
  ASSERT_TRUE(od::get(s.store, 0x2012, 0, v));
  EXPECT_EQ(v, 1000);
}

TEST(Sdo, AbortsUnknownObjectAndUnknownSubindex) {
  Server s;
  auto m = s.read(0x1234, 0);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x06020000u);
  EXPECT_EQ(m.index, 0x1234);
  m = s.read(0x1018, 9);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x06090011u);
  m = s.write(0x5FFF, 0, 4, 1);
  EXPECT_EQ(m.data, 0x06020000u);
}

TEST(Sdo, AbortsOutOfRangeValuesAndKeepsTheOldValue) {
  Server s;
  auto m = s.write(0x605A, 0, 2, 9);  // quick stop option code 0..8
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x06090031u);     // value too high
  m = s.write(0x605A, 0, 2, 0xFFFF);  // -1
  EXPECT_EQ(m.data, 0x06090032u);     // value too low
  m = s.write(0x6060, 0, 1, 3);       // profile velocity: inside -1..10 but not implemented
  EXPECT_EQ(m.data, 0x06090030u);
  m = s.write(0x2011, 0, 2, 40000);  // voltage limit above 32767 mV
  EXPECT_EQ(m.data, 0x06090031u);
  m = s.write(0x1019, 0, 1, 1);  // overflow value 1 is not allowed by CiA 301
  EXPECT_EQ(m.data, 0x06090030u);
  int64_t v;
  od::get(s.store, 0x605A, 0, v);
  EXPECT_EQ(v, 2);
  od::get(s.store, 0x6060, 0, v);
  EXPECT_EQ(v, -1);
}

TEST(Sdo, AbortsWritesToReadOnlyAndWrongSizes) {
  Server s;
  EXPECT_EQ(s.write(0x6041, 0, 2, 0x0237).data, 0x06010002u);
  EXPECT_EQ(s.write(0x1000, 0, 4, 0).data, 0x06010002u);    // CONST
  EXPECT_EQ(s.write(0x1017, 0, 4, 100).data, 0x06070012u);  // length too high
  EXPECT_EQ(s.write(0x1017, 0, 1, 100).data, 0x06070013u);  // length too low
}

TEST(Sdo, SegmentedTransferAndBadSpecifierAreAbortedWithInvalidCommand) {
  Server s;
  dp::Frame rq, rs;
  rq.id = 0x602;
  rq.len = 8;
  rq.data = {0x21, 0x17, 0x10, 0x00, 0x08, 0, 0, 0};  // initiate segmented download
  ASSERT_TRUE(sdo::serve(2, s.store, rq, rs));
  sdo::Message m;
  ASSERT_EQ(sdo::decode_response(2, rs, m), sdo::DecodeStatus::kOk);
  EXPECT_EQ(m.kind, sdo::Kind::kAbort);
  EXPECT_EQ(m.data, 0x05040001u);
  rq.data[0] = 0xE0;  // ccs 7: not defined
  ASSERT_TRUE(sdo::serve(2, s.store, rq, rs));
  sdo::decode_response(2, rs, m);
  EXPECT_EQ(m.data, 0x05040001u);
}

TEST(Sdo, ExpeditedWriteWithoutSizeUsesTheObjectSize) {
  Server s;
  dp::Frame rq, rs;
  rq.id = 0x602;
  rq.len = 8;
  rq.data = {0x22, 0x17, 0x10, 0x00, 0x2C, 0x01, 0xAA, 0xBB};  // e=1, s=0: 300 ms
  ASSERT_TRUE(sdo::serve(2, s.store, rq, rs));
  EXPECT_EQ(rs.data[0], 0x60);
  int64_t v;
  od::get(s.store, 0x1017, 0, v);
  EXPECT_EQ(v, 300);
}

TEST(Sdo, ServerIgnoresFramesForOtherNodesAndClientAborts) {
  Server s;
  dp::Frame rq, rs;
  ASSERT_TRUE(sdo::encode_request(3, {sdo::Kind::kUploadRequest, 0x1000, 0, 0, 0}, rq));
  EXPECT_FALSE(sdo::serve(2, s.store, rq, rs));
  ASSERT_TRUE(sdo::encode_request(2, {sdo::Kind::kAbort, 0x1000, 0, 0, 0x05040000}, rq));
  EXPECT_FALSE(sdo::serve(2, s.store, rq, rs));
}

TEST(ObjectDictionary, ContainsTheDriveObjectsOfThisProfile) {
  const std::pair<uint16_t, uint8_t> required[] = {
      {0x1000, 0}, {0x1001, 0}, {0x1017, 0}, {0x1018, 1}, {0x1018, 4}, {0x2010, 0},
      {0x2011, 0}, {0x6040, 0}, {0x6041, 0}, {0x6060, 0}, {0x6061, 0}, {0x6064, 0},
      {0x606C, 0}, {0x6071, 0}, {0x6072, 0}, {0x6073, 0}, {0x608F, 1}, {0x608F, 2}};
  for (auto [i, s] : required) EXPECT_GE(od::find_entry(i, s), 0) << std::hex << i;
  // The manufacturer voltage objects live in the manufacturer-specific area 0x2000..0x5FFF.
  EXPECT_GE(od::index::kTargetVoltage, 0x2000);
  EXPECT_LE(od::index::kVoltageLimit, 0x5FFF);
  std::set<std::pair<uint16_t, uint8_t>> seen;
  for (const auto& e : od::entries()) {
    EXPECT_TRUE(seen.insert({e.index, e.subindex}).second) << "duplicate " << std::hex << e.index;
    EXPECT_NE(e.name, nullptr);
  }
}

TEST(ObjectDictionary, DriveSideSetClampsToTheRange) {
  od::Store s;
  od::reset_to_defaults(s);
  ASSERT_TRUE(od::set(s, 0x2011, 0, 100000));
  int64_t v;
  od::get(s, 0x2011, 0, v);
  EXPECT_EQ(v, 32767);
  EXPECT_FALSE(od::set(s, 0x7000, 0, 1));
}

TEST(ObjectDictionary, RawConversionSignExtends) {
  EXPECT_EQ(od::value_from_raw(od::DataType::kInteger8, 0xFF), -1);
  EXPECT_EQ(od::value_from_raw(od::DataType::kInteger16, 0x8000), -32768);
  EXPECT_EQ(od::value_from_raw(od::DataType::kInteger32, 0x80000000u), INT32_MIN);
  EXPECT_EQ(od::value_from_raw(od::DataType::kUnsigned32, 0xFFFFFFFFu), 0xFFFFFFFFll);
  EXPECT_EQ(od::raw_from_value(od::DataType::kInteger16, -2), 0xFFFEu);
  EXPECT_EQ(od::raw_from_value(od::DataType::kInteger8, -128), 0x80u);
}

TEST(Emcy, FrameLayoutAndRoundTrip) {
  emcy::Emergency e;
  e.error_code = emcy::code::kFollowingError;
  e.error_register = emcy::error_register_bits(e.error_code);
  e.manufacturer = {1, 2, 3, 4, 5};
  dp::Frame f;
  ASSERT_TRUE(emcy::encode_emcy(4, e, f));
  EXPECT_EQ(f.id, 0x084u);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x11);
  EXPECT_EQ(f.data[1], 0x86);
  EXPECT_EQ(f.data[2], 0x21);  // generic + device profile
  EXPECT_EQ(f.data[7], 5);
  uint8_t node = 0;
  emcy::Emergency out;
  ASSERT_TRUE(emcy::decode_emcy(f, node, out));
  EXPECT_EQ(node, 4);
  EXPECT_EQ(out.error_code, 0x8611);
  EXPECT_EQ(out.manufacturer[4], 5);
  EXPECT_FALSE(emcy::encode_emcy(0, e, f));
  f.id = 0x080;  // SYNC, not an EMCY
  EXPECT_FALSE(emcy::decode_emcy(f, node, out));
}

TEST(Emcy, StandardErrorCodeValues) {
  EXPECT_EQ(emcy::code::kHeartbeat, 0x8130);
  EXPECT_EQ(emcy::code::kFollowingError, 0x8611);
  EXPECT_EQ(emcy::code::kSensor, 0x7300);
  EXPECT_EQ(emcy::code::kDcLinkOverVoltage, 0x3210);
  EXPECT_EQ(emcy::code::kContinuousOverCurrent, 0x2310);
  EXPECT_EQ(emcy::code::kRpdoTimeout, 0x8250);
}

TEST(Emcy, ErrorRegisterBitsFollowTheErrorClass) {
  EXPECT_EQ(emcy::error_register_bits(0x0000), 0x00);
  EXPECT_EQ(emcy::error_register_bits(0x1000), 0x01);
  EXPECT_EQ(emcy::error_register_bits(0x2310), 0x03);  // current
  EXPECT_EQ(emcy::error_register_bits(0x3210), 0x05);  // voltage
  EXPECT_EQ(emcy::error_register_bits(0x4210), 0x09);  // temperature
  EXPECT_EQ(emcy::error_register_bits(0x8130), 0x11);  // communication
  EXPECT_EQ(emcy::error_register_bits(0x8250), 0x11);
  EXPECT_EQ(emcy::error_register_bits(0x8611), 0x21);  // device profile
  EXPECT_EQ(emcy::error_register_bits(0x7300), 0x01);
  EXPECT_EQ(emcy::error_register_bits(0xFF00), 0x81);  // manufacturer
}
