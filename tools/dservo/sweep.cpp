#include "sweep.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <random>

#include <fmt/format.h>

#include "scenario.hpp"

namespace dservo::tools {
namespace {

struct Segment {
  std::string key;
  bool indexed = false;
  std::size_t index = 0;
};

// "joints[0].controller.zeta" into {joints, [0]}, {controller}, {zeta}.
std::vector<Segment> split_path(const std::string& path) {
  std::vector<Segment> out;
  std::size_t at = 0;
  for (;;) {
    const std::size_t dot = path.find('.', at);
    std::string part = path.substr(at, dot == std::string::npos ? std::string::npos : dot - at);
    Segment s;
    const std::size_t br = part.find('[');
    if (br != std::string::npos) {
      const std::string digits = part.substr(br + 1, part.size() - br - 2);
      const bool ok = part.back() == ']' && !digits.empty() && digits.size() < 7 &&
                      std::all_of(digits.begin(), digits.end(), [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)) != 0; });
      if (!ok) throw SweepError(fmt::format("--set {}: '{}': a list entry is written NAME[INDEX], INDEX a whole number from 0", path, part));
      s.indexed = true;
      s.index = std::stoul(digits);
      part = part.substr(0, br);
    }
    if (part.empty()) throw SweepError(fmt::format("--set {}: an empty segment in the key (segments are split by '.')", path));
    s.key = part;
    out.push_back(s);
    if (dot == std::string::npos) break;
    at = dot + 1;
  }
  return out;
}

void set_path(YAML::Node root, const std::string& path, const std::string& value) {
  const std::vector<Segment> segs = split_path(path);
  YAML::Node n = root;
  std::string so_far;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const Segment& s = segs[i];
    if (n.IsDefined() && !(n.IsMap() || n.IsNull())) {
      throw SweepError(fmt::format("--set {}: {} is a value, not a map, in the base scenario: it has no key '{}'", path,
                                   so_far.empty() ? "the scenario" : so_far, s.key));
    }
    so_far += (i ? "." : "") + s.key;
    const bool last = i + 1 == segs.size();
    if (!s.indexed) {
      if (last) {
        n[s.key] = YAML::Load(value);
        return;
      }
      // reset, not =: assigning a yaml-cpp node writes through to what it refers to.
      n.reset(n[s.key]);
      continue;
    }
    YAML::Node list = n[s.key];
    if (!list.IsSequence()) throw SweepError(fmt::format("--set {}: {} is not a list in the base scenario", path, so_far));
    if (s.index >= list.size()) {
      throw SweepError(fmt::format("--set {}: {}[{}]: the base scenario's list has {} entries (allowed index: 0..{})", path, so_far, s.index,
                                   list.size(), list.size() == 0 ? 0 : list.size() - 1));
    }
    so_far += fmt::format("[{}]", s.index);
    if (last) {
      list[s.index] = YAML::Load(value);
      return;
    }
    n.reset(list[s.index]);
  }
}

}  // namespace

SweepParam parse_sweep_param(const std::string& arg, const std::vector<SweepParam>& earlier) {
  const std::size_t eq = arg.find('=');
  if (eq == std::string::npos || eq == 0) throw SweepError(fmt::format("--set {}: expected KEY=V1,V2,... (e.g. controller.X_R_ratio=2,4,8)", arg));
  SweepParam p;
  p.key = arg.substr(0, eq);
  split_path(p.key);  // refuses a malformed key before any run is made
  for (const SweepParam& e : earlier) {
    if (e.key == p.key) throw SweepError(fmt::format("--set {}: the key is given twice (give all its values in one --set)", p.key));
  }
  const std::string vals = arg.substr(eq + 1);
  std::size_t at = 0;
  for (;;) {
    const std::size_t comma = vals.find(',', at);
    const std::string v = vals.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    if (v.empty()) throw SweepError(fmt::format("--set {}: an empty value in '{}'", p.key, vals));
    p.values.push_back(v);
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
  return p;
}

std::vector<SweepPoint> grid_points(const std::vector<SweepParam>& params) {
  std::vector<SweepPoint> out(1);
  for (const SweepParam& p : params) {
    std::vector<SweepPoint> next;
    next.reserve(out.size() * p.values.size());
    for (const SweepPoint& a : out) {
      for (const std::string& v : p.values) {
        SweepPoint b = a;
        b.push_back(v);
        next.push_back(std::move(b));
      }
    }
    out = std::move(next);
  }
  return out;
}

std::vector<SweepPoint> random_points(const std::vector<SweepParam>& params, long n, std::uint64_t seed) {
  if (n < 1) throw SweepError(fmt::format("--random {}: allowed: a whole number >= 1", n));
  std::mt19937_64 gen(seed);
  std::vector<SweepPoint> out;
  for (long i = 0; i < n; ++i) {
    SweepPoint pt;
    for (const SweepParam& p : params) pt.push_back(p.values[static_cast<std::size_t>(gen() % p.values.size())]);
    out.push_back(std::move(pt));
  }
  return out;
}

YAML::Node apply_point(const YAML::Node& base, const std::vector<SweepParam>& params, const SweepPoint& point) {
  YAML::Node root = YAML::Clone(base);
  for (std::size_t i = 0; i < params.size(); ++i) set_path(root, params[i].key, point.at(i));
  return root;
}

std::string describe_point(const std::vector<SweepParam>& params, const SweepPoint& point) {
  std::string s;
  for (std::size_t i = 0; i < params.size(); ++i) s += fmt::format("{}{}={}", i ? ", " : "", params[i].key, point.at(i));
  return s.empty() ? "the base scenario" : s;
}

std::string sweep_scenario_text(const YAML::Node& base, const std::string& base_file, const std::vector<SweepParam>& params,
                                const SweepPoint& point, const std::string& run_id, const std::string& run_file,
                                Scenario* checked) {
  namespace fs = std::filesystem;
  YAML::Node root = apply_point(base, params, point);
  const std::string where = fmt::format("run {} ({})", run_id, describe_point(params, point));
  // The run's file lives in another folder: its model by absolute path, as the base's resolves.
  if (root.IsMap() && root["model"] && root["model"].IsScalar()) {
    const fs::path m = root["model"].as<std::string>();
    if (!m.is_absolute()) root["model"] = fs::absolute((fs::path(base_file).parent_path() / m).lexically_normal()).lexically_normal().string();
  }
  if (root.IsMap()) {
    const std::string name = root["name"] && root["name"].IsScalar() ? root["name"].as<std::string>() : fs::path(base_file).stem().string();
    root["name"] = name + "-" + run_id;
  }
  YAML::Emitter e;
  e << root;
  if (!e.good()) throw SweepError(fmt::format("{}: cannot write its scenario: {}", where, e.GetLastError()));
  std::string text = fmt::format("# dservo sweep: {} with {}\n", base_file, describe_point(params, point));
  text += e.c_str();
  text += "\n";
  try {
    Scenario sc = parse_scenario(text, run_file);
    if (checked != nullptr) *checked = std::move(sc);
  } catch (const ScenarioError& err) {
    throw SweepError(fmt::format("{}: {}", where, err.what()));
  }
  return text;
}

}  // namespace dservo::tools
