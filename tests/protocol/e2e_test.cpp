// E2E protection: CRC-8 SAE J1850 against published values, the checker against single-bit
// errors, replays, losses, stale cycles and frames of another id.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/nmt.hpp"

namespace dp = dservo::protocol;

namespace {

uint8_t crc_of(const char* s) {
  return dp::crc8_sae_j1850(reinterpret_cast<const uint8_t*>(s), std::strlen(s));
}

dp::Frame feedback_frame(uint8_t node, dp::E2ESender& tx, int32_t pos) {
  dp::Feedback fb;
  fb.position_counts = pos;
  fb.velocity_raw = -1234;
  fb.state = dp::cia402::State::kOperationEnabled;
  dp::Frame f;
  EXPECT_EQ(dp::encode_feedback(node, fb, tx, f), dp::CodecStatus::kOk);
  return f;
}

}  // namespace

TEST(Crc8SaeJ1850, CheckValueOf123456789Is0x4B) {
  EXPECT_EQ(crc_of("123456789"), 0x4B);
}

TEST(Crc8SaeJ1850, MatchesAutosarCrcLibraryExampleValues) {
  // AUTOSAR SWS CRC Library, CRC8 (SAE J1850) examples.
  struct V {
    std::vector<uint8_t> in;
    uint8_t crc;
  };
  const V vs[] = {{{0x00, 0x00, 0x00, 0x00}, 0x59},
                  {{0xF2, 0x01, 0x83}, 0x37},
                  {{0x0F, 0xAA, 0x00, 0x55}, 0x79},
                  {{0x00, 0xFF, 0x55, 0x11}, 0xB8},
                  {{0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF}, 0xCB},
                  {{0x92, 0x6B, 0x55}, 0x8C},
                  {{0xFF, 0xFF, 0xFF, 0xFF}, 0x74}};
  for (const V& v : vs) EXPECT_EQ(dp::crc8_sae_j1850(v.in.data(), v.in.size()), v.crc);
}

TEST(Crc8SaeJ1850, IncrementalUpdateEqualsOneShot) {
  const uint8_t data[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  uint8_t reg = dp::crc8_update(dp::kCrc8Init, data, 4);
  reg = dp::crc8_update(reg, data + 4, 5);
  EXPECT_EQ(dp::crc8_finish(reg), 0x4B);
}

TEST(E2E, CrcCoversDataIdThenBytesOneToLenMinusOne) {
  // Independent recomputation of the documented CRC input: Data ID low, high, bytes 1..7.
  dp::E2ESender tx;
  const dp::Frame f = feedback_frame(3, tx, 42);
  const uint16_t id = dp::e2e_data_id(f.id);
  EXPECT_EQ(id, 0xD000u | 0x183u);
  std::vector<uint8_t> in = {static_cast<uint8_t>(id & 0xFF), static_cast<uint8_t>(id >> 8)};
  for (int i = 1; i < 8; ++i) in.push_back(f.data[static_cast<size_t>(i)]);
  EXPECT_EQ(f.data[0], dp::crc8_sae_j1850(in.data(), in.size()));
}

TEST(E2E, AliveCounterRunsZeroToFourteenAndWraps) {
  dp::E2ESender tx;
  for (int i = 0; i < 40; ++i) {
    const dp::Frame f = feedback_frame(1, tx, i);
    EXPECT_EQ(f.data[1] & 0x0F, i % 15);
  }
}

TEST(E2E, CheckDetectsEverySingleBitFlip) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(1);
  // Re-anchor the checker on each iteration so only the flipped frame is under test.
  const dp::Frame first = feedback_frame(1, tx, 100);
  const dp::Frame good = feedback_frame(1, tx, 101);
  int detected = 0;
  for (int bit = 0; bit < 64; ++bit) {
    dp::E2ECheckerState st;
    ASSERT_EQ(dp::e2e_check(cfg, st, first), dp::E2EStatus::kInitial);
    dp::Frame bad = good;
    bad.data[static_cast<size_t>(bit / 8)] ^= static_cast<uint8_t>(1u << (bit % 8));
    const dp::E2EStatus s = dp::e2e_check(cfg, st, bad);
    EXPECT_EQ(s, dp::E2EStatus::kWrongCrc) << "bit " << bit;
    if (!dp::e2e_deliverable(s)) ++detected;
    EXPECT_EQ(st.counters.wrong_crc, 1u);
    // The genuine frame is still accepted afterwards: the bad one did not move the reference.
    EXPECT_EQ(dp::e2e_check(cfg, st, good), dp::E2EStatus::kOk);
  }
  EXPECT_EQ(detected, 64);
}

