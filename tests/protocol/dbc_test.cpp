// dservo.dbc against the C++ encoders: the test parses the DBC file itself (BO_ and SG_ lines:
// start bit, length, byte order, signedness, factor, offset, range, multiplexing) and decodes
// frames built by the encoders, so the DBC and the code cannot drift apart. It also demands
// that every message and every signal of the file is exercised.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "dservo/protocol/protocol.hpp"

namespace dp = dservo::protocol;

namespace {

struct Signal {
  std::string name;
  int mux_value = -1;  // -1: not multiplexed; >= 0: valid when the multiplexer equals it
  bool is_mux = false;
  unsigned start = 0, length = 0;
  bool intel = true, is_signed = false;
  double factor = 1, offset = 0, min = 0, max = 0;
  std::string unit;
};
struct Message {
  uint32_t id = 0;
  std::string name;
  unsigned dlc = 0;
  std::vector<Signal> signals;
};

std::map<uint32_t, Message> parse_dbc(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::map<uint32_t, Message> msgs;
  const std::regex bo(R"(^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)\s*$)");
  const std::regex sg(
      R"(^\s+SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*\(([^,]+),([^)]+)\)\s*\[([^|]+)\|([^\]]+)\]\s*\"([^\"]*)\"\s*(.*)$)");
  std::string line;
  Message* cur = nullptr;
  while (std::getline(in, line)) {
    std::smatch m;
    if (line.rfind("CM_ ", 0) == 0) continue;  // comments (of messages and signals)
    if (std::regex_match(line, m, bo)) {
      Message msg;
      msg.id = static_cast<uint32_t>(std::stoul(m[1]));
      msg.name = m[2];
      msg.dlc = static_cast<unsigned>(std::stoul(m[3]));
      cur = &(msgs[msg.id] = msg);
    } else if (std::regex_match(line, m, sg)) {
      EXPECT_NE(cur, nullptr) << line;
      if (cur == nullptr) continue;
      Signal s;
      s.name = m[1];
      const std::string mux = m[2];
      if (mux == "M")
        s.is_mux = true;
      else if (!mux.empty())
        s.mux_value = std::stoi(mux.substr(1));
      s.start = static_cast<unsigned>(std::stoul(m[3]));
      s.length = static_cast<unsigned>(std::stoul(m[4]));
      s.intel = m[5] == "1";
      s.is_signed = m[6] == "-";
      s.factor = std::stod(m[7]);
      s.offset = std::stod(m[8]);
      s.min = std::stod(m[9]);
      s.max = std::stod(m[10]);
      s.unit = m[11];
      cur->signals.push_back(s);
    } else if (line.rfind("BO_ ", 0) == 0 || line.find(" SG_ ") != std::string::npos) {
      ADD_FAILURE() << "unparsed DBC line: " << line;
    } else if (line.empty()) {
      cur = nullptr;
    }
  }
  return msgs;
}

// Intel (little-endian) extraction: bit k of the signal is bit (start + k) of the frame, bits
// numbered byte 0 bit 0 = 0 ... byte 7 bit 7 = 63.
double decode(const Signal& s, const dp::Frame& f) {
  uint64_t raw = 0;
  for (unsigned k = 0; k < s.length; ++k) {
    const unsigned bit = s.start + k;
    const unsigned byte = bit / 8;
    if (byte >= f.len) continue;
    if ((static_cast<unsigned>(f.data[byte]) >> (bit % 8)) & 1u) raw |= uint64_t{1} << k;
  }
  double v;
  if (s.is_signed && s.length < 64 && (raw >> (s.length - 1)) & 1u) {
    v = static_cast<double>(static_cast<int64_t>(raw) - (int64_t{1} << s.length));
  } else {
    v = static_cast<double>(raw);
  }
  return v * s.factor + s.offset;
}

class DbcChecker {
 public:
  explicit DbcChecker(std::map<uint32_t, Message> m) : msgs_(std::move(m)) {}

