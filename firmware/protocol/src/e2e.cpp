#include "dservo/protocol/e2e.hpp"

namespace dservo::protocol {
namespace {

// Bitwise, MSB first, polynomial 0x1D (x^8 + x^4 + x^3 + x^2 + 1). A table would be faster;
// at 10 bytes per frame and a handful of frames per ms the loop costs well under a microsecond
// on a Cortex-M4 and needs no 256-byte table in flash.
constexpr uint8_t kPoly = 0x1Du;

constexpr uint8_t crc8_byte(uint8_t crc, uint8_t byte) {
  crc = static_cast<uint8_t>(crc ^ byte);
  for (int bit = 0; bit < 8; ++bit) {
    crc = (crc & 0x80u) != 0 ? static_cast<uint8_t>((crc << 1) ^ kPoly)
                             : static_cast<uint8_t>(crc << 1);
  }
  return crc;
}

void saturating_increment(uint32_t& c, uint32_t by = 1u) {
  c = (c > UINT32_MAX - by) ? UINT32_MAX : c + by;
}

// The gate both checks open with: the configured length, then the CRC over the Data ID. A
// frame that fails is counted under its reason, which goes to `status`.
bool frame_intact(const E2ECheckerConfig& config, E2ECheckerState& state, const Frame& frame,
                  E2EStatus& status) {
  if (frame.len != config.frame_len || frame.len < 2 || frame.len > kClassicMaxLen) {
    status = E2EStatus::kWrongLength;
    saturating_increment(state.counters.wrong_length);
    return false;
  }
  if (frame.data[0] != e2e_crc(config.data_id, frame)) {
    status = E2EStatus::kWrongCrc;
    saturating_increment(state.counters.wrong_crc);
    return false;
  }
  return true;
}

}  // namespace

uint8_t crc8_update(uint8_t crc_register, const uint8_t* data, std::size_t len) {
  for (std::size_t i = 0; i < len; ++i) crc_register = crc8_byte(crc_register, data[i]);
  return crc_register;
}

uint8_t crc8_sae_j1850(const uint8_t* data, std::size_t len) {
  return crc8_finish(crc8_update(kCrc8Init, data, len));
}

uint8_t e2e_crc(uint16_t data_id, const Frame& frame) {
  const uint8_t id_bytes[2] = {static_cast<uint8_t>(data_id & 0xFFu),
                               static_cast<uint8_t>(data_id >> 8)};
  uint8_t reg = crc8_update(kCrc8Init, id_bytes, 2);
  const std::size_t len = frame.len > kClassicMaxLen ? kClassicMaxLen : frame.len;
  if (len > 1) reg = crc8_update(reg, frame.data.data() + 1, len - 1);
  return crc8_finish(reg);
}

bool e2e_protect(E2ESender& sender, Frame& frame) {
  if (frame.len < 2 || frame.len > kClassicMaxLen) return false;
  if (sender.counter >= kAliveCounterModulo) sender.counter = 0;  // repair a corrupt state
  frame.data[1] = static_cast<uint8_t>((frame.data[1] & 0xF0u) | sender.counter);
  frame.data[0] = e2e_crc(e2e_data_id(frame.id), frame);
  sender.counter = static_cast<uint8_t>((sender.counter + 1u) % kAliveCounterModulo);
  return true;
}

E2EStatus e2e_check(const E2ECheckerConfig& config, E2ECheckerState& state, const Frame& frame) {
  state.consecutive_no_data = 0;
  E2EStatus status = E2EStatus::kNoNewData;  // every path below sets it
  if (frame_intact(config, state, frame, status)) {
    const uint8_t counter = static_cast<uint8_t>(frame.data[1] & kAliveCounterMask);
    const uint8_t max_delta = config.max_delta < 1u
                                  ? 1u
                                  : (config.max_delta > kAliveCounterModulo - 1u
                                         ? static_cast<uint8_t>(kAliveCounterModulo - 1u)
                                         : config.max_delta);
    if (counter >= kAliveCounterModulo) {
      // 15 is never sent: a CRC-good 15 means a faulty sender. Not a reference.
      status = E2EStatus::kWrongSequence;
      saturating_increment(state.counters.wrong_sequence);
    } else if (!state.synced) {
      status = E2EStatus::kInitial;
      saturating_increment(state.counters.initial);
      state.synced = true;
      state.last_counter = counter;
    } else {
      const uint8_t delta = static_cast<uint8_t>(
          (counter + kAliveCounterModulo - state.last_counter) % kAliveCounterModulo);
      if (delta == 0u) {
        status = E2EStatus::kRepeated;
        saturating_increment(state.counters.repeated);
      } else if (delta == 1u) {
        status = E2EStatus::kOk;
        saturating_increment(state.counters.ok);
        state.last_counter = counter;
      } else if (delta <= max_delta) {
        status = E2EStatus::kOkSomeLost;
        saturating_increment(state.counters.ok_some_lost);
        saturating_increment(state.counters.lost_frames, static_cast<uint32_t>(delta - 1u));
        state.last_counter = counter;
      } else {
        status = E2EStatus::kWrongSequence;
        saturating_increment(state.counters.wrong_sequence);
        state.last_counter = counter;  // resynchronise on the next consecutive frame
      }
    }
  }
  state.last_status = status;
  return status;
}

bool e2e_protect_counter(Frame& frame, uint8_t counter) {
  if (frame.len < 2 || frame.len > kClassicMaxLen || counter >= kAliveCounterModulo) return false;
  frame.data[1] = static_cast<uint8_t>((frame.data[1] & 0xF0u) | counter);
  frame.data[0] = e2e_crc(e2e_data_id(frame.id), frame);
  return true;
}

void e2e_open_cycle(E2ECheckerState& state, uint8_t sync_counter) {
  state.open_sync_counter = sync_counter;
  state.accepted_in_cycle = false;
}

E2EStatus e2e_check_bound(const E2ECheckerConfig& config, E2ECheckerState& state,
                          const Frame& frame, uint8_t sync_counter) {
  if (sync_counter != state.open_sync_counter) e2e_open_cycle(state, sync_counter);
  state.consecutive_no_data = 0;
  E2EStatus status = E2EStatus::kNoNewData;  // every path below sets it
  if (frame_intact(config, state, frame, status)) {
    const uint8_t counter = static_cast<uint8_t>(frame.data[1] & kAliveCounterMask);
    const uint8_t expected = bound_counter(sync_counter);
    // Cycles the frame's counter is behind a_k, 0..14 (a counter of 15 is never sent).
    const uint8_t behind = static_cast<uint8_t>(
        (expected + kAliveCounterModulo - counter % kAliveCounterModulo) % kAliveCounterModulo);
    if (sync_counter == 0u || counter >= kAliveCounterModulo) {
      status = E2EStatus::kWrongSequence;
      saturating_increment(state.counters.wrong_sequence);
    } else if (behind == 0u) {
      if (state.accepted_in_cycle) {
        status = E2EStatus::kRepeated;
        saturating_increment(state.counters.repeated);
      } else {
        status = E2EStatus::kOk;
        saturating_increment(state.counters.ok);
        state.accepted_in_cycle = true;
      }
    } else if (behind <= kBoundLateCycles) {
      status = E2EStatus::kLate;
      saturating_increment(state.counters.late);
    } else {
      status = E2EStatus::kWrongSequence;
      saturating_increment(state.counters.wrong_sequence);
    }
  }
  state.last_status = status;
  return status;
}

E2EStatus e2e_check_no_data(E2ECheckerState& state) {
  saturating_increment(state.counters.no_new_data);
  saturating_increment(state.consecutive_no_data);
  state.last_status = E2EStatus::kNoNewData;
  return E2EStatus::kNoNewData;
}

}  // namespace dservo::protocol