TEST(E2E, CheckDetectsEverySingleBitFlipOfTheShortCommandFrame) {
  dp::E2ESender tx;
  const auto cfg = dp::command_checker_config(2);
  dp::Command c;
  c.controlword = 0x000F;
  c.setpoint_raw = 2500;
  dp::Frame first, good;
  ASSERT_EQ(dp::encode_command(2, c, tx, first), dp::CodecStatus::kOk);
  ASSERT_EQ(dp::encode_command(2, c, tx, good), dp::CodecStatus::kOk);
  for (int bit = 0; bit < 8 * dp::kCommandLen; ++bit) {
    dp::E2ECheckerState st;
    dp::e2e_check(cfg, st, first);
    dp::Frame bad = good;
    bad.data[static_cast<size_t>(bit / 8)] ^= static_cast<uint8_t>(1u << (bit % 8));
    EXPECT_EQ(dp::e2e_check(cfg, st, bad), dp::E2EStatus::kWrongCrc) << "bit " << bit;
  }
  // A DLC error is a length error, whatever the bytes say.
  dp::E2ECheckerState st;
  dp::Frame longer = good;
  longer.len = 8;
  EXPECT_EQ(dp::e2e_check(cfg, st, longer), dp::E2EStatus::kWrongLength);
  EXPECT_EQ(st.counters.wrong_length, 1u);
}

TEST(E2E, FrameOfAnotherNodeFailsTheCrcEvenWithTheRightCanId) {
  dp::E2ESender tx;
  dp::Frame f = feedback_frame(2, tx, 7);          // built for node 2
  f.id = dp::cob_id(dp::FunctionCode::kTpdo1, 1);  // arrives with node 1's id
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check(dp::feedback_checker_config(1), st, f), dp::E2EStatus::kWrongCrc);
  // And a command frame is not a feedback frame of the same node, even with equal length.
  dp::E2ESender tx2;
  dp::Frame g = feedback_frame(1, tx2, 7);
  dp::E2ECheckerConfig other = dp::feedback_checker_config(1);
  other.data_id = dp::e2e_data_id(dp::cob_id(dp::FunctionCode::kTpdo2, 1));
  EXPECT_EQ(dp::e2e_check(other, st, g), dp::E2EStatus::kWrongCrc);
}

TEST(E2E, RepeatedFrameIsDetectedAndNotDelivered) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  const dp::Frame a = feedback_frame(1, tx, 1);
  const dp::Frame b = feedback_frame(1, tx, 2);
  EXPECT_EQ(dp::e2e_check(cfg, st, a), dp::E2EStatus::kInitial);
  EXPECT_EQ(dp::e2e_check(cfg, st, b), dp::E2EStatus::kOk);
  EXPECT_EQ(dp::e2e_check(cfg, st, b), dp::E2EStatus::kRepeated);
  EXPECT_EQ(st.counters.repeated, 1u);
  EXPECT_FALSE(dp::e2e_deliverable(dp::E2EStatus::kRepeated));
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 3)), dp::E2EStatus::kOk);
}

TEST(E2E, OldFrameReplayIsAWrongSequenceAndNeverDelivered) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(1, 2);
  dp::E2ECheckerState st;
  std::vector<dp::Frame> sent;
  for (int i = 0; i < 8; ++i) sent.push_back(feedback_frame(1, tx, i));
  for (int i = 0; i < 8; ++i) dp::e2e_check(cfg, st, sent[static_cast<size_t>(i)]);
  // Replay frame 2 (counter 2) after frame 7 (counter 7): delta 10 > max_delta 2.
  EXPECT_EQ(dp::e2e_check(cfg, st, sent[2]), dp::E2EStatus::kWrongSequence);
  // The next genuine frame (counter 8) does not follow the replayed one either...
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 8)), dp::E2EStatus::kWrongSequence);
  // ...and the stream is back on the one after.
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 9)), dp::E2EStatus::kOk);
  EXPECT_EQ(st.counters.wrong_sequence, 2u);
}

