#include "dservo/buslink/frame_bridge.hpp"

#include <cstdio>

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

std::size_t describe(const BridgeCounters& c, char* buf, std::size_t size) {
  if (c.rejected == 0 || size == 0) return 0;
  const struct {
    const char* name;
    uint64_t n;
  } reasons[] = {{"extended", c.extended}, {"remote", c.remote},     {"fd", c.fd},
                 {"error", c.error},       {"id > 0x7FF", c.bad_id}, {"longer than 8", c.too_long}};
  int used = std::snprintf(buf, size,
                           "%llu frames on the bus were not classic base-format data frames of at "
                           "most 8 bytes and were not acted on (",
                           static_cast<unsigned long long>(c.rejected));
  const char* sep = "";
  for (const auto& r : reasons) {
    if (r.n == 0 || used < 0 || static_cast<std::size_t>(used) >= size) continue;
    used += std::snprintf(buf + used, size - static_cast<std::size_t>(used), "%s%s %llu", sep,
                          r.name, static_cast<unsigned long long>(r.n));
    sep = ", ";
  }
  if (used >= 0 && static_cast<std::size_t>(used) < size) {
    used += std::snprintf(buf + used, size - static_cast<std::size_t>(used), ")");
  }
  if (used < 0) return 0;
  return static_cast<std::size_t>(used) < size ? static_cast<std::size_t>(used) : size - 1;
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
