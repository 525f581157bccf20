// The broker on virtual time (lockstep, --virtual-time): frames and the nodes' wait reports
// feed the VirtualTimeBus; whenever it has a wave due, the wave is carried and handed over at
// once, one write per receiver. No timer: the loop sleeps until a node writes, or until the
// settle deadline that detects a dead node.
#include "broker_impl.h"

namespace dservo::hal {

void LoopbackBroker::Impl::virtual_time_pass(TimeNs wall_now) {
  // A node's records in the order it sent them; the order between nodes does not matter here
  // (a wave orders its frames by arbitration).
  for (std::size_t i = 0; i < batch_count; ++i) {
    const Record& rec = records[i];
    Client& c = clients[rec.slot];
    if (c.fd < 0 || c.tag != rec.tag) continue;  // the node left meanwhile
    CanFrame f;
    std::uint64_t consumed = 0;
    switch (take_record(c, rec, f, consumed)) {
      case Taken::frame:
        (void)vbus.frame_from(c.tag, f);  // a full collection is counted by the bus
        break;
      case Taken::wait:
        vbus.node_waiting(c.tag, consumed);
        break;
      case Taken::control:
      case Taken::rejected:
        break;
    }
  }
  batch_count = 0;
  carry = 0;
  while (vbus.wave_due(wall_now)) {
    for (;;) {
      const std::size_t n = vbus.run_wave(batch.data(), batch.size());
      for (std::size_t i = 0; i < n; ++i) route(batch[i]);
      if (n < batch.size()) break;
    }
    flush(false);  // also tells the bus what each node was given: busy until they report
  }
  // Frames held for their own sender go once nothing else will come for it: when the bus has
  // nothing to carry and every node has settled (or the settle deadline stalled the rest).
  if (!vbus.carrying()) {
    if (!held_for_sender()) {
      vbus.stop_waiting();  // nothing waits for the nodes: no deadline
    } else if (vbus.all_settled(wall_now)) {
      flush(true);
    }
  }
}

bool LoopbackBroker::Impl::held_for_sender() const {
  for (const Outbox& box : outboxes) {
    if (box.count > 0 && !box.others) return true;
  }
  return false;
}

std::int64_t LoopbackBroker::Impl::virtual_time_wait_ns(TimeNs wall_now) const {
  TimeNs at = 0;
  if (!vbus.settle_deadline(at)) return -1;
  const std::int64_t wait = elapsed_ns(at, wall_now);
  return wait < 0 ? 0 : wait;
}

}  // namespace dservo::hal
