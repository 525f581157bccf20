#include "cli_common.hpp"

#include <fmt/format.h>

#include <cmath>

namespace dservo::sim::cli {

JointVector joint_vector(const std::string& flag, const std::vector<double>& values,
                         const ArmModel& model, double lo, double hi, const std::string& unit) {
  const auto n = static_cast<std::size_t>(model.dof());
  if (values.size() != n) {
    throw UsageError(fmt::format("{}: expected {} values (one per joint of '{}'), got {}", flag, n,
                                 model.name, values.size()));
  }
  JointVector v(model.dof());
  for (std::size_t i = 0; i < n; ++i) {
    const double x = values[i];
    if (!std::isfinite(x) || x < lo || x > hi) {
      throw UsageError(
          fmt::format("{}: value {} (joint {}) = {}: must be a finite number in "
                      "[{}, {}] {}",
                      flag, i + 1, i + 1, x, lo, hi, unit));
    }
    v[static_cast<Eigen::Index>(i)] = x;
  }
  return v;
}

}  // namespace dservo::sim::cli