  // Decodes `f` through the DBC and compares each listed signal. Every active signal of the
  // message must be listed: a signal in the DBC that the test does not know is a failure.
  void check(const dp::Frame& f, const std::map<std::string, double>& expected) {
    auto it = msgs_.find(f.id);
    ASSERT_NE(it, msgs_.end()) << "no BO_ for id 0x" << std::hex << f.id;
    const Message& msg = it->second;
    EXPECT_EQ(msg.dlc, f.len) << msg.name;
    covered_msgs_.insert(msg.id);
    int mux = -1;
    for (const Signal& s : msg.signals) {
      EXPECT_TRUE(s.intel) << s.name << ": CANopen is little-endian";
      EXPECT_LE(s.start + s.length, 8u * msg.dlc) << s.name << " exceeds the DLC";
      if (s.is_mux) mux = static_cast<int>(decode(s, f));
    }
    for (const Signal& s : msg.signals) {
      if (s.mux_value >= 0 && s.mux_value != mux) continue;
      const double v = decode(s, f);
      auto e = expected.find(s.name);
      if (e == expected.end()) {
        ADD_FAILURE() << msg.name << "." << s.name << " not checked by the test";
        continue;
      }
      EXPECT_NEAR(v, e->second, 1e-9 * (1.0 + std::fabs(e->second))) << msg.name << "." << s.name;
      const double range_tol = 1e-9 * (1.0 + std::fabs(v));
      EXPECT_GE(v, s.min - range_tol) << msg.name << "." << s.name << " below DBC min";
      EXPECT_LE(v, s.max + range_tol) << msg.name << "." << s.name << " above DBC max";
      covered_signals_.insert(msg.name + "." + s.name);
      const double tol = 1e-9 * (1.0 + std::fabs(v));
      if (std::fabs(v - s.min) <= tol) at_min_.insert(msg.name + "." + s.name);
      if (std::fabs(v - s.max) <= tol) at_max_.insert(msg.name + "." + s.name);
    }
    for (const auto& [name, value] : expected) {
      bool found = false;
      for (const Signal& s : msg.signals) found = found || s.name == name;
      EXPECT_TRUE(found) << msg.name << " has no signal " << name;
    }
  }

  void expect_everything_covered() const {
    for (const auto& [id, msg] : msgs_) {
      EXPECT_TRUE(covered_msgs_.count(id)) << "message never exercised: " << msg.name;
      for (const Signal& s : msg.signals) {
        EXPECT_TRUE(covered_signals_.count(msg.name + "." + s.name))
            << "signal never exercised: " << msg.name << "." << s.name;
      }
    }
  }
  bool reached_min(const std::string& n) const { return at_min_.count(n) > 0; }
  bool reached_max(const std::string& n) const { return at_max_.count(n) > 0; }
  const std::map<uint32_t, Message>& messages() const { return msgs_; }

 private:
  std::map<uint32_t, Message> msgs_;
  std::set<uint32_t> covered_msgs_;
  std::set<std::string> covered_signals_, at_min_, at_max_;
};

std::string suffix(int j) {
  return "_Drive" + std::to_string(j);
}

}  // namespace

TEST(Dbc, ParserDecodesAHandMadeIntelSignal) {
  // Independent check of the test's own decoder: a 12-bit signed signal at bit 4.
  Signal s;
  s.start = 4;
  s.length = 12;
  s.is_signed = true;
  s.factor = 0.5;
  s.offset = 1;
  dp::Frame f;
  f.len = 2;
  f.data[0] = 0xF0;  // low nibble of the signal = 0xF
  f.data[1] = 0xFF;  // raw = 0xFFF = -1
  EXPECT_DOUBLE_EQ(decode(s, f), 0.5);
  f.data[0] = 0x10;
  f.data[1] = 0x00;  // raw = 1
  EXPECT_DOUBLE_EQ(decode(s, f), 1.5);
}

TEST(Dbc, FileDescribesEveryFrameOfNodes1To6) {
  const auto msgs = parse_dbc(DSERVO_PROTOCOL_DBC_PATH);
  for (uint32_t j = 1; j <= 6; ++j) {
    for (uint32_t base : {0x080u, 0x180u, 0x200u, 0x280u, 0x580u, 0x600u, 0x700u}) {
      EXPECT_TRUE(msgs.count(base + j)) << std::hex << base + j;
    }
    EXPECT_TRUE(msgs.count(0x700u + dp::controller_node_id(static_cast<uint8_t>(j))));
  }
  EXPECT_TRUE(msgs.count(0x000u));
  EXPECT_TRUE(msgs.count(0x080u));
}

