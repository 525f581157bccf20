// `dservo run SCENARIO`: the whole system as a user runs it. Starts the bus (the loopback
// broker where the kernel has no CAN), the simulator acting as the drives, and one firmware
// process per driven joint; watches every one of them until the simulator has run the
// scenario; stops every process it started (at once when one of them dies before the end);
// prints the table and the outcome (run_format.cpp, run_outcome.cpp) and writes telemetry, a
// candump log and a plot. Exit status: run.hpp, kRun*.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "engine_inproc.hpp"
#include "plan.hpp"
#include "process.hpp"
#include "run.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/realtime.h"
#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// dservo-sim's exit status when it ran every cycle but a joint's drive faulted, lagged or
// ended disabled (host_sim/README.md): the run is complete, dservo run judges it.
constexpr int kSimJointFailed = 3;

// How long a firmware that exited by itself waits to be called the end of the run (below).
constexpr double kEndGrace_s = 0.3;

std::string find_program(const std::string& name, const std::string& subdir) {
  // Beside dservo in the build tree (tools/dservo/..), or on PATH.
  const fs::path here = self_dir();
  for (const fs::path& p : {here / name, here.parent_path().parent_path() / subdir / name}) {
    if (fs::exists(p)) return p.string();
  }
  throw std::runtime_error("cannot find " + name + " (looked beside " + here.string() + " and in " + subdir + ")");
}

std::string last_line_of(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  }
  return last.size() > 300 ? last.substr(0, 300) + "..." : last;
}

// The options `dservo-sim run --help` lists, so that a scenario naming an injection this
// build's simulator does not have is refused before anything runs.
std::string simulator_help(const std::string& sim, const fs::path& out) {
  const std::string file = (out / "sim-help.txt").string();
  Child h = Child::spawn({sim, "run", "--help"}, file, file);
  h.wait(10.0);
  std::ifstream in(file);
  std::stringstream ss;
  ss << in.rdbuf();
  std::error_code ec;
  fs::remove(file, ec);
  return ss.str();
}

// The simulator's options for the scenario's injections (`faults:`).
std::vector<std::string> injection_args(const Scenario& s, const std::string& sim, const fs::path& out) {
  std::vector<std::string> args;
  if (s.sim_faults.empty()) return args;
  const std::string help = simulator_help(sim, out);
  for (const SimFaultSpec& f : s.sim_faults) {
    // The option must be there as a word of its own (--stall, not --stall-something).
    bool found = false;
    for (std::size_t at = help.find(f.option); at != std::string::npos; at = help.find(f.option, at + 1)) {
      const std::size_t end = at + f.option.size();
      found |= end == help.size() || !(std::isalnum(static_cast<unsigned char>(help[end])) || help[end] == '-' || help[end] == '_');
    }
    if (!found) {
      throw ScenarioError(fmt::format("{}:{}: {}: this build's dservo-sim run has no {} option ({})", s.file, f.line, f.key == "inject_frames" ? f.key : "faults." + f.key,
                                      f.option, sim));
    }
    args.push_back(f.option);
    args.push_back(f.value);
  }
  return args;
}

struct Processes {
  std::vector<Child> all;  // broker (if any), simulator, the firmware in the order of s.joints
  std::size_t sim = 0, first_fw = 0;
  bool has_broker = false;
};

// How the processes that were stopped ended, for the failure message.
std::vector<std::string> how_the_others_ended(Processes& p, const Child* failed) {
  std::vector<std::string> out;
  for (Child& c : p.all) {
    if (&c == failed) continue;
    out.push_back(fmt::format("{} ({}, pid {}) {}", c.role(), c.name(), c.started_pid(), c.how_it_ended()));
  }
  return out;
}

// Which of the processes that have ended is the cause: one killed by a signal first (the
// others follow it: a simulator whose bus went away exits by itself), then the broker, then a
// firmware, then the simulator.
Child* first_failure(Processes& p, bool sim_done) {
  std::vector<Child*> ended;
  for (std::size_t i = 0; i < p.all.size(); ++i) {
    if (i != p.sim && !p.all[i].running()) ended.push_back(&p.all[i]);  // broker, then the firmware
  }
  if (!sim_done && !p.all[p.sim].running()) ended.push_back(&p.all[p.sim]);
  for (Child* c : ended) {
    if (c->term_signal() != 0) return c;
  }
  return ended.empty() ? nullptr : ended.front();
}

