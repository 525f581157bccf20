// A periodic timer on absolute deadlines (PosixClock: clock_nanosleep(CLOCK_MONOTONIC,
// TIMER_ABSTIME)), with overrun counting and wake-up latency statistics in fixed storage.
//
// Overruns. After waking for deadline D at time W, the late time is W - D. If it is at least
// one period, floor((W - D) / period) deadlines went by unserved: they are counted as missed
// (overruns()) and never made up for with a burst of back-to-back cycles. What comes next
// depends on the policy:
//   skip_missed (default): the next deadline is the first one of the original grid after W
//     (D + (missed + 1) * period): the loop keeps its phase, cycles stay aligned to the grid;
//   reanchor: the next deadline is W + period: the grid is moved to the late wake-up.
// The same accounting applies when the loop body itself ran longer than a period: wait()
// then returns at once and reports the missed deadlines.
#pragma once

#include <array>
#include <cstdint>

#include "dservo/hal/clock.h"

namespace dservo::hal {

enum class OverrunPolicy : std::uint8_t { skip_missed, reanchor };

// Wake-up latency (wake time - deadline) statistics: min/max/mean and a histogram of fixed
// size (kBuckets buckets of bucket_width_ns; the last bucket holds everything beyond).
class LatencyStats {
 public:
  static constexpr std::size_t kBuckets = 128;
  explicit LatencyStats(std::int64_t bucket_width_ns = 10'000) noexcept;
  void add(std::int64_t latency_ns) noexcept;
  void reset() noexcept;
  std::uint64_t samples() const noexcept { return samples_; }
  std::int64_t min_ns() const noexcept { return samples_ ? min_ns_ : 0; }
  std::int64_t max_ns() const noexcept { return samples_ ? max_ns_ : 0; }
  double mean_ns() const noexcept;
  // Upper edge of the bucket holding quantile q in [0, 1] (an upper bound of the true value;
  // the last bucket reports max_ns()).
  std::int64_t quantile_upper_ns(double q) const noexcept;
  std::int64_t bucket_width_ns() const noexcept { return bucket_width_ns_; }
  std::uint64_t bucket(std::size_t i) const noexcept { return buckets_[i]; }

 private:
  std::int64_t bucket_width_ns_;
  std::array<std::uint64_t, kBuckets> buckets_{};
  std::uint64_t samples_ = 0;
  std::int64_t min_ns_ = 0;
  std::int64_t max_ns_ = 0;
  long double sum_ns_ = 0;  // a double would lose ns resolution after ~10^7 samples
};

struct TimerTick {
  std::uint64_t cycle = 0;      // number of this served deadline, from 0
  TimeNs deadline_ns = 0;       // the deadline that was served
  TimeNs woke_ns = 0;           // when wait() returned
  std::int64_t latency_ns = 0;  // woke - deadline
  std::uint64_t missed = 0;     // deadlines skipped right before this one
};

class PeriodicTimer {
 public:
  // Precondition: period_ns > 0 (a non-positive period is treated as 1 ns). The clock must
  // outlive the timer.
  PeriodicTimer(Clock& clock, std::int64_t period_ns,
                OverrunPolicy policy = OverrunPolicy::skip_missed,
                std::int64_t histogram_bucket_ns = 10'000) noexcept;

  // First deadline one period from now / at the given instant.
  void start() noexcept;
  void start_at(TimeNs first_deadline_ns) noexcept;
  // Sleeps until the next deadline and accounts for it (see the file comment).
  TimerTick wait() noexcept;

  std::int64_t period_ns() const noexcept { return period_ns_; }
  TimeNs next_deadline_ns() const noexcept { return next_deadline_ns_; }
  std::uint64_t overruns() const noexcept { return overruns_; }
  std::uint64_t cycles() const noexcept { return cycle_; }
  const LatencyStats& latency() const noexcept { return latency_; }
  void reset_stats() noexcept;

 private:
  Clock& clock_;
  std::int64_t period_ns_;
  OverrunPolicy policy_;
  TimeNs next_deadline_ns_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint64_t cycle_ = 0;
  LatencyStats latency_;
};

}  // namespace dservo::hal
