// CiA 402 words: a statusword matches at most one state's pattern and every published word
// decodes to its state; drive_step, fed any controlwords and inputs, takes only transitions
// of the standard's table (from, to and number agree), publishes a word that decodes to the
// new state, and leaves the fault states only by a reset edge with the fault gone. The
// master's helper, with the fault gone, brings any state to Operation enabled in a few steps.
#include "dservo/protocol/cia402.hpp"
#include "fuzz_support.hpp"

namespace c4 = dservo::protocol::cia402;
using c4::State;

namespace {

struct Edge {
  State from;
  State to;
};
// The standard's transitions by number (README "CiA 402 state machine"); 13 is from any state.
bool legal(uint8_t t, State from, State to) {
  static const Edge table[17] = {
      {State::kNotReadyToSwitchOn, State::kNotReadyToSwitchOn},  // 0 (power on, never reported)
      {State::kNotReadyToSwitchOn, State::kSwitchOnDisabled},   {State::kSwitchOnDisabled, State::kReadyToSwitchOn},
      {State::kReadyToSwitchOn, State::kSwitchedOn},            {State::kSwitchedOn, State::kOperationEnabled},
      {State::kOperationEnabled, State::kSwitchedOn},           {State::kSwitchedOn, State::kReadyToSwitchOn},
      {State::kReadyToSwitchOn, State::kSwitchOnDisabled},      {State::kOperationEnabled, State::kReadyToSwitchOn},
      {State::kOperationEnabled, State::kSwitchOnDisabled},     {State::kSwitchedOn, State::kSwitchOnDisabled},
      {State::kOperationEnabled, State::kQuickStopActive},      {State::kQuickStopActive, State::kSwitchOnDisabled},
      {State::kNotReadyToSwitchOn, State::kFaultReactionActive}, {State::kFaultReactionActive, State::kFault},
      {State::kFault, State::kSwitchOnDisabled},                {State::kQuickStopActive, State::kOperationEnabled},
  };
  if (t == 0) return from == to;
  if (t > 16) return false;
  if (t == 13) return to == State::kFaultReactionActive && from != State::kFault && from != State::kFaultReactionActive;
  if (t == 4 && from == State::kReadyToSwitchOn && to == State::kOperationEnabled) return true;  // 3 + 4
  return table[t].from == from && table[t].to == to;
}

c4::DriveInputs inputs(dservo::fuzz::Bytes& in) {
  c4::DriveInputs d;
  const uint8_t b = in.u8();
  d.controlword = in.u16();
  d.initialised = b & 1;
  d.fault_present = (b & 0x0E) == 0x0E;  // rare, so the machine also gets far from the faults
  d.fault_reaction_done = b & 16;
  d.quick_stop_done = b & 32;
  d.voltage_present = b & 64;
  d.warning = b & 128;
  d.target_reached = d.controlword & 0x4000;
  d.internal_limit = d.controlword & 0x2000;
  return d;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dservo::fuzz::Bytes in(data, size);
  // Statusword decoding over whatever word comes first.
  const uint16_t word = in.u16();
  int matches = 0;
  for (uint8_t i = 0; i < c4::kStateCount; ++i) {
    const c4::StatusPattern p = c4::status_pattern(static_cast<State>(i));
    matches += (word & p.mask) == p.value ? 1 : 0;
  }
  State decoded{};
  FUZZ_CHECK(matches <= 1, "statusword %04x matches %d patterns", word, matches);
  FUZZ_CHECK(c4::decode_statusword(word, decoded) == (matches == 1), "decode disagrees with the patterns");

  c4::DriveConfig cfg;
  cfg.quick_stop_option_code = static_cast<int16_t>(in.u8() % 12) - 2;  // -2..9, out of range too
  c4::DriveState st;
  int steps = 0;
  while (!in.empty() && steps++ < 2000) {
    const State from = st.state;
    const uint16_t prev = st.previous_controlword;
    const c4::DriveInputs d = inputs(in);
    const c4::StepResult r = c4::drive_step(cfg, st, d);
    FUZZ_CHECK(r.state == st.state, "result and state differ");
    FUZZ_CHECK(legal(r.transition, from, r.state), "transition %d from %d to %d", r.transition, int(from), int(r.state));
    FUZZ_CHECK(c4::decode_statusword(r.statusword, decoded) && decoded == r.state, "published word %04x", r.statusword);
    FUZZ_CHECK(r.statusword == c4::make_statusword(r.state, d), "word not from make_statusword");
    if (from == State::kFault && r.state != State::kFault) {
      FUZZ_CHECK((d.controlword & 0x80) && !(prev & 0x80) && !d.fault_present, "left Fault without a reset edge");
    }
    if (d.fault_present && from != State::kFault) {
      FUZZ_CHECK(r.state == State::kFaultReactionActive || from == State::kFaultReactionActive, "fault not reacted to");
    }
  }
  // Liveness of the master's helper with every cause gone.
  c4::DriveInputs ok{};
  ok.initialised = true;
  ok.fault_reaction_done = true;
  ok.voltage_present = true;
  for (int i = 0; i < 8 && st.state != State::kOperationEnabled; ++i) {
    ok.controlword = c4::controlword_toward_operation_enabled(st.state, st.previous_controlword);
    c4::drive_step(cfg, st, ok);
  }
  FUZZ_CHECK(st.state == State::kOperationEnabled, "helper stuck in state %d", int(st.state));
  return 0;
}