// Stops every process still running within about a second: the firmware and the simulator
// together (each firmware disables its drive, the simulator writes its files), the bus last.
double stop_everything(Processes& p) {
  const auto t0 = Clock::now();
  std::vector<Child*> first, last;
  for (std::size_t i = 0; i < p.all.size(); ++i) (i == 0 && p.has_broker ? last : first).push_back(&p.all[i]);
  stop_all(first, 0.6);
  stop_all(last, 0.3);
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

BusChoice choose_bus(const std::string& requested) {
  BusChoice c;
  if (!requested.empty()) {
    c.spec = requested;
    c.reason = "as requested (--bus)";
  } else if (hal::kernel_has_can() && hal::interface_exists("vcan0")) {
    c.spec = "socketcan:vcan0";
    c.reason = "the kernel has CAN and vcan0 exists";
  } else {
    c.spec = fmt::format("loopback:dservo-{}", getpid());
    c.reason = hal::kernel_has_can() ? "the kernel has CAN but no vcan0 (create it: sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0)"
                                     : "this kernel has no CAN; the loopback bus has SocketCAN's frame semantics";
  }
  c.loopback = c.spec.rfind("loopback:", 0) == 0;
  if (c.loopback) c.loopback_name = c.spec.substr(9, c.spec.find('?') == std::string::npos ? std::string::npos : c.spec.find('?') - 9);
  return c;
}

RunResult run_scenario(const RunOptions& o) {
  const Scenario s = load_scenario(o.scenario);
  const sim::ArmModel model = sim::load_model_file(s.model);
  const auto drives = sim::drive_design_data(model);
  const JointTrajectories traj(s, model.dof());
  const std::string mode = o.mode.empty() ? s.mode : o.mode;
  // Absolute: the firmware configurations name their tables, and a relative path there would
  // resolve against the configuration's own folder.
  const fs::path out =
      fs::absolute(o.out_dir.empty() ? fs::path("runs") / s.name : fs::path(o.out_dir));
  const bool inproc = o.engine == "inproc";
  if (inproc) {
    if (!o.bus.empty()) throw ScenarioError("--bus " + o.bus + ": the in-process engine has no bus to choose (--engine processes)");
    const std::string why = inproc_refusal(s, mode);
    if (!why.empty()) throw ScenarioError(why);
  }
  fs::create_directories(out);
  const BusChoice bus = inproc ? BusChoice{"inproc", "one process, no bus", "", false} : choose_bus(o.bus);
  if (!s.bus_faults.empty() && !bus.loopback) {
    throw ScenarioError(fmt::format("{}:{}: bus_faults: only the loopback bus injects faults, and the bus is {} (run without --bus, or with --bus loopback:NAME)",
                                    s.file, s.bus_faults.front().line, bus.spec));
  }
  const std::string sim_program = inproc ? std::string() : find_program("dservo-sim", "host_sim");
  const std::vector<std::string> injections = inproc ? std::vector<std::string>() : injection_args(s, sim_program, out);
  if (!o.quiet) std::fprintf(stderr, "dservo run: %s, %s, bus %s (%s)\n", s.name.c_str(), mode.c_str(), bus.spec.c_str(), bus.reason.c_str());

  // The planned model-based feedforward, one table per joint (at run time no joint reads
  // another's data).
  std::map<int, std::string> tables;
  bool any_model_ff = false;
  for (const JointSpec& j : s.joints) any_model_ff |= j.controller.model_feedforward;
  if (any_model_ff) {
    const auto paths = write_coupling_tables(s, (out / "plan").string());
    for (std::size_t i = 0; i < s.joints.size(); ++i) tables[s.joints[i].joint] = paths[i];
  }

  // One firmware configuration per joint, from the scenario and the model's drive data.
  std::vector<std::string> configs;
  for (const JointSpec& j : s.joints) {
    const std::string cfg = (out / fmt::format("joint{}.yaml", j.joint)).string();
    write_firmware_config(s, j, model, drives[static_cast<std::size_t>(j.joint - 1)],
                          tables.count(j.joint) ? tables[j.joint] : std::string(), cfg);
    configs.push_back(cfg);
  }
  // Outputs of an earlier run in the same folder must not be read as this run's.
  for (const char* f : {"plant.csv", "sim-summary.json", "candump.log", "telemetry.csv"}) fs::remove(out / f);
  for (const JointSpec& j : s.joints) {
    fs::remove(out / fmt::format("fw{}-summary.json", j.joint));
    fs::remove(out / fmt::format("fw{}.csv", j.joint));
  }

  RunResult result;
  result.out_dir = out.string();
  result.bus = bus.spec;
  result.mode = mode;
  if (o.rt_priority > 0) {
    hal::RtConfig rc;
    rc.fifo_priority = o.rt_priority;
    const hal::RtReport rr = hal::setup_realtime(rc);
    if (!rr.fifo.ok) throw ScenarioError("--rt-priority: " + rr.fifo.message);
    result.rt_priority = o.rt_priority;
  }
  if (inproc) {
    std::vector<double> q0;
    for (int i = 0; i < model.dof(); ++i) q0.push_back(traj.joint(i, 0.0).q);
    install_stop_handler();
    const auto t_start = Clock::now();
    run_inproc(s, model, q0, configs, out);
    if (stop_requested()) {
      result.failure.failed = true;
      result.failure.who = "dservo run";
      result.failure.how = "was interrupted (SIGINT or SIGTERM)";
      result.failure.at_s = std::chrono::duration<double>(Clock::now() - t_start).count();
    }
    collect_results(s, result);
    result.outcome = judge(s, result);
    return result;
  }
  install_stop_handler();
  Processes p;
  const auto t0 = Clock::now();
  try {
    if (bus.loopback) {
      std::vector<std::string> broker = {find_program("dservo-canbus", "hal"), bus.loopback_name, "--bitrate",
                                         fmt::format("{}", static_cast<long>(s.bus_bitrate)), "--die-with-parent"};
      if (mode == "lockstep") {
        // The simulator holds time (it sends the SYNC): the bus runs on its clock.
        broker.insert(broker.end(), {"--virtual-time", "--sync-period-us", fmt::format("{}", std::llround(s.period_s * 1e6))});
      }
      for (const BusFaultSpec& f : s.bus_faults) broker.insert(broker.end(), {"--fault", f.rule});
      if (!s.bus_faults.empty()) broker.insert(broker.end(), {"--seed", fmt::format("{}", s.bus_fault_seed)});
      p.all.push_back(Child::spawn(broker, "", (out / "canbus.log").string(), "the loopback bus broker"));
      p.has_broker = true;
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    std::string joints_arg, init_q;
    for (const JointSpec& j : s.joints) joints_arg += (joints_arg.empty() ? "" : ",") + std::to_string(j.joint);
    for (int i = 0; i < model.dof(); ++i) init_q += (i ? "," : "") + fmt::format("{:.17g}", traj.joint(i, 0.0).q);
    std::vector<std::string> sim_args = {sim_program, "run", "--model", s.model, "--bus", bus.spec,
                                         "--joints", joints_arg, "--mode", mode,
                                         "--duration-s", fmt::format("{:.17g}", s.duration_s),
                                         "--period-s", fmt::format("{:.17g}", s.period_s), "--initial-q", init_q,
                                         "--telemetry", (out / "plant.csv").string(),
                                         "--summary", (out / "sim-summary.json").string(),
                                         "--candump", (out / "candump.log").string()};
    if (s.has_payload_change) {
      sim_args.push_back("--payload-change");
      sim_args.push_back(fmt::format("{:.17g}:{:.17g}", s.payload_change_time_s, s.payload_change_mass_kg));
    }
    if (s.cycle_deadline_ms > 0) sim_args.insert(sim_args.end(), {"--cycle-deadline-ms", fmt::format("{:.17g}", s.cycle_deadline_ms)});
    sim_args.insert(sim_args.end(), injections.begin(), injections.end());
    p.sim = p.all.size();
    p.all.push_back(Child::spawn(sim_args, "", (out / "sim.log").string(), "the simulator"));
    p.first_fw = p.all.size();
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      const int j = s.joints[i].joint;
      p.all.push_back(Child::spawn({find_program("dservo-fw", "firmware/app"), "--config", configs[i], "--bus", bus.spec,
                                    "--mode", mode, "--summary", (out / fmt::format("fw{}-summary.json", j)).string(),
                                    "--telemetry", (out / fmt::format("fw{}.csv", j)).string()},
                                   "", (out / fmt::format("fw{}.log", j)).string(), fmt::format("the firmware of joint {}", j)));
    }
  } catch (...) {
    stop_everything(p);
    throw;
  }

  // Watch every process until the simulator has run the scenario. Any other that ends first,
  // or a simulator that ends in any other way, is a failure of the run: noticed within a few
  // milliseconds, every other process stopped at once.
  double last_progress = 0, first_exit_s = -1;
  Child* failed = nullptr;
  bool completed = false;
  for (;;) {
    const double el = std::chrono::duration<double>(Clock::now() - t0).count();
    if (stop_requested()) {
      result.failure.failed = true;
      result.failure.who = "dservo run";
      result.failure.how = "was interrupted (SIGINT or SIGTERM)";
      result.failure.at_s = el;
      break;
    }
    Child& sim = p.all[p.sim];
    const bool sim_running = sim.running();
    const bool sim_done = !sim_running && sim.term_signal() == 0 && (sim.status() == 0 || sim.status() == kSimJointFailed);
    failed = first_failure(p, sim_done);
    // A firmware that exits by itself (not by a signal) may be ending with the run: its own
    // supervision notices the last SYNC's silence while the simulator is still writing its
    // files. Give the simulator kEndGrace_s to finish; if it does, the run is complete (the
    // firmware's faults are then judged by their cycles), else the firmware failed it.
    bool only_firmware_exits = failed != nullptr;
    for (std::size_t i = 0; i < p.all.size(); ++i) {
      if (i == p.sim || p.all[i].running()) continue;
      only_firmware_exits &= i >= p.first_fw && p.all[i].term_signal() == 0;
    }
    if (only_firmware_exits && (sim_running || sim_done)) {
      if (first_exit_s < 0) first_exit_s = el;
      if (sim_done) {
        for (std::size_t i = p.first_fw; i < p.all.size(); ++i) {
          if (!p.all[i].running()) {
            result.notes.push_back(fmt::format("{} ({}, pid {}) {} at the end of the run, {:.3f} s before the simulator", p.all[i].role(),
                                               p.all[i].name(), p.all[i].started_pid(), p.all[i].how_it_ended(), el - first_exit_s));
          }
        }
        completed = true;
        break;
      }
      if (el - first_exit_s < kEndGrace_s) {
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
    }
    if (failed != nullptr) {
      // A simulator that exited by itself because its bus went away names the broker's death,
      // not its own, when the broker is gone too.
      if (failed == &sim && p.has_broker && !p.all[0].running()) failed = &p.all[0];
      result.failure.failed = true;
      result.failure.who = fmt::format("{} ({}, pid {})", failed->role(), failed->name(), failed->started_pid());
      result.failure.how = failed->how_it_ended();
      result.failure.log_file = failed->log_file();
      result.failure.at_s = first_exit_s >= 0 ? first_exit_s : el;  // when it ended, not when the grace ran out
      break;
    }
    if (sim_done) {
      completed = true;
      break;
    }
    if (!o.quiet && el - last_progress >= 2.0) {
      last_progress = el;
      std::ifstream tel(out / "plant.csv");
      std::size_t lines = 0;
      std::string line;
      while (std::getline(tel, line)) ++lines;
      const double cycles = static_cast<double>(lines) / static_cast<double>(s.joints.size());
      std::fprintf(stderr, "  ... %.1f s elapsed, about %.0f%% of %.2f s simulated\n", el,
                   100.0 * cycles * s.period_s / s.duration_s, s.duration_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (completed) {
    // Stop the firmware (each disables its drive first on SIGTERM), then the bus.
    std::vector<Child*> fws;
    for (std::size_t i = p.first_fw; i < p.all.size(); ++i) fws.push_back(&p.all[i]);
    stop_all(fws, 5.0);
    for (std::size_t i = p.first_fw; i < p.all.size(); ++i) {
      const int sig = p.all[i].term_signal();
      // Ended by SIGTERM (or exited) is the normal end; another signal is a crash at the end.
      if (sig != 0 && sig != SIGTERM) {
        result.failure.failed = true;
        result.failure.who = fmt::format("{} ({}, pid {})", p.all[i].role(), p.all[i].name(), p.all[i].started_pid());
        result.failure.how = p.all[i].how_it_ended() + " when it was stopped after the run";
        result.failure.log_file = p.all[i].log_file();
        result.failure.at_s = std::chrono::duration<double>(Clock::now() - t0).count();
        failed = &p.all[i];
        break;
      }
    }
    stop_everything(p);
  } else {
    result.failure.stopped_s = stop_everything(p);
    result.failure.others = how_the_others_ended(p, failed);
  }
  if (failed != nullptr) result.failure.last_words = last_line_of(failed->log_file());

  collect_results(s, result);
  result.outcome = judge(s, result);
  return result;
}

Runner add_run_command(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  auto json = std::make_shared<bool>(false);
  auto no_plot = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand("run", "Run a scenario: simulator + one firmware process per joint on a bus");
  c->add_option("scenario", o->scenario, "scenario file (host_sim/scenarios/*.yaml)")->required();
  c->add_option("--bus", o->bus, "bus: socketcan:IFACE or loopback:NAME (default: vcan0 if the kernel has it, else loopback)");
  c->add_option("--mode", o->mode, "lockstep or realtime (default: the scenario's)")->check(CLI::IsMember({"lockstep", "realtime"}));
  c->add_option("--engine", o->engine, "processes: the bus, the simulator and one dservo-fw per joint (default); inproc: all of it in this one process (lockstep only)")
      ->check(CLI::IsMember({"processes", "inproc"}));
  c->add_option("--out", o->out_dir, "folder for telemetry, logs and plot (default runs/NAME)");
  c->add_flag("--json", *json, "print the results as one JSON object");
  c->add_flag("--no-plot", *no_plot, "do not draw the plot");
  c->add_flag("--quiet", o->quiet, "no progress lines");
  c->add_option("--rt-priority", o->rt_priority,
                "SCHED_FIFO priority 1..99 for the run and every process it starts (root or CAP_SYS_NICE; realtime mode on a shared machine)")
      ->check(CLI::Range(1, 99));
  c->footer("Exit status: 0 the run went as it should (every joint clean, or as the scenario's expect: says), 1 a process\n"
            "failed (died, killed, could not start; Ctrl-C), 2 bad input, 3 a joint faulted, lagged or ended disabled\n"
            "where the scenario does not expect it, or an expected fault did not come in its window.");
  return [o, json, no_plot] {
    try {
      const RunResult r = run_scenario(*o);
      bool any_rows = false;
      for (const JointResult& j : r.joints) any_rows |= j.samples > 0;
      if (!*no_plot && any_rows) plot_run(r.out_dir, o->quiet || *json);
      const std::string outcome = format_outcome(r);
      if (*json) {
        std::printf("%s\n", to_json(r).dump(2).c_str());
        std::fputs(outcome.c_str(), stderr);
      } else {
        std::printf("%s", format_table(r).c_str());
        std::printf("telemetry %s/telemetry.csv, candump log %s/candump.log\n", r.out_dir.c_str(), r.out_dir.c_str());
        std::fputs(outcome.c_str(), stdout);
      }
      return r.outcome.status;
    } catch (const ScenarioError& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return kRunBadInput;
    } catch (const sim::ModelError& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return kRunBadInput;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return kRunProcessFailed;
    }
  };
}

}  // namespace dservo::tools