TEST(E2E, LostFramesAreCountedUpToMaxDelta) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(1, 3);
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 0)), dp::E2EStatus::kInitial);
  feedback_frame(1, tx, 1);  // lost
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 2)), dp::E2EStatus::kOkSomeLost);
  feedback_frame(1, tx, 3);  // lost
  feedback_frame(1, tx, 4);  // lost
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 5)), dp::E2EStatus::kOkSomeLost);
  for (int i = 6; i < 9; ++i) feedback_frame(1, tx, i);  // three lost: delta 4 > 3
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 9)), dp::E2EStatus::kWrongSequence);
  EXPECT_EQ(st.counters.ok_some_lost, 2u);
  EXPECT_EQ(st.counters.lost_frames, 3u);
  EXPECT_EQ(st.counters.wrong_sequence, 1u);
}

TEST(E2E, CounterWrapFromFourteenToZeroIsInSequence) {
  dp::E2ESender tx;
  tx.counter = 14;
  const auto cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 0)), dp::E2EStatus::kInitial);
  EXPECT_EQ(dp::e2e_check(cfg, st, feedback_frame(1, tx, 1)), dp::E2EStatus::kOk);
  EXPECT_EQ(st.last_counter, 0u);
}

TEST(E2E, CounterFifteenWithGoodCrcIsRejected) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  dp::e2e_check(cfg, st, feedback_frame(1, tx, 0));
  dp::Frame f = feedback_frame(1, tx, 1);
  f.data[1] = static_cast<uint8_t>(f.data[1] | 0x0F);
  f.data[0] = dp::e2e_crc(cfg.data_id, f);  // a faulty sender with a correct CRC
  EXPECT_EQ(dp::e2e_check(cfg, st, f), dp::E2EStatus::kWrongSequence);
}

TEST(E2E, NoFrameInACycleIsStaleAndCounted) {
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check_no_data(st), dp::E2EStatus::kNoNewData);
  EXPECT_EQ(dp::e2e_check_no_data(st), dp::E2EStatus::kNoNewData);
  EXPECT_EQ(st.counters.no_new_data, 2u);
  EXPECT_EQ(st.consecutive_no_data, 2u);
  dp::E2ESender tx;
  dp::e2e_check(dp::feedback_checker_config(1), st, feedback_frame(1, tx, 0));
  EXPECT_EQ(st.consecutive_no_data, 0u);
}

TEST(E2E, CorruptedFrameValueIsNeverDeliveredThroughReceive) {
  dp::E2ESender tx;
  const auto cfg = dp::feedback_checker_config(4);
  dp::E2ECheckerState st;
  dp::Feedback out;
  out.position_counts = -999;
  auto r = dp::receive_feedback(4, cfg, st, feedback_frame(4, tx, 10), out);
  EXPECT_EQ(r.status, dp::CodecStatus::kE2E);  // initial: synced, not delivered
  EXPECT_EQ(out.position_counts, -999);
  dp::Frame bad = feedback_frame(4, tx, 11);
  bad.data[3] ^= 0x10;
  r = dp::receive_feedback(4, cfg, st, bad, out);
  EXPECT_EQ(r.e2e, dp::E2EStatus::kWrongCrc);
  EXPECT_EQ(out.position_counts, -999);
  r = dp::receive_feedback(4, cfg, st, feedback_frame(4, tx, 12), out);
  EXPECT_EQ(r.status, dp::CodecStatus::kOk);
  EXPECT_EQ(r.e2e, dp::E2EStatus::kOkSomeLost);  // the corrupted one counts as lost
  EXPECT_EQ(out.position_counts, 12);
  // A frame with a foreign id is rejected before the checker and not counted.
  const uint32_t before = st.counters.wrong_crc;
  r = dp::receive_feedback(4, cfg, st, feedback_frame(5, tx, 13), out);
  EXPECT_EQ(r.status, dp::CodecStatus::kWrongId);
  EXPECT_EQ(st.counters.wrong_crc, before);
}

TEST(E2E, ProtectRejectsFramesTooShortForTheHeader) {
  dp::E2ESender tx;
  dp::Frame f;
  f.id = 0x181;
  f.len = 1;
  EXPECT_FALSE(dp::e2e_protect(tx, f));
  EXPECT_EQ(tx.counter, 0u);
}

// --- The cycle binding (e2e_check_bound) ---------------------------------------------------------

