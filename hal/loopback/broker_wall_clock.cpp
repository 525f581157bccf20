// The broker on the wall clock (realtime runs, and every broker without --virtual-time):
// records are handled in the order the kernel queued them and submitted at CLOCK_MONOTONIC
// `now`; the model is advanced to `now`, and the poll loop sleeps until its next event, so a
// frame takes its worst-case bit time in real time.
#include "broker_impl.h"

namespace dservo::hal {

void LoopbackBroker::Impl::wall_clock_pass(TimeNs now) {
  const std::size_t ready = order_by_kernel_time();
  for (std::size_t i = 0; i < ready; ++i) {
    const Record& rec = records[order[i]];
    Client& c = clients[rec.slot];
    if (c.fd < 0 || c.tag != rec.tag) continue;  // the node left meanwhile
    CanFrame f;
    std::uint64_t consumed = 0;
    if (take_record(c, rec, f, consumed) == Taken::frame) model.submit(f, c.tag, now);
  }
  records.swap(spare);  // the records kept for the next pass are now at the front
  for (;;) {
    const std::size_t n = model.advance(now, batch.data(), batch.size());
    for (std::size_t i = 0; i < n; ++i) route(batch[i]);
    if (n < batch.size()) break;
  }
  flush(true);
}

std::int64_t LoopbackBroker::Impl::wall_clock_wait_ns(TimeNs now) const {
  if (carry > 0) return 0;
  TimeNs event = 0;
  if (!model.next_event(event)) return -1;
  const std::int64_t wait = elapsed_ns(event, now);
  return wait < 0 ? 0 : wait;
}

}  // namespace dservo::hal
