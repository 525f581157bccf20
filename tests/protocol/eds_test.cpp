// firmware/protocol/dservo-joint.eds against the object dictionary in the code: the test reads
// the file with its own INI reader (CiA 306: sections and keys case-insensitive, ';' comments)
// and compares every object and sub-entry (index, sub, name, object type, data type, access,
// default with $NODEID, limits, PDO mapping flag), the object lists and their counts, the
// device info against 0x1018, and the default PDO mappings against the frames the encoders
// build (COB-IDs, total length = DLC, every mapped object flagged mappable). Nothing in the EDS
// may lack a counterpart in the code, and nothing in the code may be missing from the EDS.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/system.hpp"

namespace od = dservo::protocol::od;
namespace cod = dservo::protocol::controller_od;
namespace sys = dservo::protocol::system;

namespace {

using Section = std::map<std::string, std::string>;
using Ini = std::map<std::string, Section>;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}
std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

Ini read_ini(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  Ini ini;
  std::string line, current;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    line = trim(line);
    if (line.empty() || line[0] == ';') continue;
    if (line.front() == '[') {
      EXPECT_EQ(line.back(), ']') << "line " << n;
      current = lower(line.substr(1, line.size() - 2));
      EXPECT_EQ(ini.count(current), 0u) << "duplicate section " << current;
      ini[current];
      continue;
    }
    const auto eq = line.find('=');
    EXPECT_NE(eq, std::string::npos) << "line " << n << ": " << line;
    if (eq == std::string::npos) continue;
    EXPECT_FALSE(current.empty()) << "key outside a section, line " << n;
    const std::string key = lower(trim(line.substr(0, eq)));
    EXPECT_EQ(ini[current].count(key), 0u) << current << "." << key << " twice";
    ini[current][key] = trim(line.substr(eq + 1));
  }
  return ini;
}

// CiA 306 integer: 0x hex, or decimal with sign.
int64_t parse_int(const std::string& s) {
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    return static_cast<int64_t>(std::stoull(s.substr(2), nullptr, 16));
  }
  return std::stoll(s);
}

struct Default {
  bool node_relative = false;
  int64_t value = 0;
};
Default parse_default(const std::string& s) {
  Default d;
  std::string v = s;
  if (lower(v).rfind("$nodeid", 0) == 0) {
    d.node_relative = true;
    v = trim(v.substr(7));
    if (v.empty()) return d;
    EXPECT_EQ(v[0], '+') << s;
    v = trim(v.substr(1));
  }
  d.value = parse_int(v);
  return d;
}

std::string hex4(uint16_t i) {
  char b[8];
  std::snprintf(b, sizeof b, "%04x", i);
  return b;
}

uint16_t data_type_code(od::DataType t) {
  switch (t) {
    case od::DataType::kInteger8: return 0x0002;
    case od::DataType::kInteger16: return 0x0003;
    case od::DataType::kInteger32: return 0x0004;
    case od::DataType::kUnsigned8: return 0x0005;
    case od::DataType::kUnsigned16: return 0x0006;
    case od::DataType::kUnsigned32: return 0x0007;
  }
  return 0;
}
std::string access_name(od::Access a) {
  switch (a) {
    case od::Access::kRo: return "ro";
    case od::Access::kWo: return "wo";
    case od::Access::kRw: return "rw";
    case od::Access::kConst: return "const";
    case od::Access::kRww: return "rww";
  }
  return "?";
}
void natural_range(od::DataType t, int64_t& lo, int64_t& hi) {
  switch (t) {
    case od::DataType::kInteger8: lo = -128; hi = 127; return;
    case od::DataType::kInteger16: lo = -32768; hi = 32767; return;
    case od::DataType::kInteger32: lo = INT32_MIN; hi = INT32_MAX; return;
    case od::DataType::kUnsigned8: lo = 0; hi = 255; return;
    case od::DataType::kUnsigned16: lo = 0; hi = 65535; return;
    case od::DataType::kUnsigned32: lo = 0; hi = 0xFFFFFFFFll; return;
  }
}

class Eds : public ::testing::Test {
 protected:
  void SetUp() override { ini_ = read_ini(DSERVO_PROTOCOL_EDS_PATH); }
  const Section* section(const std::string& name) const {
    auto it = ini_.find(lower(name));
    return it == ini_.end() ? nullptr : &it->second;
  }
  std::string key(const Section& s, const std::string& k) const {
    auto it = s.find(lower(k));
    return it == s.end() ? std::string("<missing>") : it->second;
  }
  std::string entry_section_name(const od::Entry& e, cod::ObjectKind kind) const {
    if (kind == cod::ObjectKind::kVar) return hex4(e.index);
    char b[16];
    std::snprintf(b, sizeof b, "%04xsub%x", e.index, e.subindex);
    return b;
  }
  Ini ini_;
};

}  // namespace

