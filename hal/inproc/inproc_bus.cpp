// In-process bus: endpoints of one process share a named hub; one mutex per hub gives the
// global frame order (see inproc_bus.h for why a lock is acceptable here).
#include "dservo/hal/inproc_bus.h"

#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <vector>

namespace dservo::hal {

namespace {

class InprocEndpoint;

struct Hub {
  std::mutex mutex;
  std::vector<InprocEndpoint*> endpoints;  // guarded by mutex
};

std::mutex& registry_mutex() {
  static std::mutex m;
  return m;
}
std::map<std::string, std::weak_ptr<Hub>>& registry() {
  static std::map<std::string, std::weak_ptr<Hub>> r;
  return r;
}

TimeNs steady_now_ns() {
  return static_cast<TimeNs>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::steady_clock::now().time_since_epoch())
                                 .count());
}

class InprocEndpoint final : public CanBus {
 public:
  InprocEndpoint(std::shared_ptr<Hub> hub, std::string name, const CanBusOptions& options)
      : hub_(std::move(hub)),
        name_(std::move(name)),
        options_(options),
        ring_(options.rx_queue_frames > 0 ? options.rx_queue_frames : 1) {
    std::lock_guard<std::mutex> lock(hub_->mutex);
    hub_->endpoints.push_back(this);
  }

  ~InprocEndpoint() override {
    std::lock_guard<std::mutex> lock(hub_->mutex);
    auto& eps = hub_->endpoints;
    for (auto it = eps.begin(); it != eps.end(); ++it) {
      if (*it == this) {
        eps.erase(it);
        break;
      }
    }
  }

  Status send(const CanFrame& frame, Timeout /*timeout: never blocks*/) noexcept override {
    const Status s = check_frame(frame, options_.fd);
    std::lock_guard<std::mutex> lock(hub_->mutex);
    if (s != Status::ok) {
      ++counters_.tx_rejected;
      return s;
    }
    const TimeNs now = steady_now_ns();
    for (InprocEndpoint* ep : hub_->endpoints) {
      if (ep == this && !options_.receive_own) continue;
      ep->deliver_locked(frame, now);
    }
    return Status::ok;
  }

  Status receive(CanFrame& frame, Timeout timeout) noexcept override {
    std::unique_lock<std::mutex> lock(hub_->mutex);
    auto ready = [this] { return count_ > 0; };
    if (!ready()) {
      if (timeout.is_no_wait()) return Status::timeout;
      if (timeout.is_forever()) {
        cv_.wait(lock, ready);
      } else if (!cv_.wait_for(lock, std::chrono::nanoseconds(timeout.ns), ready)) {
        return Status::timeout;
      }
    }
    frame = ring_[head_];
    head_ = (head_ + 1) % ring_.size();
    --count_;
    return Status::ok;
  }

  Status set_filters(const CanFilterTable& filters) noexcept override {
    std::lock_guard<std::mutex> lock(hub_->mutex);
    filters_ = filters;
    return Status::ok;
  }

  CanBusState state() const noexcept override { return CanBusState::error_active; }
  CanErrorCounters counters() const noexcept override {
    std::lock_guard<std::mutex> lock(hub_->mutex);
    return counters_;
  }
  bool fd_enabled() const noexcept override { return options_.fd; }
  const char* name() const noexcept override { return name_.c_str(); }

 private:
  // Called with the hub mutex held: receiver-side semantics (FD capability, filters, queue).
  void deliver_locked(const CanFrame& frame, TimeNs now) {
    if ((frame.flags & kCanFlagFdf) != 0 && !options_.fd) return;
    if (!filters_.accepts(frame)) return;
    if (count_ == ring_.size()) {
      ++counters_.rx_dropped;
      return;
    }
    CanFrame& slot = ring_[(head_ + count_) % ring_.size()];
    slot = frame;
    slot.timestamp_ns = now;
    ++count_;
    cv_.notify_one();
  }

  std::shared_ptr<Hub> hub_;
  std::string name_;
  CanBusOptions options_;
  CanFilterTable filters_;      // guarded by hub mutex
  std::vector<CanFrame> ring_;  // allocated once
  std::size_t head_ = 0;
  std::size_t count_ = 0;
  std::condition_variable cv_;
  CanErrorCounters counters_;
};

}  // namespace

OpenResult open_inproc(const std::string& name, const CanBusOptions& options) {
  OpenResult r;
  if (name.empty()) {
    r.status = Status::invalid_argument;
    r.error = "inproc: empty bus name (use inproc:NAME)";
    return r;
  }
  std::shared_ptr<Hub> hub;
  {
    std::lock_guard<std::mutex> lock(registry_mutex());
    auto& slot = registry()[name];
    hub = slot.lock();
    if (!hub) {
      hub = std::make_shared<Hub>();
      slot = hub;
    }
  }
  r.bus = std::make_unique<InprocEndpoint>(std::move(hub), "inproc:" + name, options);
  return r;
}

}  // namespace dservo::hal
