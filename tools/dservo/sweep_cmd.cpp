// `dservo sweep BASE.yaml --set KEY=V1,V2 ... [--grid | --random N --seed S] --jobs J --out DIR`:
// the base scenario run once per combination of the keys' values (sweep.hpp), J runs at a
// time. Each run is its own `dservo run RUN/scenario.yaml --engine inproc --json` child
// process: a run that crashes takes only itself down, and every number of a row is what
// `dservo run --json` printed for that run (RUN/run.json), so `dservo run RUN/scenario.yaml`
// alone reproduces a row. One CSV row per run in DIR/sweep.csv.
//
// Exit status: 0 every run ended as a run ends (clean, or a joint faulted: that is the row's
// result, not the sweep's), 1 a run crashed or gave no result (its row says so), 2 bad input
// (a key or value the scenario reader refuses, before anything runs).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "commands.hpp"
#include "config.hpp"
#include "engine_inproc.hpp"
#include "process.hpp"
#include "run.hpp"
#include "scenario.hpp"
#include "sweep.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

struct SweepOptions {
  std::string base, out_dir, engine = "inproc";
  std::vector<std::string> sets;
  bool grid = false;
  long random_n = 0;
  std::uint64_t seed = 1;
  unsigned jobs = 0;  // 0: the processors this process may use
  bool quiet = false;
};

struct RunSlot {
  std::string id;
  fs::path dir;
  SweepPoint point;
  double duration_s = 0;
  Child child;
  bool started = false, done = false;
  int exit_status = -1;  // dservo run's, or 128 + signal
};

// The row's numbers, from the run's `dservo run --json` output; the design's X_R of each
// joint from the firmware configuration the run wrote (the firmware's own reader computes it).
struct RunRow {
  std::vector<int> joints;
  std::vector<double> X_R, max_e, rms_e, final_e, peak_v;
  std::string faults;
  bool have_result = false;
  std::string problem;  // why there is no result
};

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

RunRow read_row(const RunSlot& r, const std::vector<int>& joints) {
  RunRow row;
  std::ifstream in(r.dir / "run.json");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    row.problem = fmt::format("no JSON result in {} ({})", (r.dir / "run.json").string(), e.what());
    return row;
  }
  for (const int jn : joints) {
    const nlohmann::json* found = nullptr;
    for (const auto& x : j.at("joints")) {
      if (x.at("joint").get<int>() == jn) found = &x;
    }
    if (found == nullptr) {
      row.problem = fmt::format("the result has no joint {}", jn);
      return row;
    }
    const nlohmann::json& x = *found;
    row.joints.push_back(jn);
    row.max_e.push_back(x.at("max_abs_error_rad").get<double>());
    row.rms_e.push_back(x.at("rms_error_rad").get<double>());
    row.final_e.push_back(x.at("final_error_rad").get<double>());
    row.peak_v.push_back(x.at("peak_voltage_V").get<double>());
    for (const auto& f : x.at("faults")) {
      if (f.at("after_run").get<bool>()) continue;  // the end of the run, not the run (run.hpp)
      const std::string cyc = f.at("first_cycle").is_null() ? std::string("?") : std::to_string(f.at("first_cycle").get<long>());
      row.faults += fmt::format("{}J{}:{}@{}", row.faults.empty() ? "" : " ", jn, f.at("kind").get<std::string>(), cyc);
    }
    app::AppConfig cfg;
    const app::ConfigResult cr = app::load_config((r.dir / fmt::format("joint{}.yaml", jn)).string(), cfg);
    row.X_R.push_back(cr.ok ? cfg.joint.design.X_R : 0.0);
  }
  row.have_result = true;
  return row;
}