namespace {

// A TPDO1 of drive 1 bound to the cycle of SYNC counter s.
dp::Frame bound_feedback(uint8_t s, int32_t pos = 7) {
  dp::Feedback fb;
  fb.position_counts = pos;
  dp::Frame f;
  EXPECT_EQ(dp::encode_feedback_bound(1, fb, s, f), dp::CodecStatus::kOk);
  return f;
}

// The SYNC counter n cycles after s (overflow 240).
uint8_t after(uint8_t s, int n) {
  return static_cast<uint8_t>(((s - 1 + n) % 240 + 240) % 240 + 1);
}

}  // namespace

TEST(E2EBound, TheCounterOfCycleKIsItsSyncCounterModulo15) {
  for (int s = 1; s <= 240; ++s) {
    const dp::Frame f = bound_feedback(static_cast<uint8_t>(s));
    EXPECT_EQ(f.data[1] & 0x0F, s % 15) << s;
    EXPECT_EQ(f.data[0], dp::e2e_crc(dp::e2e_data_id(0x181), f)) << "CRC over the counter";
  }
  dp::Frame f;
  EXPECT_EQ(dp::encode_feedback_bound(1, dp::Feedback{}, 0, f), dp::CodecStatus::kInvalidField)
      << "no SYNC counter: nothing to bind to";
  dp::Frame g = bound_feedback(5);
  EXPECT_FALSE(dp::e2e_protect_counter(g, 15)) << "15 is never sent";
  EXPECT_TRUE(dp::sync_overflow_binds(240));
  EXPECT_TRUE(dp::sync_overflow_binds(15));
  EXPECT_FALSE(dp::sync_overflow_binds(0));
  EXPECT_FALSE(dp::sync_overflow_binds(100));
  EXPECT_FALSE(dp::sync_overflow_binds(255));
}

TEST(E2EBound, EveryOutcomeOnceInTheCycleOfItsSync) {
  const dp::E2ECheckerConfig cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  const uint8_t s = 100;
  // kOk: the first frame of the cycle, even the very first after start (no kInitial).
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s), s), dp::E2EStatus::kOk);
  // kRepeated: a second frame with a_k in the same cycle.
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s, 8), s), dp::E2EStatus::kRepeated);
  // kLate: the counters of the 7 cycles before.
  for (int d = 1; d <= 7; ++d) {
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(after(s, -d)), s), dp::E2EStatus::kLate)
        << d;
  }
  // kWrongSequence: 8..14 behind, i.e. 7..1 ahead of the cycle.
  for (int d = 8; d <= 14; ++d) {
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(after(s, -d)), s),
              dp::E2EStatus::kWrongSequence)
        << d;
  }
  // kWrongSequence: a CRC-good counter 15.
  dp::Frame f15 = bound_feedback(s);
  f15.data[1] = static_cast<uint8_t>((f15.data[1] & 0xF0u) | 0x0Fu);
  f15.data[0] = dp::e2e_crc(dp::e2e_data_id(0x181), f15);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, f15, s), dp::E2EStatus::kWrongSequence);
  // kWrongCrc, kWrongLength.
  dp::Frame bad = bound_feedback(s);
  bad.data[3] ^= 0x40;
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bad, s), dp::E2EStatus::kWrongCrc);
  dp::Frame shorter = bound_feedback(s);
  shorter.len = 7;
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, shorter, s), dp::E2EStatus::kWrongLength);
  // A frame for another Data ID (TPDO1 of node 2, bound to the same cycle).
  dp::Frame other;
  dp::encode_feedback_bound(2, dp::Feedback{}, s, other);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, other, s), dp::E2EStatus::kWrongCrc);
  const dp::E2ECounters& c = st.counters;
  EXPECT_EQ(c.ok, 1u);
  EXPECT_EQ(c.repeated, 1u);
  EXPECT_EQ(c.late, 7u);
  EXPECT_EQ(c.wrong_sequence, 8u);
  EXPECT_EQ(c.wrong_crc, 2u);
  EXPECT_EQ(c.wrong_length, 1u);
  EXPECT_EQ(c.initial, 0u);
  // The next cycle opens by itself with its SYNC counter: its frame is kOk, this one's late.
  const uint8_t s1 = after(s, 1);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s), s1), dp::E2EStatus::kLate);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s1), s1), dp::E2EStatus::kOk);
  EXPECT_FALSE(dp::e2e_deliverable(dp::E2EStatus::kLate));
}

