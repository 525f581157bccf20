// What dservo-fw counts of its run, cycle by cycle: the tracking error over the cycles in which
// the loop ran (e = q_d - q, joint side) and the peak commanded voltage over all cycles.
#pragma once

#include <cmath>
#include <cstdint>

#include "dservo/joint/joint.hpp"

namespace dservo::app {

struct RunStats {
  uint64_t cycles = 0, running = 0;
  double max_abs_e_rad = 0, sum_e2_rad2 = 0, final_e_rad = 0, peak_v_V = 0;

  void add(const joint::Telemetry& t) {
    ++cycles;
    peak_v_V = std::fmax(peak_v_V, std::fabs(t.v_c_V));
    if (!t.running) return;
    ++running;
    max_abs_e_rad = std::fmax(max_abs_e_rad, std::fabs(t.e_rad));
    sum_e2_rad2 += t.e_rad * t.e_rad;
    final_e_rad = t.e_rad;
  }
  double rms_e_rad() const {
    return running ? std::sqrt(sum_e2_rad2 / static_cast<double>(running)) : 0.0;
  }
};

}  // namespace dservo::app
