// Writes the EDS (CiA 306, classic CANopen) of the joint controller from the object dictionary
// in the code: `dservo_protocol_eds > firmware/protocol/dservo-joint.eds`. The committed file is
// checked against the table by eds_test.cpp, which parses it with its own reader.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "dservo/protocol/controller_od.hpp"

namespace dp = dservo::protocol;
namespace od = dservo::protocol::od;
namespace cod = dservo::protocol::controller_od;

namespace {

const char* data_type(od::DataType t) {
  switch (t) {
    case od::DataType::kInteger8: return "0x0002";
    case od::DataType::kInteger16: return "0x0003";
    case od::DataType::kInteger32: return "0x0004";
    case od::DataType::kUnsigned8: return "0x0005";
    case od::DataType::kUnsigned16: return "0x0006";
    case od::DataType::kUnsigned32: return "0x0007";
  }
  return "0x0000";
}
const char* access(od::Access a) {
  switch (a) {
    case od::Access::kRo: return "ro";
    case od::Access::kWo: return "wo";
    case od::Access::kRw: return "rw";
    case od::Access::kConst: return "const";
    case od::Access::kRww: return "rww";
  }
  return "ro";
}
void type_range(od::DataType t, int64_t& lo, int64_t& hi) {
  switch (t) {
    case od::DataType::kInteger8: lo = -128; hi = 127; return;
    case od::DataType::kInteger16: lo = -32768; hi = 32767; return;
    case od::DataType::kInteger32: lo = INT32_MIN; hi = INT32_MAX; return;
    case od::DataType::kUnsigned8: lo = 0; hi = 0xFF; return;
    case od::DataType::kUnsigned16: lo = 0; hi = 0xFFFF; return;
    case od::DataType::kUnsigned32: lo = 0; hi = 0xFFFFFFFFll; return;
  }
}
std::string number(od::DataType t, int64_t v) {
  char b[32];
  if (od::is_signed(t)) {
    std::snprintf(b, sizeof b, "%lld", static_cast<long long>(v));
  } else {
    std::snprintf(b, sizeof b, "0x%0*llX", 2 * od::size_bytes(t), static_cast<unsigned long long>(v));
  }
  return b;
}

void entry_section(const char* header, const od::Entry& e) {
  std::printf("[%s]\n", header);
  std::printf("ParameterName=%s\n", e.name);
  std::printf("ObjectType=0x7\n");
  std::printf("DataType=%s\n", data_type(e.type));
  std::printf("AccessType=%s\n", access(e.access));
  if (e.node_id_default) {
    if (e.default_value == 0) {
      std::printf("DefaultValue=$NODEID\n");
    } else {
      std::printf("DefaultValue=$NODEID+0x%llX\n", static_cast<unsigned long long>(e.default_value));
    }
  } else {
    std::printf("DefaultValue=%s\n", number(e.type, e.default_value).c_str());
  }
  int64_t lo = 0, hi = 0;
  type_range(e.type, lo, hi);
  if (e.min != lo || e.max != hi) {
    std::printf("LowLimit=%s\n", number(e.type, e.min).c_str());
    std::printf("HighLimit=%s\n", number(e.type, e.max).c_str());
  }
  std::printf("PDOMapping=%d\n\n", e.pdo_mapped ? 1 : 0);
}

}  // namespace