TEST(E2EBound, TheCounterRunsOnAcrossTheWrapOfTheSyncCounter) {
  // 240 -> 1 gives a_k 0 -> 1: the frame of cycle 240 is one cycle late in cycle 1, not 15.
  const dp::E2ECheckerConfig cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  uint8_t s = 230;
  for (int k = 0; k < 500; ++k) {
    const uint8_t prev = s;
    s = dp::sync::next_counter(s, 240);
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(prev), s), dp::E2EStatus::kLate) << +s;
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s), s), dp::E2EStatus::kOk) << +s;
    EXPECT_EQ(bound_feedback(s).data[1] & 0x0F, ((bound_feedback(prev).data[1] & 0x0F) + 1) % 15)
        << +s;
  }
  EXPECT_EQ(st.counters.ok, 500u);
  EXPECT_EQ(st.counters.late, 500u);
  EXPECT_EQ(st.counters.wrong_sequence, 0u);
}

TEST(E2EBound, TheAliasingHorizonIs15Cycles) {
  // A frame exactly 15 n cycles late carries the counter of the cycle it arrives in: it is taken
  // as that cycle's frame (only once), and the cycle's own frame is then counted as repeated.
  // One 14 cycles late is a wrong sequence, 1..7 late.
  const dp::E2ECheckerConfig cfg = dp::feedback_checker_config(1);
  const uint8_t s = 50;
  for (int n : {15, 30, 225}) {
    dp::E2ECheckerState st;
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(after(s, -n), 1), s), dp::E2EStatus::kOk)
        << n;
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(s, 2), s), dp::E2EStatus::kRepeated);
  }
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(after(s, -14)), s),
            dp::E2EStatus::kWrongSequence);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(after(s, -16)), s), dp::E2EStatus::kLate);
}

TEST(E2EBound, OpeningTheSameCycleCounterAgainAcceptsItsFrameAgain) {
  // 0x1019 cycles later the SYNC counter comes back; an explicit open starts the new cycle even
  // when nothing was checked in between.
  const dp::E2ECheckerConfig cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(9), 9), dp::E2EStatus::kOk);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(9), 9), dp::E2EStatus::kRepeated);
  dp::e2e_open_cycle(st, 9);
  EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(9), 9), dp::E2EStatus::kOk);
}

TEST(E2EBound, WithoutASyncCounterNothingIsAccepted) {
  const dp::E2ECheckerConfig cfg = dp::feedback_checker_config(1);
  dp::E2ECheckerState st;
  for (int s = 1; s <= 15; ++s) {
    EXPECT_EQ(dp::e2e_check_bound(cfg, st, bound_feedback(static_cast<uint8_t>(s)), 0),
              dp::E2EStatus::kWrongSequence);
  }
}

TEST(E2EBound, ReceiveTheBoundFramesDeliversOnlyTheCyclesOwn) {
  const uint8_t s = 17;
  dp::E2ECheckerState st;
  dp::Feedback out;
  out.position_counts = -1;
  const auto cfg = dp::feedback_checker_config(1);
  auto r = dp::receive_feedback_bound(1, cfg, st, bound_feedback(after(s, -1), 99), s, out);
  EXPECT_EQ(r.status, dp::CodecStatus::kE2E);
  EXPECT_EQ(r.e2e, dp::E2EStatus::kLate);
  EXPECT_EQ(out.position_counts, -1) << "untouched";
  r = dp::receive_feedback_bound(1, cfg, st, bound_feedback(s, 42), s, out);
  EXPECT_EQ(r.status, dp::CodecStatus::kOk);
  EXPECT_EQ(out.position_counts, 42);
  dp::Frame cmd;
  ASSERT_EQ(dp::encode_command_bound(3, {0x0F, dp::SetpointKind::kVoltage, 1500}, s, cmd),
            dp::CodecStatus::kOk);
  dp::E2ECheckerState cs;
  dp::Command c;
  EXPECT_EQ(dp::receive_command_bound(3, dp::command_checker_config(3), cs, cmd, s, c).status,
            dp::CodecStatus::kOk);
  EXPECT_EQ(c.setpoint_raw, 1500);
  EXPECT_EQ(dp::receive_command_bound(3, dp::command_checker_config(3), cs, cmd, s, c).e2e,
            dp::E2EStatus::kRepeated);
  EXPECT_EQ(dp::encode_command_bound(3, {0, dp::SetpointKind::kVoltage, 0}, 0, cmd),
            dp::CodecStatus::kInvalidField);
}
