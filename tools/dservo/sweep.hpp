// The parameter grid of `dservo sweep`: which scenario keys take which values in each run, and
// the scenario file of one run (the base scenario with those keys overridden). No runs here
// (sweep_cmd.cpp runs them); this part is what the unit tests check.
//
// A key is a path into the scenario's YAML tree, segments split by '.', a list entry by its
// index in brackets: `controller.X_R_ratio`, `payload_change.mass_kg`,
// `joints[0].controller.zeta`. A map a path names but the base does not have is created; what
// the scenario reader does not know (a misspelt key, a value outside its range) is refused by
// the reader itself when the run's scenario is checked (sweep_scenario_text).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "scenario.hpp"

namespace dservo::tools {

// A bad --set, --random or key path, or a run's scenario the reader refuses; what() names the
// key (and for a run its parameters).
class SweepError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One `--set KEY=V1,V2,...`: the key and its values, in the order given.
struct SweepParam {
  std::string key;
  std::vector<std::string> values;
};

// Parses "KEY=V1,V2,..."; refuses an empty key, a missing '=', an empty value, a key given
// twice (against `earlier`).
SweepParam parse_sweep_param(const std::string& arg, const std::vector<SweepParam>& earlier = {});

// One run: the value of each parameter (values[i] belongs to params[i]).
using SweepPoint = std::vector<std::string>;

// Every combination, the first --set varying slowest and the last fastest (nested loops in
// the order given). No parameters: one run, the base scenario.
std::vector<SweepPoint> grid_points(const std::vector<SweepParam>& params);

// `n` runs, each parameter's value drawn uniformly from its list, independently per run, by
// a 64-bit Mersenne Twister seeded with `seed` (the same seed gives the same runs on every
// platform: the draw is the generator's output modulo the list's size, not a library
// distribution, whose algorithm the standard leaves open).
std::vector<SweepPoint> random_points(const std::vector<SweepParam>& params, long n, std::uint64_t seed);

// A deep copy of `base` with each params[i].key set to point[i]. Throws SweepError naming the
// key when the path cannot be followed: a segment through a value that is not a map (or for
// [i], not a list), an index past the list's end, an empty segment.
YAML::Node apply_point(const YAML::Node& base, const std::vector<SweepParam>& params, const SweepPoint& point);

// "controller.scheme=1, payload_change.mass_kg=2.5": a run's parameters in messages.
std::string describe_point(const std::vector<SweepParam>& params, const SweepPoint& point);

// The scenario file of one run: `base` (read from `base_file`) with the point applied, its
// model path made absolute (the file is written elsewhere) and its name given the run's id,
// checked by the scenario reader as `dservo run` reads it. Throws SweepError with the run's
// parameters and the reader's message ("FILE:LINE: FIELD: rule") when it refuses it. The
// reader's Scenario into `*checked` when given.
std::string sweep_scenario_text(const YAML::Node& base, const std::string& base_file, const std::vector<SweepParam>& params,
                                const SweepPoint& point, const std::string& run_id, const std::string& run_file,
                                Scenario* checked = nullptr);

}  // namespace dservo::tools
