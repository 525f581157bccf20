#include "sim_port.hpp"

namespace dservo::sim {

void SimPort::send(const protocol::Frame& f, std::uint64_t log_cycle) {
  hal::CanFrame h;
  if (!buslink::to_hal(f, h) || bus_.send(h, hal::Timeout::from_ms(100)) != hal::Status::ok) {
    ++send_failures_;
    return;
  }
  recorder_.sent(h, log_cycle);
  if (own_echo_ && !core_.router().is_own(h.id) && echo_head_ - echo_tail_ < echo_.size()) {
    echo_[echo_head_++ % echo_.size()] = h;
  }
}

bool SimPort::own_copy(const hal::CanFrame& h) {
  if (echo_head_ == echo_tail_) return false;
  const hal::CanFrame& e = echo_[echo_tail_ % echo_.size()];
  if (e.id != h.id || e.len != h.len || ((e.flags ^ h.flags) & hal::kCanFlagIde) != 0) return false;
  for (std::size_t i = 0; i < h.len && i < h.data.size(); ++i) {
    if (e.data[i] != h.data[i]) return false;
  }
  ++echo_tail_;
  return true;
}

bool SimPort::receive_one(std::int64_t wait_ns) {
  hal::CanFrame h;
  const hal::Status st = bus_.receive(h, hal::Timeout::from_ns(wait_ns));
  if (st == hal::Status::timeout) return false;
  if (st != hal::Status::ok) {
    if (st == hal::Status::disconnected) lost_ = true;
    return false;
  }
  const bool own = core_.router().is_own(h.id) || own_copy(h);
  recorder_.received(h, own, core_.cycle());
  if (own) return true;
  protocol::Frame f;
  if (!bridge_.to_protocol(h, f)) return true;  // counted, never acted on
  send(core_.on_frame(f));
  return true;
}

void SimPort::linger(hal::Clock& clock, std::int64_t duration_ns) {
  const hal::TimeNs t0 = clock.now_ns();
  while (!lost_ && hal::elapsed_ns(clock.now_ns(), t0) < duration_ns) {
    hal::CanFrame h;
    if (bus_.receive(h, hal::Timeout::from_ns(5'000'000)) != hal::Status::ok) continue;
    recorder_.received(h, core_.router().is_own(h.id) || own_copy(h), core_.cycle());
  }
}

}  // namespace dservo::sim