int run_sweep(const SweepOptions& o) {
  const auto t_setup = Clock::now();
  install_stop_handler();  // Ctrl-C from here on ends the sweep with its rows (exit 1)
  // Setup: every run's scenario made and checked before the first one starts.
  std::vector<SweepParam> params;
  std::vector<SweepPoint> points;
  YAML::Node base;
  std::vector<int> joints;
  try {
    for (const std::string& s : o.sets) params.push_back(parse_sweep_param(s, params));
    if (o.grid && o.random_n > 0) throw SweepError("--grid and --random: give one of them");
    points = o.random_n > 0 ? random_points(params, o.random_n, o.seed) : grid_points(params);
    const Scenario b = load_scenario(o.base);  // the base itself as dservo run reads it
    for (const JointSpec& j : b.joints) joints.push_back(j.joint);
    base = YAML::LoadFile(o.base);
  } catch (const SweepError& e) {
    std::fprintf(stderr, "dservo sweep: %s\n", e.what());
    return kRunBadInput;
  } catch (const ScenarioError& e) {
    std::fprintf(stderr, "dservo sweep: %s\n", e.what());
    return kRunBadInput;
  } catch (const YAML::Exception& e) {
    std::fprintf(stderr, "dservo sweep: %s: %s\n", o.base.c_str(), e.what());
    return kRunBadInput;
  }
  const fs::path out = fs::absolute(o.out_dir);
  std::vector<std::unique_ptr<RunSlot>> runs;
  std::vector<std::string> texts;
  try {
    for (std::size_t i = 0; i < points.size(); ++i) {
      auto r = std::make_unique<RunSlot>();
      r->id = fmt::format("{:04d}", i);
      r->dir = out / "runs" / r->id;
      r->point = points[i];
      Scenario sc;
      texts.push_back(sweep_scenario_text(base, o.base, params, points[i], r->id, (r->dir / "scenario.yaml").string(), &sc));
      r->duration_s = sc.duration_s;
      std::vector<int> js;
      for (const JointSpec& j : sc.joints) js.push_back(j.joint);
      // What the engine refuses (realtime mode, bus faults in process) is bad input too.
      const std::string refusal = o.engine == "inproc" ? inproc_refusal(sc, sc.mode) : std::string();
      if (!refusal.empty()) throw SweepError(fmt::format("run {} ({}): {} (--engine inproc)", r->id, describe_point(params, points[i]), refusal));
      if (js != joints) throw SweepError(fmt::format("run {} ({}): drives other joints than the base scenario; a sweep's rows have one set of columns", r->id, describe_point(params, points[i])));
      runs.push_back(std::move(r));
    }
  } catch (const SweepError& e) {
    std::fprintf(stderr, "dservo sweep: %s\n", e.what());
    return kRunBadInput;
  }
  try {
    fs::remove_all(out / "runs");
    fs::remove(out / "sweep.csv");
    for (std::size_t i = 0; i < runs.size(); ++i) {
      fs::create_directories(runs[i]->dir);
      std::ofstream f(runs[i]->dir / "scenario.yaml");
      f << texts[i];
      if (!f) throw std::runtime_error("cannot write " + (runs[i]->dir / "scenario.yaml").string());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dservo sweep: %s: %s\n", out.string().c_str(), e.what());
    return kRunBadInput;
  }
  unsigned jobs = o.jobs;
  if (jobs == 0) {
    const long n = sysconf(_SC_NPROCESSORS_ONLN);
    jobs = n > 0 ? static_cast<unsigned>(n) : 1u;
  }
  const std::string self = (fs::path(self_dir()) / "dservo").string();
  if (!o.quiet) {
    std::fprintf(stderr, "dservo sweep: %zu runs of %s, %u at a time, engine %s, into %s\n", runs.size(), o.base.c_str(), jobs,
                 o.engine.c_str(), out.string().c_str());
  }

  // J runs at a time, each a `dservo run` child; the next starts as soon as one ends.
  const auto t0 = Clock::now();
  std::size_t next = 0, running = 0, finished = 0;
  bool interrupted = false;
  while (finished < runs.size()) {
    if (stop_requested()) {
      interrupted = true;
      break;
    }
    while (running < jobs && next < runs.size()) {
      RunSlot& r = *runs[next++];
      r.child = Child::spawn({self, "run", (r.dir / "scenario.yaml").string(), "--engine", o.engine, "--json", "--no-plot", "--quiet",
                              "--out", r.dir.string()},
                             (r.dir / "run.json").string(), (r.dir / "run.log").string(), "run " + r.id);
      r.started = true;
      ++running;
    }
    bool any = false;
    for (auto& rp : runs) {
      RunSlot& r = *rp;
      if (!r.started || r.done || r.child.running()) continue;
      r.done = true;
      r.exit_status = r.child.term_signal() != 0 ? 128 + r.child.term_signal() : r.child.status();
      --running;
      ++finished;
      any = true;
      if (!o.quiet) std::fprintf(stderr, "  run %s (%s): exit %d [%zu/%zu]\n", r.id.c_str(), describe_point(params, r.point).c_str(), r.exit_status, finished, runs.size());
    }
    if (!any) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (interrupted) {
    std::vector<Child*> live;
    for (auto& rp : runs) {
      if (rp->started && !rp->done) live.push_back(&rp->child);
    }
    stop_all(live, 2.0);
  }
  const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();

  // The rows, in run order.
  std::ostringstream csv;
  csv << "run";
  for (const SweepParam& p : params) csv << "," << csv_field(p.key);
  for (const int j : joints) {
    csv << fmt::format(",J{0}_X_R,J{0}_max_abs_error_rad,J{0}_rms_error_rad,J{0}_final_error_rad,J{0}_peak_voltage_V", j);
  }
  csv << ",faults,exit_status\n";
  long ok = 0, faulted = 0, crashed = 0, not_run = 0;
  double scenario_s = 0;
  for (auto& rp : runs) {
    RunSlot& r = *rp;
    csv << r.id;
    for (const std::string& v : r.point) csv << "," << csv_field(v);
    // dservo run's statuses that end with a result: 0, and 3 (a joint faulted, lagged or
    // ended disabled). Anything else is a crash or a run that did not happen.
    const bool complete = r.done && (r.exit_status == kRunOk || r.exit_status == kRunJointFailed);
    const RunRow row = complete ? read_row(r, joints) : RunRow{};
    for (std::size_t k = 0; k < joints.size(); ++k) {
      if (row.have_result) {
        csv << fmt::format(",{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}", row.X_R[k], row.max_e[k], row.rms_e[k], row.final_e[k], row.peak_v[k]);
      } else {
        csv << ",,,,,";
      }
    }
    std::string faults = row.faults;
    if (!r.done) {
      faults = r.started ? "stopped (interrupted)" : "not run (interrupted)";
      ++not_run;
    } else if (!row.have_result) {
      faults = complete ? row.problem : fmt::format("crashed: dservo run exit {} (see {})", r.exit_status, (r.dir / "run.log").string());
      ++crashed;
      if (!o.quiet) std::fprintf(stderr, "dservo sweep: run %s (%s): %s\n", r.id.c_str(), describe_point(params, r.point).c_str(), faults.c_str());
    } else {
      (r.exit_status == kRunOk ? ok : faulted) += 1;
      scenario_s += r.duration_s;
    }
    csv << "," << csv_field(faults) << "," << (r.done ? std::to_string(r.exit_status) : std::string()) << "\n";
  }
  {
    std::ofstream f(out / "sweep.csv");
    f << csv.str();
    if (!f) {
      std::fprintf(stderr, "dservo sweep: cannot write %s\n", (out / "sweep.csv").string().c_str());
      return kRunProcessFailed;
    }
  }
  const double setup_s = std::chrono::duration<double>(t0 - t_setup).count();
  std::printf("dservo sweep: %zu runs (%ld clean, %ld with a joint fault, %ld crashed, %ld stopped or not run), %u jobs, %.2f s wall (setup %.2f s)\n",
              runs.size(), ok, faulted, crashed, not_run, jobs, wall_s, setup_s);
  std::printf("  %.1f scenario-seconds in %.2f wall-seconds: %.2f scenario-seconds per wall-second\n", scenario_s, wall_s,
              wall_s > 0 ? scenario_s / wall_s : 0.0);
  std::printf("  rows %s\n", (out / "sweep.csv").string().c_str());
  return crashed > 0 || interrupted ? kRunProcessFailed : kRunOk;
}

}  // namespace

Runner add_sweep_command(CLI::App& app) {
  auto o = std::make_shared<SweepOptions>();
  CLI::App* c = app.add_subcommand("sweep", "Run a scenario over a grid (or a random sample) of parameter values, one CSV row per run");
  c->add_option("base", o->base, "base scenario file (host_sim/scenarios/*.yaml)")->required();
  c->add_option("--set", o->sets,
                "KEY=V1,V2,...: a scenario key path (controller.X_R_ratio, payload_change.mass_kg, joints[0].controller.zeta) and its values; repeat for more keys")
      ->allow_extra_args(false);  // one KEY=... per --set: the base may follow it
  c->add_flag("--grid", o->grid, "every combination of the values (the default)");
  c->add_option("--random", o->random_n, "N runs, each key's value drawn at random from its list")->check(CLI::PositiveNumber);
  c->add_option("--seed", o->seed, "seed of --random (default 1)");
  c->add_option("--jobs,-j", o->jobs, "runs at a time (default: the number of processors)")->check(CLI::Range(1u, 1024u));
  c->add_option("--engine", o->engine, "inproc (default) or processes, as dservo run --engine")->check(CLI::IsMember({"processes", "inproc"}));
  c->add_option("--out", o->out_dir, "folder for sweep.csv and runs/NNNN/ (each run's scenario.yaml and outputs)")->required();
  c->add_flag("--quiet", o->quiet, "no progress lines");
  c->footer("Exit status: 0 every run gave its result (a joint's fault is a result: the row's faults column), 1 a run\n"
            "crashed or gave no result, or Ctrl-C, 2 bad input (a key or a value the scenario reader refuses; nothing runs).");
  return [o] {
    try {
      return run_sweep(*o);
    } catch (const std::exception& e) {  // a child that cannot be started, a folder that cannot be read
      std::fprintf(stderr, "dservo sweep: %s\n", e.what());
      return kRunProcessFailed;
    }
  };
}

}  // namespace dservo::tools
