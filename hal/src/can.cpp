#include "dservo/hal/can.h"

namespace dservo::hal {

const char* to_string(Status status) noexcept {
  switch (status) {
    case Status::ok:
      return "ok";
    case Status::timeout:
      return "timeout";
    case Status::invalid_frame:
      return "invalid frame";
    case Status::invalid_argument:
      return "invalid argument";
    case Status::not_supported:
      return "not supported";
    case Status::no_space:
      return "no space";
    case Status::bus_off:
      return "bus off";
    case Status::disconnected:
      return "disconnected";
    case Status::no_device:
      return "no device";
    case Status::io_error:
      return "i/o error";
  }
  return "unknown";
}

const char* to_string(CanBusState state) noexcept {
  switch (state) {
    case CanBusState::error_active:
      return "error-active";
    case CanBusState::error_warning:
      return "error-warning";
    case CanBusState::error_passive:
      return "error-passive";
    case CanBusState::bus_off:
      return "bus-off";
    case CanBusState::stopped:
      return "stopped";
  }
  return "unknown";
}

namespace {
constexpr std::uint8_t kFdLengths[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
}

std::uint8_t can_dlc_to_len(std::uint8_t dlc) noexcept {
  return kFdLengths[dlc & 0x0f];
}

std::uint8_t can_len_to_dlc(std::size_t len) noexcept {
  for (std::uint8_t dlc = 0; dlc < 16; ++dlc) {
    if (kFdLengths[dlc] >= len) return dlc;
  }
  return 15;
}

bool can_len_valid(std::size_t len, bool fd) noexcept {
  if (len <= kCanMaxLen) return true;
  if (!fd || len > kCanFdMaxLen) return false;
  return kFdLengths[can_len_to_dlc(len)] == len;
}

Status check_frame(const CanFrame& frame, bool fd_allowed) noexcept {
  if ((frame.flags & ~kCanFlagsAll) != 0) return Status::invalid_frame;
  if ((frame.flags & kCanFlagErr) != 0) return Status::invalid_frame;  // only the bus makes them
  const bool ext = (frame.flags & kCanFlagIde) != 0;
  if (frame.id > (ext ? kCanExtIdMask : kCanStdIdMask)) return Status::invalid_frame;
  const bool fdf = (frame.flags & kCanFlagFdf) != 0;
  if (!fdf && (frame.flags & (kCanFlagBrs | kCanFlagEsi)) != 0) return Status::invalid_frame;
  if (fdf && (frame.flags & kCanFlagRtr) != 0) return Status::invalid_frame;
  if (!can_len_valid(frame.len, fdf)) return Status::invalid_frame;
  if (fdf && !fd_allowed) return Status::not_supported;
  return Status::ok;
}

bool can_filter_matches(const CanFilter& filter, const CanFrame& frame) noexcept {
  if ((frame.flags & kCanFlagErr) != 0) return false;
  const bool frame_ext = (frame.flags & kCanFlagIde) != 0;
  const bool filter_ext = (filter.flags & kCanFilterIde) != 0;
  if (frame_ext != filter_ext) return false;
  return ((frame.id ^ filter.id) & filter.mask) == 0;
}

Status CanFilterTable::add(const CanFilter& filter) noexcept {
  const std::uint32_t limit = (filter.flags & kCanFilterIde) != 0 ? kCanExtIdMask : kCanStdIdMask;
  if (filter.id > limit || filter.mask > limit || (filter.flags & ~kCanFilterIde) != 0) {
    return Status::invalid_argument;
  }
  if (count_ == filters_.size()) return Status::no_space;
  filters_[count_++] = filter;
  return Status::ok;
}

bool CanFilterTable::accepts(const CanFrame& frame) const noexcept {
  if ((frame.flags & kCanFlagErr) != 0) return false;
  if (count_ == 0) return true;
  for (std::size_t i = 0; i < count_; ++i) {
    if (can_filter_matches(filters_[i], frame)) return true;
  }
  return false;
}

void apply_error_frame(const CanFrame& frame, CanBusState& state,
                       CanErrorCounters& counters) noexcept {
  if ((frame.flags & kCanFlagErr) == 0) return;
  ++counters.error_frames;
  const std::uint32_t cls = frame.id;
  if ((cls & kCanErrCounters) != 0 && frame.len >= 8) {
    counters.tx_errors = frame.data[6];
    counters.rx_errors = frame.data[7];
  }
  if ((cls & kCanErrBusOff) != 0) {
    state = CanBusState::bus_off;
    return;
  }
  if ((cls & kCanErrRestarted) != 0) state = CanBusState::error_active;
  if ((cls & kCanErrCtrl) != 0 && frame.len >= 2) {
    const std::uint8_t c = frame.data[1];
    if ((c & (kCanErrCtrlRxPassive | kCanErrCtrlTxPassive)) != 0) {
      state = CanBusState::error_passive;
    } else if ((c & (kCanErrCtrlRxWarning | kCanErrCtrlTxWarning)) != 0) {
      state = CanBusState::error_warning;
    } else if ((c & kCanErrCtrlActive) != 0) {
      state = CanBusState::error_active;
    }
    if ((c & kCanErrCtrlRxOverflow) != 0) ++counters.rx_dropped;
  }
}

}  // namespace dservo::hal
