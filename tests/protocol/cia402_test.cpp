// The CiA 402 state machine against the standard's tables, written out here independently of
// the implementation: the transition table (state x command -> next state, transition number)
// and the statusword patterns per state.
#include <gtest/gtest.h>

#include <cstdint>
#include <utility>

#include "dservo/protocol/cia402.hpp"

namespace c4 = dservo::protocol::cia402;
using c4::State;

namespace {

// CiA 402 statusword patterns (bits 6..0; x = don't care), from the standard's table.
struct Pattern {
  State state;
  uint16_t mask;
  uint16_t value;
};
constexpr Pattern kStandardPatterns[] = {
    {State::kNotReadyToSwitchOn, 0b0100'1111, 0b0000'0000},   // x0xx 0000
    {State::kSwitchOnDisabled, 0b0100'1111, 0b0100'0000},     // x1xx 0000
    {State::kReadyToSwitchOn, 0b0110'1111, 0b0010'0001},      // x01x 0001
    {State::kSwitchedOn, 0b0110'1111, 0b0010'0011},           // x01x 0011
    {State::kOperationEnabled, 0b0110'1111, 0b0010'0111},     // x01x 0111
    {State::kQuickStopActive, 0b0110'1111, 0b0000'0111},      // x00x 0111
    {State::kFaultReactionActive, 0b0100'1111, 0b0000'1111},  // x0xx 1111
    {State::kFault, 0b0100'1111, 0b0000'1000},                // x0xx 1000
};

bool matches_standard(State s, uint16_t statusword) {
  for (const Pattern& p : kStandardPatterns) {
    if (p.state == s) return (statusword & p.mask) == p.value;
  }
  return false;
}

// Controlword command patterns of the standard, as a master sends them.
enum Cmd { kShutdown, kSwitchOn, kEnableOp, kDisableVoltage, kQuickStop, kFaultReset, kCmdCount };
constexpr uint16_t kCmdWord[kCmdCount] = {0x0006, 0x0007, 0x000F, 0x0000, 0x0002, 0x0080};
const char* const kCmdName[kCmdCount] = {"Shutdown",        "SwitchOn/DisableOperation",
                                         "EnableOperation", "DisableVoltage",
                                         "QuickStop",       "FaultReset(rising)"};

struct Row {
  State from;
  State to[kCmdCount];
  uint8_t transition[kCmdCount];
};

using S = State;
// The transition table of CiA 402 with no internal events (initialised, no fault, the quick
// stop not yet at standstill, quick stop option code 2). A fault reset outside Fault does nothing.
const Row kTable[] = {
    // from                  Shutdown               SwitchOn              EnableOp
    //                       DisableVoltage         QuickStop             FaultReset
    {S::kSwitchOnDisabled,
     {S::kReadyToSwitchOn, S::kSwitchOnDisabled, S::kSwitchOnDisabled, S::kSwitchOnDisabled,
      S::kSwitchOnDisabled, S::kSwitchOnDisabled},
     {2, 0, 0, 0, 0, 0}},
    {S::kReadyToSwitchOn,
     {S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
      S::kSwitchOnDisabled, S::kReadyToSwitchOn},
     {0, 3, 4, 7, 7, 0}},  // EnableOp from Ready: "Switch on + Enable operation" = 3 + 4
    {S::kSwitchedOn,
     {S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
      S::kSwitchOnDisabled, S::kSwitchedOn},
     {6, 0, 4, 10, 10, 0}},
    {S::kOperationEnabled,
     {S::kReadyToSwitchOn, S::kSwitchedOn, S::kOperationEnabled, S::kSwitchOnDisabled,
      S::kQuickStopActive, S::kOperationEnabled},
     {8, 5, 0, 9, 11, 0}},
    {S::kQuickStopActive,
     {S::kQuickStopActive, S::kQuickStopActive, S::kQuickStopActive, S::kSwitchOnDisabled,
      S::kQuickStopActive, S::kQuickStopActive},
     {0, 0, 0, 12, 0, 0}},
    {S::kFaultReactionActive,
     {S::kFaultReactionActive, S::kFaultReactionActive, S::kFaultReactionActive,
      S::kFaultReactionActive, S::kFaultReactionActive, S::kFaultReactionActive},
     {0, 0, 0, 0, 0, 0}},
    {S::kFault,
     {S::kFault, S::kFault, S::kFault, S::kFault, S::kFault, S::kSwitchOnDisabled},
     {0, 0, 0, 0, 0, 15}},
};

c4::DriveInputs idle_inputs(uint16_t cw) {
  c4::DriveInputs in;
  in.controlword = cw;
  in.initialised = true;
  in.voltage_present = true;
  return in;
}

}  // namespace

