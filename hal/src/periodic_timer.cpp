#include "dservo/hal/periodic_timer.h"

namespace dservo::hal {

LatencyStats::LatencyStats(std::int64_t bucket_width_ns) noexcept
    : bucket_width_ns_(bucket_width_ns > 0 ? bucket_width_ns : 1) {}

void LatencyStats::add(std::int64_t latency_ns) noexcept {
  if (samples_ == 0 || latency_ns < min_ns_) min_ns_ = latency_ns;
  if (samples_ == 0 || latency_ns > max_ns_) max_ns_ = latency_ns;
  ++samples_;
  sum_ns_ += static_cast<long double>(latency_ns);
  std::int64_t b = latency_ns < 0 ? 0 : latency_ns / bucket_width_ns_;
  if (b >= static_cast<std::int64_t>(kBuckets)) b = static_cast<std::int64_t>(kBuckets) - 1;
  ++buckets_[static_cast<std::size_t>(b)];
}

void LatencyStats::reset() noexcept {
  buckets_.fill(0);
  samples_ = 0;
  min_ns_ = max_ns_ = 0;
  sum_ns_ = 0;
}

double LatencyStats::mean_ns() const noexcept {
  return samples_ ? static_cast<double>(sum_ns_ / static_cast<long double>(samples_)) : 0.0;
}

std::int64_t LatencyStats::quantile_upper_ns(double q) const noexcept {
  if (samples_ == 0) return 0;
  if (q < 0.0) q = 0.0;
  if (q > 1.0) q = 1.0;
  // The smallest bucket by which at least ceil(q * n) samples are counted.
  const auto needed_f = q * static_cast<double>(samples_);
  auto needed = static_cast<std::uint64_t>(needed_f);
  if (static_cast<double>(needed) < needed_f) ++needed;
  if (needed == 0) needed = 1;
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < kBuckets; ++i) {
    seen += buckets_[i];
    if (seen >= needed) {
      if (i == kBuckets - 1) return max_ns_;
      const std::int64_t edge = static_cast<std::int64_t>(i + 1) * bucket_width_ns_;
      return edge < max_ns_ ? edge : max_ns_;
    }
  }
  return max_ns_;
}

PeriodicTimer::PeriodicTimer(Clock& clock, std::int64_t period_ns, OverrunPolicy policy,
                             std::int64_t histogram_bucket_ns) noexcept
    : clock_(clock),
      period_ns_(period_ns > 0 ? period_ns : 1),
      policy_(policy),
      latency_(histogram_bucket_ns) {}

void PeriodicTimer::start() noexcept {
  start_at(add_ns(clock_.now_ns(), period_ns_));
}

void PeriodicTimer::start_at(TimeNs first_deadline_ns) noexcept {
  next_deadline_ns_ = first_deadline_ns;
  cycle_ = 0;
}

TimerTick PeriodicTimer::wait() noexcept {
  const TimeNs deadline = next_deadline_ns_;
  clock_.sleep_until(deadline);
  const TimeNs woke = clock_.now_ns();
  TimerTick tick;
  tick.cycle = cycle_++;
  tick.deadline_ns = deadline;
  tick.woke_ns = woke;
  tick.latency_ns = elapsed_ns(woke, deadline);
  latency_.add(tick.latency_ns);
  const std::int64_t late = tick.latency_ns > 0 ? tick.latency_ns : 0;
  const auto missed = static_cast<std::uint64_t>(late / period_ns_);
  tick.missed = missed;
  overruns_ += missed;
  if (policy_ == OverrunPolicy::skip_missed) {
    // Stay on the original grid: the first grid point strictly after the wake-up.
    next_deadline_ns_ = deadline + (missed + 1) * static_cast<std::uint64_t>(period_ns_);
  } else {
    next_deadline_ns_ = missed > 0 ? add_ns(woke, period_ns_) : add_ns(deadline, period_ns_);
  }
  return tick;
}

void PeriodicTimer::reset_stats() noexcept {
  overruns_ = 0;
  latency_.reset();
}

}  // namespace dservo::hal
