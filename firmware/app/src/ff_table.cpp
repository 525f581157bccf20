// The disturbance feedforward table reader (config.hpp has its format and error contract):
// a CSV of one row per control cycle, read line by line; the first refused line ends the read
// with its line number, field and rule.
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "config.hpp"
#include "dservo/input/input.hpp"

namespace dservo::app {
namespace {

std::string fmt(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

}  // namespace

ConfigResult parse_disturbance_table(const std::string& text, const std::string& file,
                                     double period_s, std::vector<double>& out) {
  std::vector<double> v;
  std::istringstream in(text);
  std::string line;
  int n = 0;
  bool header = false;
  auto err = [&](const std::string& field, const std::string& what) {
    return ConfigResult{false, file + ":" + std::to_string(n) + ": " + field + ": " + what};
  };
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      if (line != "t_s,d_Nm") {
        return err("header", "'" + input::excerpt(line) + "' must be exactly t_s,d_Nm");
      }
      header = true;
      continue;
    }
    const auto comma = line.find(',');
    if (comma == std::string::npos || line.find(',', comma + 1) != std::string::npos) {
      return err("row", "'" + input::excerpt(line) + "' must be two numbers: t_s,d_Nm");
    }
    char* end = nullptr;
    const std::string ts = line.substr(0, comma), ds = line.substr(comma + 1);
    const double t = std::strtod(ts.c_str(), &end);
    if (ts.empty() || *end != '\0' || !std::isfinite(t))
      return err("t_s", "'" + input::excerpt(ts) + "' is not a number");
    const double d = std::strtod(ds.c_str(), &end);
    if (ds.empty() || *end != '\0' || !std::isfinite(d))
      return err("d_Nm", "'" + input::excerpt(ds) + "' is not a finite number");
    const double expect = static_cast<double>(v.size()) * period_s;
    if (std::fabs(t - expect) > 1e-6 * period_s + 1e-12 * std::fabs(expect)) {
      return err("t_s", fmt(t) + " must be row index x period = " + fmt(expect) +
                            " s (one row per control cycle of " + fmt(period_s) + " s)");
    }
    if (!range::kDisturbance_Nm.contains(d)) {
      return err("d_Nm", fmt(d) + " outside the allowed range [" + fmt(range::kDisturbance_Nm.lo) +
                             ", " + fmt(range::kDisturbance_Nm.hi) + "] N m");
    }
    if (v.size() >= 100000000) return err("row", "more than 1e8 rows");
    v.push_back(d);
  }
  if (!header) return ConfigResult{false, file + ":1: header: missing (t_s,d_Nm)"};
  if (v.empty()) return ConfigResult{false, file + ":" + std::to_string(n) + ": row: no data rows"};
  out = std::move(v);
  return {true, ""};
}

}  // namespace dservo::app