TEST(Cia402, EveryStateTimesEveryCommandFollowsTheStandardTable) {
  const c4::DriveConfig cfg;  // quick stop option code 2
  int checked = 0;
  for (const Row& row : kTable) {
    for (int c = 0; c < kCmdCount; ++c) {
      c4::DriveState st;
      st.state = row.from;
      st.previous_controlword = 0;  // so that 0x0080 is a rising edge
      const c4::StepResult r = c4::drive_step(cfg, st, idle_inputs(kCmdWord[c]));
      EXPECT_EQ(r.state, row.to[c]) << "from " << int(row.from) << " on " << kCmdName[c];
      EXPECT_EQ(r.transition, row.transition[c])
          << "from " << int(row.from) << " on " << kCmdName[c];
      EXPECT_EQ(st.state, r.state);
      EXPECT_TRUE(matches_standard(r.state, r.statusword))
          << "statusword 0x" << std::hex << r.statusword;
      State decoded;
      ASSERT_TRUE(c4::decode_statusword(r.statusword, decoded));
      EXPECT_EQ(decoded, r.state);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 7 * kCmdCount);
}

TEST(Cia402, NotReadyToSwitchOnLeavesOnlyWhenInitialised) {
  c4::DriveState st;
  c4::DriveInputs in = idle_inputs(0x0006);
  in.initialised = false;
  EXPECT_EQ(c4::drive_step({}, st, in).state, State::kNotReadyToSwitchOn);
  in.initialised = true;
  const auto r = c4::drive_step({}, st, in);
  EXPECT_EQ(r.state, State::kSwitchOnDisabled);
  EXPECT_EQ(r.transition, 1);
}

TEST(Cia402, FaultResetActsOnlyOnTheRisingEdgeOfBit7) {
  c4::DriveState st;
  st.state = State::kFault;
  st.previous_controlword = 0x0080;  // bit 7 already high: holding it is no edge
  EXPECT_EQ(c4::drive_step({}, st, idle_inputs(0x0080)).state, State::kFault);
  EXPECT_EQ(c4::drive_step({}, st, idle_inputs(0x0080)).state, State::kFault);
  EXPECT_EQ(c4::drive_step({}, st, idle_inputs(0x0000)).state, State::kFault);
  const auto r = c4::drive_step({}, st, idle_inputs(0x0080));
  EXPECT_EQ(r.state, State::kSwitchOnDisabled);
  EXPECT_EQ(r.transition, 15);
  // Bit 7 together with other bits is still a fault reset request, not a command.
  st.state = State::kFault;
  st.previous_controlword = 0;
  EXPECT_EQ(c4::drive_step({}, st, idle_inputs(0x008F)).state, State::kSwitchOnDisabled);
}

TEST(Cia402, FaultResetWhileTheFaultPersistsIsConsumed) {
  c4::DriveState st;
  st.state = State::kFault;
  c4::DriveInputs in = idle_inputs(0x0080);
  in.fault_present = true;
  EXPECT_EQ(c4::drive_step({}, st, in).state, State::kFault);
  in.fault_present = false;  // cause gone, but bit 7 is still high: no new edge
  EXPECT_EQ(c4::drive_step({}, st, in).state, State::kFault);
}

TEST(Cia402, FaultFromEveryStateGoesToFaultReactionThenFault) {
  for (uint8_t s = 0; s < c4::kStateCount; ++s) {
    const State from = static_cast<State>(s);
    if (from == State::kFaultReactionActive || from == State::kFault) continue;
    c4::DriveState st;
    st.state = from;
    c4::DriveInputs in = idle_inputs(0x000F);
    in.fault_present = true;
    const auto r = c4::drive_step({}, st, in);
    EXPECT_EQ(r.state, State::kFaultReactionActive) << int(s);
    EXPECT_EQ(r.transition, 13);
    EXPECT_TRUE(matches_standard(r.state, r.statusword));
    in.fault_reaction_done = true;
    const auto r2 = c4::drive_step({}, st, in);
    EXPECT_EQ(r2.state, State::kFault);
    EXPECT_EQ(r2.transition, 14);
    EXPECT_TRUE(matches_standard(r2.state, r2.statusword));
  }
}

TEST(Cia402, QuickStopEndsInSwitchOnDisabledForOptionCodes0To4) {
  for (int16_t option = 0; option <= 4; ++option) {
    c4::DriveState st;
    st.state = State::kQuickStopActive;
    c4::DriveInputs in = idle_inputs(0x0002);
    in.quick_stop_done = true;
    const auto r = c4::drive_step({option}, st, in);
    EXPECT_EQ(r.state, State::kSwitchOnDisabled);
    EXPECT_EQ(r.transition, 12);
  }
}

TEST(Cia402, QuickStopStaysActiveAndResumesWithEnableOperationForOptionCodes5To8) {
  for (int16_t option = 5; option <= 8; ++option) {
    c4::DriveState st;
    st.state = State::kQuickStopActive;
    c4::DriveInputs in = idle_inputs(0x0002);
    in.quick_stop_done = true;
    EXPECT_EQ(c4::drive_step({option}, st, in).state, State::kQuickStopActive);
    in.controlword = 0x000F;
    const auto r = c4::drive_step({option}, st, in);
    EXPECT_EQ(r.state, State::kOperationEnabled);
    EXPECT_EQ(r.transition, 16);
  }
}

TEST(Cia402, StatuswordCarriesTheStatusFlags) {
  c4::DriveInputs in = idle_inputs(0);
  in.voltage_present = true;
  in.warning = true;
  in.target_reached = true;
  in.internal_limit = true;
  const uint16_t w = c4::make_statusword(State::kOperationEnabled, in);
  EXPECT_EQ(w, 0x0027 | 0x0010 | 0x0080 | 0x0200 | 0x0400 | 0x0800);
  EXPECT_EQ(c4::make_statusword(State::kSwitchOnDisabled, idle_inputs(0)) & 0x4F, 0x40);
  EXPECT_EQ(c4::make_statusword(State::kQuickStopActive, idle_inputs(0)) & c4::sw::kQuickStop, 0);
}

TEST(Cia402, DecodeStatuswordTypicalValuesAndRejectsUndefinedPatterns) {
  struct V {
    uint16_t w;
    State s;
  };
  // Values as real drives report them (bits 4, 5, 9 set as applicable).
  const V vs[] = {{0x0000, State::kNotReadyToSwitchOn},  {0x0250, State::kSwitchOnDisabled},
                  {0x0231, State::kReadyToSwitchOn},     {0x0233, State::kSwitchedOn},
                  {0x0237, State::kOperationEnabled},    {0x0217, State::kQuickStopActive},
                  {0x021F, State::kFaultReactionActive}, {0x0218, State::kFault}};
  for (const V& v : vs) {
    State s;
    ASSERT_TRUE(c4::decode_statusword(v.w, s)) << std::hex << v.w;
    EXPECT_EQ(s, v.s) << std::hex << v.w;
  }
  State s;
  EXPECT_FALSE(c4::decode_statusword(0x0001, s));  // ready bit without bit 5: no state
  EXPECT_FALSE(c4::decode_statusword(0x0048, s));  // fault together with switch on disabled
}

TEST(Cia402, DecodeCommandFollowsTheControlwordPatterns) {
  EXPECT_EQ(c4::decode_command(0x0006), c4::Command::kShutdown);
  EXPECT_EQ(c4::decode_command(0x000E), c4::Command::kShutdown);  // 0xxx x110
  EXPECT_EQ(c4::decode_command(0x0007), c4::Command::kSwitchOn);
  EXPECT_EQ(c4::decode_command(0x000F), c4::Command::kEnableOperation);
  EXPECT_EQ(c4::decode_command(0x0000), c4::Command::kDisableVoltage);
  EXPECT_EQ(c4::decode_command(0x000D), c4::Command::kDisableVoltage);  // xx0x
  EXPECT_EQ(c4::decode_command(0x0002), c4::Command::kQuickStop);
  EXPECT_EQ(c4::decode_command(0x000B), c4::Command::kQuickStop);  // x01x
  EXPECT_EQ(c4::decode_command(0x0080), c4::Command::kFaultReset);
}

TEST(Cia402, MasterHelperBringsADriveFromPowerOnToOperationEnabled) {
  c4::DriveState drive;
  uint16_t cw = 0;
  c4::DriveInputs in = idle_inputs(0);
  uint16_t statusword = c4::make_statusword(drive.state, in);
  int steps = 0;
  for (; steps < 10; ++steps) {
    State seen;
    ASSERT_TRUE(c4::decode_statusword(statusword, seen));
    if (seen == State::kOperationEnabled) break;
    cw = c4::controlword_toward_operation_enabled(seen, cw);
    in.controlword = cw;
    statusword = c4::drive_step({}, drive, in).statusword;
  }
  EXPECT_EQ(drive.state, State::kOperationEnabled);
  EXPECT_EQ(steps, 4);  // transitions 1, 2, 3, 4
}

TEST(Cia402, MasterHelperClearsAFaultWithARisingEdgeAndReEnables) {
  c4::DriveState drive;
  drive.state = State::kFault;
  uint16_t cw = 0x0080;  // the master had bit 7 high already
  c4::DriveInputs in = idle_inputs(0);
  uint16_t statusword = c4::make_statusword(drive.state, in);
  for (int i = 0; i < 10; ++i) {
    State seen;
    ASSERT_TRUE(c4::decode_statusword(statusword, seen));
    if (seen == State::kOperationEnabled) break;
    cw = c4::controlword_toward_operation_enabled(seen, cw);
    in.controlword = cw;
    statusword = c4::drive_step({}, drive, in).statusword;
  }
  EXPECT_EQ(drive.state, State::kOperationEnabled);
}

TEST(Cia402, MasterHelperCommandsPerState) {
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kSwitchOnDisabled, 0), 0x0006);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kReadyToSwitchOn, 0), 0x0007);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kSwitchedOn, 0), 0x000F);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kOperationEnabled, 0), 0x000F);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kQuickStopActive, 0x000F), 0x0000);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kFault, 0x0000), 0x0080);
  EXPECT_EQ(c4::controlword_toward_operation_enabled(State::kFault, 0x0080), 0x0000);
}

TEST(Cia402, PowerStageOnlyInOperationEnabledAndQuickStop) {
  for (uint8_t s = 0; s < c4::kStateCount; ++s) {
    const State st = static_cast<State>(s);
    EXPECT_EQ(c4::power_stage_enabled(st),
              st == State::kOperationEnabled || st == State::kQuickStopActive);
  }
}

TEST(Cia402, TypicalStatuswordsOfTheReadmeTable) {
  // firmware/protocol/README.md lists these words (voltage present, no flags).
  const std::pair<State, uint16_t> words[] = {
      {State::kNotReadyToSwitchOn, 0x0230},  {State::kSwitchOnDisabled, 0x0270},
      {State::kReadyToSwitchOn, 0x0231},     {State::kSwitchedOn, 0x0233},
      {State::kOperationEnabled, 0x0237},    {State::kQuickStopActive, 0x0217},
      {State::kFaultReactionActive, 0x023F}, {State::kFault, 0x0238}};
  for (auto [s, w] : words) {
    EXPECT_EQ(c4::make_statusword(s, idle_inputs(0)), w) << int(s);
    EXPECT_TRUE(matches_standard(s, w));
  }
}
