#include "dservo/buslink/frame_bridge.hpp"

namespace dservo::buslink {

namespace {

void bump(uint64_t& c) {
  if (c != UINT64_MAX) ++c;
}

}  // namespace

FrameCheck check_protocol_frame(const hal::CanFrame& h) {
  if ((h.flags & hal::kCanFlagIde) != 0) return FrameCheck::kExtended;
  if ((h.flags & hal::kCanFlagRtr) != 0) return FrameCheck::kRemote;
  if ((h.flags & hal::kCanFlagFdf) != 0) return FrameCheck::kFd;
  if ((h.flags & hal::kCanFlagErr) != 0) return FrameCheck::kError;
  if (h.id > protocol::kMaxStandardId) return FrameCheck::kBadId;
  if (h.len > protocol::kClassicMaxLen) return FrameCheck::kTooLong;
  return FrameCheck::kOk;
}

bool to_protocol(const hal::CanFrame& h, protocol::Frame& out) {
  if (check_protocol_frame(h) != FrameCheck::kOk) return false;
  protocol::Frame f;
  f.id = h.id;
  f.len = h.len;
  for (std::size_t i = 0; i < f.len; ++i) f.data[i] = h.data[i];
  out = f;
  return true;
}

bool to_hal(const protocol::Frame& f, hal::CanFrame& out) {
  if (f.id > protocol::kMaxStandardId || f.len > protocol::kClassicMaxLen) return false;
  hal::CanFrame h;
  h.id = f.id;
  h.len = f.len;
  for (std::size_t i = 0; i < f.len; ++i) h.data[i] = f.data[i];
  out = h;
  return true;
}

bool FrameBridge::to_protocol(const hal::CanFrame& h, protocol::Frame& out) {
  const FrameCheck c = check_protocol_frame(h);
  if (c == FrameCheck::kOk) return buslink::to_protocol(h, out);
  bump(counters_.rejected);
  switch (c) {
    case FrameCheck::kExtended:
      bump(counters_.extended);
      break;
    case FrameCheck::kRemote:
      bump(counters_.remote);
      break;
    case FrameCheck::kFd:
      bump(counters_.fd);
      break;
    case FrameCheck::kError:
      bump(counters_.error);
      break;
    case FrameCheck::kBadId:
      bump(counters_.bad_id);
      break;
    case FrameCheck::kTooLong:
    case FrameCheck::kOk:
      bump(counters_.too_long);
      break;
  }
  return false;
}

hal::Status filter_table(const CobIdList& ids, hal::CanFilterTable& out) {
  out.clear();
  for (std::size_t i = 0; i < ids.count; ++i) {
    const hal::Status s = out.add(hal::CanFilter{ids.ids[i], hal::kCanStdIdMask, 0});
    if (s != hal::Status::ok) return s;
  }
  return hal::Status::ok;
}

}  // namespace dservo::buslink
