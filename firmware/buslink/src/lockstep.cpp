#include "dservo/buslink/lockstep.hpp"

namespace dservo::buslink {

SyncSlot sync_slot(const proto::Frame& f) {
  proto::CobIdParts p;
  if (!proto::split_cob_id(f.id, p)) return SyncSlot::kBeforeSync;
  if (p.function == proto::FunctionCode::kTpdo1) return SyncSlot::kLast;
  if (p.function == proto::FunctionCode::kTpdo2) return SyncSlot::kAfterSync;
  return SyncSlot::kBeforeSync;
}

std::size_t order_cycle_start(const DriveBurst* bursts, std::size_t burst_count,
                              const proto::Frame* sync, proto::Frame* out, std::size_t cap) {
  std::size_t n = 0;
  const auto put = [&](const proto::Frame& f) {
    if (n < cap) out[n++] = f;
  };
  const auto put_slot = [&](const DriveBurst& b, SyncSlot slot) {
    for (std::size_t i = 0; i < b.count; ++i) {
      if (sync_slot(b.frames[i]) == slot) put(b.frames[i]);
    }
  };
  for (std::size_t d = 0; d < burst_count; ++d) put_slot(bursts[d], SyncSlot::kBeforeSync);
  if (sync != nullptr) put(*sync);
  for (std::size_t d = 0; d < burst_count; ++d) {
    put_slot(bursts[d], SyncSlot::kAfterSync);
    put_slot(bursts[d], SyncSlot::kLast);
  }
  return n;
}

}  // namespace dservo::buslink