TEST(Dbc, EveryDbcSignalDecodesWhatTheEncoderWrote) {
  DbcChecker dbc(parse_dbc(DSERVO_PROTOCOL_DBC_PATH));
  ASSERT_FALSE(dbc.messages().empty());
  using dp::cia402::State;

  for (uint8_t j = 1; j <= 6; ++j) {
    // TPDO1 feedback over extremes.
    dp::E2ESender tx;
    const int32_t positions[] = {0, INT32_MAX, INT32_MIN, -123456};
    const int16_t velocities[] = {0, 32767, -32767, 64};
    for (int k = 0; k < 4; ++k) {
      const uint8_t counter = tx.counter;
      dp::Feedback fb{positions[k], velocities[k], static_cast<State>((k * 3 + j) % 8), k % 2 == 1};
      dp::Frame f;
      ASSERT_EQ(dp::encode_feedback(j, fb, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"FB_Crc", f.data[0]},
                    {"FB_AliveCounter", counter},
                    {"FB_State", static_cast<double>(fb.state)},
                    {"FB_WarningOrLimit", fb.warning_or_limit ? 1 : 0},
                    {"FB_Position", fb.position_counts},
                    {"FB_Velocity", dp::velocity_from_raw(fb.velocity_raw)}});
    }
    // TPDO2 drive status.
    const dp::DriveStatus sts[] = {{0x0237, -1, 0}, {0xFFFF, -128, 0x8611}, {0, 127, 0xFFFF}};
    for (const auto& st : sts) {
      const uint8_t counter = tx.counter;
      dp::Frame f;
      ASSERT_EQ(dp::encode_drive_status(j, st, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"ST_Crc", f.data[0]},
                    {"ST_AliveCounter", counter},
                    {"ST_Statusword", st.statusword},
                    {"ST_ModeDisplay", st.mode_display},
                    {"ST_ErrorCode", st.error_code}});
    }
    // RPDO1 command, both multiplexed setpoints, extremes.
    for (int16_t sp : {int16_t{0}, int16_t{32767}, int16_t{-32767}, int16_t{1234}}) {
      for (auto kind : {dp::SetpointKind::kVoltage, dp::SetpointKind::kTorque}) {
        const uint8_t counter = tx.counter;
        dp::Frame f;
        const dp::Command c{0x000F, kind, sp};
        ASSERT_EQ(dp::encode_command(j, c, tx, f), dp::CodecStatus::kOk);
        std::map<std::string, double> e = {{"CMD_Crc", f.data[0]},
                                           {"CMD_AliveCounter", counter},
                                           {"CMD_SetpointKind", static_cast<double>(kind)},
                                           {"CMD_Controlword", c.controlword}};
        if (kind == dp::SetpointKind::kVoltage) {
          e["CMD_TargetVoltage"] = sp * 0.001;  // V
        } else {
          e["CMD_TargetTorque"] = sp * 0.1;  // % of rated torque (per mille / 10)
        }
        dbc.check(f, e);
      }
    }
    // EMCY
    {
      dp::emcy::Emergency em;
      em.error_code = dp::emcy::code::kFollowingError;
      em.error_register = dp::emcy::error_register_bits(em.error_code);
      em.manufacturer = {0x01, 0x02, 0x03, 0x04, 0x05};
      dp::Frame f;
      ASSERT_TRUE(dp::emcy::encode_emcy(j, em, f));
      dbc.check(f, {{"EMCY_ErrorCode", 0x8611},
                    {"EMCY_ErrorRegister", em.error_register},
                    {"EMCY_ManufacturerData", 0x0504030201}});
    }
    // SDO both directions
    {
      dp::Frame f;
      ASSERT_TRUE(
          dp::sdo::encode_request(j, {dp::sdo::Kind::kDownloadRequest, 0x2011, 0, 2, 12000}, f));
      dbc.check(f, {{"SDO_CommandSpecifier", 0x2B},
                    {"SDO_Index", 0x2011},
                    {"SDO_SubIndex", 0},
                    {"SDO_Data", 12000}});
      ASSERT_TRUE(dp::sdo::encode_response(
          j, {dp::sdo::Kind::kAbort, 0x1234, 7, 0, dp::sdo::abort_code::kObjectDoesNotExist}, f));
      dbc.check(f, {{"SDO_CommandSpecifier", 0x80},
                    {"SDO_Index", 0x1234},
                    {"SDO_SubIndex", 7},
                    {"SDO_Data", 0x06020000}});
    }
    // Heartbeats of drive and controller
    {
      dp::Frame f;
      ASSERT_TRUE(dp::nmt::encode_heartbeat(j, dp::nmt::NodeState::kPreOperational, f));
      dbc.check(f, {{"HB_State", 0x7F}, {"HB_Toggle", 0}});
      ASSERT_TRUE(dp::nmt::encode_heartbeat(dp::controller_node_id(j),
                                            dp::nmt::NodeState::kOperational, f));
      dbc.check(f, {{"HB_State", 5}, {"HB_Toggle", 0}});
    }
  }
  // The system bus: every frame of the joint controllers (nodes 0x41..0x46) over extremes.
  namespace sys = dp::system;
  for (uint8_t j = 1; j <= 6; ++j) {
    const uint8_t n = dp::controller_node_id(j);
    dp::E2ESender tx;
    dp::Frame f;
    for (int k = 0; k < 3; ++k) {
      const int32_t p = k == 0 ? 0 : (k == 1 ? INT32_MAX : -INT32_MAX);
      const int16_t h = k == 0 ? int16_t{123} : (k == 1 ? int16_t{32767} : int16_t{-32767});
      const uint8_t nib = static_cast<uint8_t>(k == 1 ? 15 : k * 5);
      uint8_t counter = tx.counter;
      const sys::Status st{nib, static_cast<uint16_t>(0x1237 + k), static_cast<int8_t>(k == 1 ? 8 : k - 128), h,
                           static_cast<uint8_t>(k == 1 ? 0xBF : 0x11)};
      ASSERT_EQ(sys::encode_status(n, st, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"STS_Crc", f.data[0]}, {"STS_AliveCounter", counter},
                    {"STS_GapCounter", nib}, {"STS_Statusword", st.statusword},
                    {"STS_ModeDisplay", st.mode_display}, {"STS_FollowingError", h * 1e-6},
                    {"STS_ErrorRegister", st.error_register}});
      counter = tx.counter;
      const sys::Command c{static_cast<uint16_t>(0xFFFF * (k == 1)), static_cast<int8_t>(k == 1 ? 8 : 0),
                           static_cast<uint8_t>(k == 1 ? 240 : 0), nib};
      ASSERT_EQ(sys::encode_command(n, c, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"SCMD_Crc", f.data[0]}, {"SCMD_AliveCounter", counter},
                    {"SCMD_SetpointId", nib}, {"SCMD_Controlword", c.controlword},
                    {"SCMD_Mode", c.mode}, {"SCMD_StartSync", c.start_sync}});
      counter = tx.counter;
      const int32_t actual = k == 2 ? INT32_MIN : p;
      ASSERT_EQ(sys::encode_position(n, {nib, actual, static_cast<uint16_t>(0xFFFF * (k == 1))}, tx, f),
                dp::CodecStatus::kOk);
      dbc.check(f, {{"SPOS_Crc", f.data[0]}, {"SPOS_AliveCounter", counter},
                    {"SPOS_AcceptedSetpointId", nib}, {"SPOS_PositionActual", actual * 1e-7},
                    {"SPOS_ErrorCode", 0xFFFF * (k == 1)}});
      counter = tx.counter;
      ASSERT_EQ(sys::encode_setpoint(n, {nib, p, static_cast<uint16_t>(0xFFFF * (k == 1))}, tx, f),
                dp::CodecStatus::kOk);
      dbc.check(f, {{"SSP_Crc", f.data[0]}, {"SSP_AliveCounter", counter},
                    {"SSP_SetpointId", nib}, {"SSP_TargetPosition", p * 1e-7},
                    {"SSP_Duration", 0xFFFF * (k == 1)}});
      counter = tx.counter;
      ASSERT_EQ(sys::encode_knot_position(n, {nib, p, h}, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"KA_Crc", f.data[0]}, {"KA_AliveCounter", counter}, {"KA_TagLow", nib},
                    {"KA_Position", p * 1e-7},
                    {"KA_TorqueOffset", dp::system::torque_offset_from_raw(h, 10000)}});
      counter = tx.counter;
      ASSERT_EQ(sys::encode_knot_velocity(n, {nib, p, h}, tx, f), dp::CodecStatus::kOk);
      dbc.check(f, {{"KB_Crc", f.data[0]}, {"KB_AliveCounter", counter}, {"KB_TagHigh", nib},
                    {"KB_Velocity", p * 1e-6}, {"KB_Acceleration", h * 1e-3}});
    }
    dp::emcy::Emergency em;
    em.error_code = 0x8130;
    em.error_register = dp::emcy::error_register_bits(em.error_code);
    ASSERT_TRUE(dp::emcy::encode_emcy(n, em, f));
    dbc.check(f, {{"EMCY_ErrorCode", 0x8130}, {"EMCY_ErrorRegister", em.error_register},
                  {"EMCY_ManufacturerData", 0}});
    ASSERT_TRUE(dp::sdo::encode_request(n, {dp::sdo::Kind::kDownloadRequest, 0x60C2, 1, 1, 2}, f));
    dbc.check(f, {{"SDO_CommandSpecifier", 0x2F}, {"SDO_Index", 0x60C2}, {"SDO_SubIndex", 1},
                  {"SDO_Data", 2}});
    ASSERT_TRUE(dp::sdo::encode_response(
        n, {dp::sdo::Kind::kAbort, 0x60C2, 1, 0, dp::sdo::abort_code::kDeviceState}, f));
    dbc.check(f, {{"SDO_CommandSpecifier", 0x80}, {"SDO_Index", 0x60C2}, {"SDO_SubIndex", 1},
                  {"SDO_Data", 0x08000022}});
  }
  {
    dp::Frame f;
    ASSERT_TRUE(dp::nmt::encode_heartbeat(dp::system::kSupervisorNodeId,
                                          dp::nmt::NodeState::kOperational, f));
    dbc.check(f, {{"HB_State", 5}, {"HB_Toggle", 0}});
  }
  {
    dp::Frame f;
    ASSERT_TRUE(dp::nmt::encode_nmt({dp::nmt::Command::kResetCommunication, 3}, f));
    dbc.check(f, {{"NMT_Command", 0x82}, {"NMT_NodeId", 3}});
    ASSERT_TRUE(dp::sync::encode_sync({true, 240}, f));
    dbc.check(f, {{"SYNC_Counter", 240}});
  }
  dbc.expect_everything_covered();

  // The DBC ranges are the code's ranges: the encoded extremes land exactly on min and max.
  for (int j = 1; j <= 6; ++j) {
    for (const char* sig : {".FB_Velocity", ".FB_Position"}) {
      const std::string n = "TPDO1_Feedback" + suffix(j) + sig;
      EXPECT_TRUE(dbc.reached_min(n)) << n;
      EXPECT_TRUE(dbc.reached_max(n)) << n;
    }
    for (const char* sig : {".CMD_TargetVoltage", ".CMD_TargetTorque"}) {
      const std::string n = "RPDO1_Command" + suffix(j) + sig;
      EXPECT_TRUE(dbc.reached_min(n)) << n;
      EXPECT_TRUE(dbc.reached_max(n)) << n;
    }
    const std::string c = "_Controller" + std::to_string(j);
    for (const char* name :
         {"SYS_TPDO1_Status.STS_FollowingError", "SYS_TPDO1_Status.STS_GapCounter",
          "SYS_TPDO2_Position.SPOS_PositionActual", "SYS_RPDO2_Setpoint.SSP_TargetPosition",
          "SYS_RPDO2_Setpoint.SSP_Duration", "SYS_RPDO3_KnotA.KA_Position",
          "SYS_RPDO3_KnotA.KA_TorqueOffset", "SYS_RPDO4_KnotB.KB_Velocity",
          "SYS_RPDO4_KnotB.KB_Acceleration", "SYS_RPDO1_Command.SCMD_StartSync",
          "SYS_RPDO1_Command.SCMD_Mode", "SYS_RPDO1_Command.SCMD_SetpointId"}) {
      const std::string full(name);
      const auto dot = full.find('.');
      const std::string n = full.substr(0, dot) + c + full.substr(dot);
      EXPECT_TRUE(dbc.reached_min(n)) << n;
      EXPECT_TRUE(dbc.reached_max(n)) << n;
    }
  }
}