TEST_F(Eds, FileAndDeviceInfoAgreeWithTheIdentityObject) {
  const Section* fi = section("FileInfo");
  ASSERT_NE(fi, nullptr);
  EXPECT_EQ(key(*fi, "EDSVersion"), "4.0");
  EXPECT_EQ(key(*fi, "FileName"), "dservo-joint.eds");
  const Section* di = section("DeviceInfo");
  ASSERT_NE(di, nullptr);
  EXPECT_EQ(parse_int(key(*di, "ProductNumber")), cod::kProductCode);
  EXPECT_EQ(parse_int(key(*di, "VendorNumber")), 0);
  EXPECT_EQ(parse_int(key(*di, "RevisionNumber")), 0x00010000);
  EXPECT_EQ(key(*di, "BaudRate_1000"), "1");
  EXPECT_EQ(parse_int(key(*di, "NrOfRXPDO")), static_cast<int64_t>(cod::kRpdoCount));
  EXPECT_EQ(parse_int(key(*di, "NrOfTXPDO")), static_cast<int64_t>(cod::kTpdoCount));
  // 4-bit mapped fields need bit granularity (CiA 306: Granularity 1).
  EXPECT_EQ(parse_int(key(*di, "Granularity")), 1);
  const Section* cm = section("Comments");
  ASSERT_NE(cm, nullptr);
  const int64_t lines = parse_int(key(*cm, "Lines"));
  for (int64_t i = 1; i <= lines; ++i) EXPECT_NE(key(*cm, "Line" + std::to_string(i)), "<missing>");
}

TEST_F(Eds, ObjectListsHoldEveryObjectOnceInItsArea) {
  std::set<uint16_t> listed;
  for (const char* list : {"MandatoryObjects", "OptionalObjects", "ManufacturerObjects"}) {
    const Section* s = section(list);
    ASSERT_NE(s, nullptr) << list;
    const int64_t n = parse_int(key(*s, "SupportedObjects"));
    EXPECT_EQ(static_cast<int64_t>(s->size()) - 1, n) << list;
    for (int64_t i = 1; i <= n; ++i) {
      const uint16_t idx = static_cast<uint16_t>(parse_int(key(*s, std::to_string(i))));
      EXPECT_TRUE(listed.insert(idx).second) << std::hex << idx << " listed twice";
      const bool manu = idx >= 0x2000 && idx <= 0x5FFF;
      EXPECT_EQ(std::string(list) == "ManufacturerObjects", manu) << std::hex << idx;
      if (std::string(list) == "MandatoryObjects") {
        EXPECT_TRUE(idx == 0x1000 || idx == 0x1001 || idx == 0x1018) << std::hex << idx;
      }
    }
  }
  std::set<uint16_t> code;
  for (const auto& o : cod::objects()) code.insert(o.index);
  EXPECT_EQ(listed, code);
  for (uint16_t m : {uint16_t{0x1000}, uint16_t{0x1001}, uint16_t{0x1018}}) EXPECT_TRUE(listed.count(m));
}

TEST_F(Eds, EveryObjectAndEntryMatchesTheCode) {
  std::set<std::string> expected_sections = {"fileinfo",        "deviceinfo",       "dummyusage",
                                             "comments",        "mandatoryobjects", "optionalobjects",
                                             "manufacturerobjects"};
  for (const auto& o : cod::objects()) {
    const std::string oname = hex4(o.index);
    const Section* os = section(oname);
    ASSERT_NE(os, nullptr) << oname;
    expected_sections.insert(oname);
    EXPECT_EQ(key(*os, "ParameterName"), o.name) << oname;
    EXPECT_EQ(parse_int(key(*os, "ObjectType")), static_cast<int64_t>(o.kind)) << oname;
    std::size_t subs = 0;
    for (const auto& e : cod::entries()) subs += e.index == o.index ? 1u : 0u;
    if (o.kind == cod::ObjectKind::kVar) {
      EXPECT_EQ(subs, 1u) << oname;
      EXPECT_EQ(os->count("subnumber"), 0u) << oname;
    } else {
      EXPECT_EQ(parse_int(key(*os, "SubNumber")), static_cast<int64_t>(subs)) << oname;
    }
    for (const auto& e : cod::entries()) {
      if (e.index != o.index) continue;
      const std::string en = entry_section_name(e, o.kind);
      const Section* es = section(en);
      ASSERT_NE(es, nullptr) << en;
      expected_sections.insert(en);
      EXPECT_EQ(key(*es, "ParameterName"), o.kind == cod::ObjectKind::kVar ? o.name : e.name) << en;
      EXPECT_EQ(parse_int(key(*es, "ObjectType")), 7) << en;
      EXPECT_EQ(parse_int(key(*es, "DataType")), data_type_code(e.type)) << en;
      EXPECT_EQ(lower(key(*es, "AccessType")), access_name(e.access)) << en;
      const Default d = parse_default(key(*es, "DefaultValue"));
      EXPECT_EQ(d.node_relative, e.node_id_default) << en;
      int64_t dv = d.value;
      if (!od::is_signed(e.type) && dv < 0) dv = od::value_from_raw(e.type, static_cast<uint32_t>(dv));
      if (od::is_signed(e.type) && key(*es, "DefaultValue").rfind("0x", 0) == 0) {
        dv = od::value_from_raw(e.type, static_cast<uint32_t>(d.value));
      }
      EXPECT_EQ(dv, e.default_value) << en;
      EXPECT_EQ(parse_int(key(*es, "PDOMapping")), e.pdo_mapped ? 1 : 0) << en;
      int64_t lo = 0, hi = 0;
      natural_range(e.type, lo, hi);
      if (es->count("lowlimit")) {
        lo = parse_int(key(*es, "LowLimit"));
        if (od::is_signed(e.type) && key(*es, "LowLimit").rfind("0x", 0) == 0) {
          lo = od::value_from_raw(e.type, static_cast<uint32_t>(lo));
        }
      }
      if (es->count("highlimit")) hi = parse_int(key(*es, "HighLimit"));
      EXPECT_EQ(lo, e.min) << en;
      EXPECT_EQ(hi, e.max) << en;
      // CiA 306: the default lies within the limits (node-relative: for node ids 1..127).
      EXPECT_GE(e.node_id_default ? e.default_value + 1 : e.default_value, lo) << en;
      EXPECT_LE(e.node_id_default ? e.default_value + 127 : e.default_value, hi) << en;
    }
  }
  for (const auto& [name, s] : ini_) {
    (void)s;
    EXPECT_TRUE(expected_sections.count(name)) << "section without a counterpart: " << name;
  }
}