int main() {
  const auto& entries = cod::entries();
  const auto& objects = cod::objects();
  std::printf(
      "[FileInfo]\n"
      "FileName=dservo-joint.eds\n"
      "FileVersion=1\n"
      "FileRevision=0\n"
      "EDSVersion=4.0\n"
      "Description=dservo joint controller: commandable servo on the system bus (CiA 402 PP and CSP)\n"
      "CreationTime=12:00PM\n"
      "CreationDate=12-14-2026\n"
      "CreatedBy=dservo (tests/protocol/eds_gen.cpp from firmware/protocol controller_od)\n"
      "ModificationTime=12:00PM\n"
      "ModificationDate=12-14-2026\n"
      "ModifiedBy=dservo\n\n");
  std::printf(
      "[DeviceInfo]\n"
      "VendorName=dservo\n"
      "VendorNumber=0x00000000\n"
      "ProductName=dservo joint controller\n"
      "ProductNumber=0x%08X\n"
      "RevisionNumber=0x00010000\n"
      "OrderCode=\n"
      "BaudRate_10=0\nBaudRate_20=0\nBaudRate_50=0\nBaudRate_125=0\nBaudRate_250=0\n"
      "BaudRate_500=0\nBaudRate_800=0\nBaudRate_1000=1\n"
      "SimpleBootUpMaster=0\n"
      "SimpleBootUpSlave=1\n"
      "Granularity=1\n"
      "DynamicChannelsSupported=0\n"
      "GroupMessaging=0\n"
      "NrOfRXPDO=%zu\n"
      "NrOfTXPDO=%zu\n"
      "LSS_Supported=0\n\n",
      cod::kProductCode, cod::kRpdoCount, cod::kTpdoCount);
  std::printf("[DummyUsage]\n");
  for (int i = 1; i <= 7; ++i) std::printf("Dummy000%d=0\n", i);
  std::printf("\n");
  const char* comments[] = {
      "Every PDO is E2E protected: byte 0 CRC-8 SAE J1850 over Data ID 0xD000|COB-ID and bytes",
      "1..DLC-1, byte 1 bits 0..3 alive counter 0..14 (objects 0x2F10..0x2F21).",
      "RPDOs are taken over at the next SYNC of the drive bus (the time base); TPDOs are sent in",
      "the node's own slot: SYNC counter c with (c - 0x1800 sub 6) mod 0x1800 sub 2 = 0.",
      "Not writable in Operation enabled (SDO abort 0x08000022): 0x1016, 0x1017, 0x1019, 0x1029,",
      "0x1800, 0x2103, 0x2104, 0x210A, 0x605A, 0x605E, 0x6065, 0x6066, 0x607D, 0x6085, 0x60C2.",
      "Units: position 1e-7 rad, velocity 1e-6 rad/s, acceleration 1e-3 rad/s^2, jerk 1e-3",
      "rad/s^3 at the joint; torque offset in the LSB of 0x2104 (uN m). See firmware/protocol/README.md.",
  };
  const std::size_t n_comments = sizeof comments / sizeof comments[0];
  std::printf("[Comments]\nLines=%zu\n", n_comments);
  for (std::size_t i = 0; i < n_comments; ++i) std::printf("Line%zu=%s\n", i + 1, comments[i]);
  std::printf("\n");

  std::vector<uint16_t> mandatory, optional, manufacturer;
  for (const auto& o : objects) {
    if (o.index == 0x1000 || o.index == 0x1001 || o.index == 0x1018) {
      mandatory.push_back(o.index);
    } else if (o.index >= 0x2000 && o.index <= 0x5FFF) {
      manufacturer.push_back(o.index);
    } else {
      optional.push_back(o.index);
    }
  }
  auto list = [](const char* name, const std::vector<uint16_t>& v) {
    std::printf("[%s]\nSupportedObjects=%zu\n", name, v.size());
    for (std::size_t i = 0; i < v.size(); ++i) std::printf("%zu=0x%04X\n", i + 1, v[i]);
    std::printf("\n");
  };
  list("MandatoryObjects", mandatory);
  list("OptionalObjects", optional);
  list("ManufacturerObjects", manufacturer);

  for (const auto& o : objects) {
    char header[16];
    if (o.kind == cod::ObjectKind::kVar) {
      for (const auto& e : entries) {
        if (e.index != o.index) continue;
        std::snprintf(header, sizeof header, "%04X", o.index);
        od::Entry named = e;
        named.name = o.name;
        entry_section(header, named);
      }
      continue;
    }
    std::size_t subs = 0;
    for (const auto& e : entries) subs += e.index == o.index ? 1u : 0u;
    std::printf("[%04X]\nParameterName=%s\nObjectType=0x%X\nSubNumber=%zu\n\n", o.index, o.name,
                static_cast<unsigned>(o.kind), subs);
    for (const auto& e : entries) {
      if (e.index != o.index) continue;
      std::snprintf(header, sizeof header, "%04Xsub%X", o.index, e.subindex);
      entry_section(header, e);
    }
  }
  return 0;
}
