// The ranges of the model-file fields, shared by the YAML reader (which adds file and line)
// and validate_model (models built in code).
#pragma once

#include <cmath>
#include <limits>
#include <sstream>
#include <string>

namespace dservo::sim::detail {

/// An interval rule on a scalar: lo < x, lo <= x, x < hi, x <= hi (either side may be open
/// ended), optionally "nonzero" and "integer".
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_inclusive = true;
  bool hi_inclusive = true;

  bool contains(double x) const {
    if (!std::isfinite(x)) return false;
    const bool lo_ok = lo_inclusive ? x >= lo : x > lo;
    const bool hi_ok = hi_inclusive ? x <= hi : x < hi;
    return lo_ok && hi_ok;
  }

  std::string describe() const {
    std::ostringstream s;
    s.precision(12);
    const bool has_lo = std::isfinite(lo);
    const bool has_hi = std::isfinite(hi);
    if (has_lo && has_hi) {
      s << "must be in " << (lo_inclusive ? "[" : "(") << lo << ", " << hi
        << (hi_inclusive ? "]" : ")");
    } else if (has_lo) {
      s << "must be " << (lo_inclusive ? ">= " : "> ") << lo;
    } else if (has_hi) {
      s << "must be " << (hi_inclusive ? "<= " : "< ") << hi;
    } else {
      s << "must be a finite number";
    }
    return s.str();
  }
};

inline Range positive(double hi = std::numeric_limits<double>::infinity()) {
  return Range{0.0, hi, false, true};
}
inline Range non_negative(double hi = std::numeric_limits<double>::infinity()) {
  return Range{0.0, hi, true, true};
}
inline Range closed(double lo, double hi) {
  return Range{lo, hi, true, true};
}

// The rules themselves (units in the field names).
inline const Range kLength = closed(-100.0, 100.0);
inline const Range kAngle = closed(-100.0, 100.0);
inline const Range kMass = non_negative(1e5);
inline const Range kInertia = closed(-1e5, 1e5);
inline const Range kGravity = closed(-100.0, 100.0);
inline const Range kGearMagnitude = closed(1.0, 1e4);
inline const Range kRotorInertia = positive(10.0);
inline const Range kNonNegativeSmall = non_negative(1e3);
inline const Range kPositiveSmall = positive(1e3);
inline const Range kElectrical = positive(1e5);
inline const Range kEncoderCpr = closed(1.0, 1073741824.0);
inline const Range kTime = non_negative(1e6);
inline const Range kHoldingTorque = non_negative(1e6);
inline const Range kBrakeDelay = non_negative(10.0);

inline const char* kGearRule = "must be nonzero with |k_r| in [1, 10000] (sign = direction)";
inline const char* kInertiaRule =
    "must be a symmetric positive semidefinite inertia tensor (eigenvalues >= 0)";
inline const char* kAxisRule = "must be a unit vector (|axis| = 1 within 1e-6)";

inline std::string format_number(double x) {
  std::ostringstream s;
  s.precision(12);
  s << x;
  return s.str();
}

}  // namespace dservo::sim::detail