TEST_F(Eds, DefaultPdoMappingsAreTheFramesOfTheSystemBus) {
  struct Pdo {
    uint16_t comm, map;
    uint32_t cob;
    uint8_t dlc;
  };
  const Pdo pdos[] = {
      {0x1400, 0x1600, sys::kCobCommand, sys::kCommandLen},
      {0x1401, 0x1601, sys::kCobSetpoint, sys::kSetpointLen},
      {0x1402, 0x1602, sys::kCobKnotPosition, sys::kKnotLen},
      {0x1403, 0x1603, sys::kCobKnotVelocity, sys::kKnotLen},
      {0x1800, 0x1A00, sys::kCobStatus, sys::kStatusLen},
      {0x1801, 0x1A01, sys::kCobPosition, sys::kPositionLen},
  };
  std::set<std::pair<uint16_t, uint8_t>> mapped;
  for (const Pdo& p : pdos) {
    const Section* cs = section(hex4(p.comm) + "sub1");
    ASSERT_NE(cs, nullptr) << std::hex << p.comm;
    const Default cob = parse_default(key(*cs, "DefaultValue"));
    EXPECT_TRUE(cob.node_relative) << std::hex << p.comm;
    EXPECT_EQ(cob.value, p.cob) << std::hex << p.comm;
    const Section* n = section(hex4(p.map) + "sub0");
    ASSERT_NE(n, nullptr);
    const int64_t count = parse_int(key(*n, "DefaultValue"));
    unsigned bits = 0;
    const cod::PdoMapping code = p.comm >= 0x1800 ? cod::tpdo_mapping(p.comm - 0x1800u)
                                                  : cod::rpdo_mapping(p.comm - 0x1400u);
    EXPECT_EQ(count, code.count);
    for (int64_t k = 1; k <= count; ++k) {
      char sub[24];
      std::snprintf(sub, sizeof sub, "%04xsub%llx", p.map, static_cast<long long>(k));
      const Section* ms = section(sub);
      ASSERT_NE(ms, nullptr) << sub;
      const uint32_t w = static_cast<uint32_t>(parse_int(key(*ms, "DefaultValue")));
      const uint16_t idx = static_cast<uint16_t>(w >> 16);
      const uint8_t s = static_cast<uint8_t>((w >> 8) & 0xFF), len = static_cast<uint8_t>(w & 0xFF);
      EXPECT_EQ(idx, code.fields[static_cast<std::size_t>(k - 1)].index) << sub;
      EXPECT_EQ(len, code.fields[static_cast<std::size_t>(k - 1)].bits) << sub;
      bits += len;
      mapped.insert({idx, s});
      // The mapped object exists, is flagged mappable and is at least as wide as the field.
      bool ok = false;
      for (const auto& e : cod::entries()) {
        if (e.index == idx && e.subindex == s) {
          ok = e.pdo_mapped && len <= 8u * od::size_bytes(e.type);
          const bool rx = p.comm < 0x1800;
          EXPECT_EQ(e.access == od::Access::kRww, rx && e.access != od::Access::kConst) << sub;
        }
      }
      EXPECT_TRUE(ok) << sub;
    }
    EXPECT_EQ(bits, 8u * p.dlc) << std::hex << p.map;
  }
  // Every object flagged mappable is mapped somewhere.
  for (const auto& e : cod::entries()) {
    if (e.pdo_mapped) {
      EXPECT_TRUE(mapped.count({e.index, e.subindex})) << std::hex << e.index;
    }
  }
}
