// Shared pieces of the dservo-sim subcommands.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "dservo/sim/model.hpp"
#include "dservo/sim/types.hpp"

namespace dservo::sim::cli {

/// A bad command-line value; main() prints it and exits with status 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Turns the values given to `flag` into a joint vector of the model's size, each finite and
/// within [lo, hi] (unit for the message). Throws UsageError naming the flag and the range.
JointVector joint_vector(const std::string& flag, const std::vector<double>& values,
                         const ArmModel& model, double lo, double hi, const std::string& unit);

}  // namespace dservo::sim::cli
