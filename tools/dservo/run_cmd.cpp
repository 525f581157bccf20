// `dservo run SCENARIO`: the whole system as a user runs it. Starts the bus (the loopback
// broker where the kernel has no CAN), the simulator acting as the drives, and one firmware
// process per driven joint; waits for the run; stops every process it started; prints the
// table of tracking errors and writes telemetry, a candump log and a plot.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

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
#include "plan.hpp"
#include "process.hpp"
#include "run.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/protocol/bus_load.hpp"
#include "dservo/sim/design.hpp"
#include "dservo/sim/model.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

namespace {

std::string find_program(const std::string& name, const std::string& subdir) {
  // Beside dservo in the build tree (tools/dservo/..), or on PATH.
  const fs::path here = self_dir();
  for (const fs::path& p : {here / name, here.parent_path().parent_path() / subdir / name}) {
    if (fs::exists(p)) return p.string();
  }
  throw std::runtime_error("cannot find " + name + " (looked beside " + here.string() + " and in " + subdir + ")");
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  if (!f) return nlohmann::json();
  try {
    return nlohmann::json::parse(f);
  } catch (const std::exception&) {
    return nlohmann::json();
  }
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
  fs::create_directories(out);
  const BusChoice bus = choose_bus(o.bus);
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

  install_stop_handler();
  std::vector<Child> procs;
  RunResult result;
  result.out_dir = out.string();
  result.bus = bus.spec;
  result.mode = mode;
  try {
    if (bus.loopback) {
      std::vector<std::string> broker = {find_program("dservo-canbus", "hal"), bus.loopback_name, "--bitrate",
                                         fmt::format("{}", static_cast<long>(s.bus_bitrate)), "--die-with-parent"};
      if (mode == "lockstep") {
        // The simulator holds time (it sends the SYNC): the bus runs on its clock.
        broker.insert(broker.end(), {"--virtual-time", "--sync-period-us", fmt::format("{}", std::llround(s.period_s * 1e6))});
      }
      procs.push_back(Child::spawn(broker, "", (out / "canbus.log").string()));
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
    std::string joints_arg, init_q;
    for (const JointSpec& j : s.joints) joints_arg += (joints_arg.empty() ? "" : ",") + std::to_string(j.joint);
    for (int i = 0; i < model.dof(); ++i) init_q += (i ? "," : "") + fmt::format("{:.17g}", traj.joint(i, 0.0).q);
    std::vector<std::string> sim_args = {find_program("dservo-sim", "host_sim"), "run", "--model", s.model, "--bus", bus.spec,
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
    procs.push_back(Child::spawn(sim_args, "", (out / "sim.log").string()));
    const std::size_t sim_index = procs.size() - 1;
    const std::size_t first_fw = procs.size();
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      const int j = s.joints[i].joint;
      procs.push_back(Child::spawn({find_program("dservo-fw", "firmware/app"), "--config", configs[i], "--bus", bus.spec,
                                    "--mode", mode, "--summary", (out / fmt::format("fw{}-summary.json", j)).string(),
                                    "--telemetry", (out / fmt::format("fw{}.csv", j)).string()},
                                   "", (out / fmt::format("fw{}.log", j)).string()));
    }
    // Wait for the simulator to finish the run, with progress on long runs.
    const auto t0 = std::chrono::steady_clock::now();
    double last_progress = 0;
    int sim_status = -1;
    while ((sim_status = procs[sim_index].wait(0.1)) == -1) {
      if (stop_requested()) throw std::runtime_error("interrupted (Ctrl-C): stopping every process");
      for (std::size_t i = first_fw; i < procs.size(); ++i) {
        if (!procs[i].running() && procs[i].status() != 0) {
          throw std::runtime_error(fmt::format("firmware of joint {} exited with status {} (see {})",
                                               s.joints[i - first_fw].joint, procs[i].status(),
                                               (out / fmt::format("fw{}.log", s.joints[i - first_fw].joint)).string()));
        }
      }
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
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
    }
    if (sim_status != 0) {
      throw std::runtime_error(fmt::format("dservo-sim exited with status {} (see {})", sim_status, (out / "sim.log").string()));
    }
    // Stop the firmware (each disables its drive first on SIGTERM), then the bus.
    for (std::size_t i = first_fw; i < procs.size(); ++i) {
      const int st = procs[i].terminate(5.0);
      if (st != 0 && st != 128 + SIGTERM) {
        throw std::runtime_error(fmt::format("firmware of joint {} ended with status {}", s.joints[i - first_fw].joint, st));
      }
    }
  } catch (...) {
    for (auto it = procs.rbegin(); it != procs.rend(); ++it) it->terminate(2.0);
    throw;
  }
  for (auto it = procs.rbegin(); it != procs.rend(); ++it) it->terminate(2.0);

  // The table: true joint angles from the plant against q_d from the scenario.
  const nlohmann::json sim_summary = read_json((out / "sim-summary.json").string());
  std::map<int, JointResult> per;
  for (const JointSpec& j : s.joints) per[j.joint].joint = j.joint;
  std::ifstream tel(out / "plant.csv");
  std::ofstream merged(out / "telemetry.csv");
  merged << "cycle,t_s,joint,q_d_rad,q_rad,e_rad,v_c_V,v_a_V,current_A,d_Nm\n";
  std::string line;
  std::getline(tel, line);  // header
  std::map<int, std::size_t> count;
  while (std::getline(tel, line)) {
    std::istringstream ls(line);
    std::string f[11];
    for (auto& x : f) std::getline(ls, x, ',');
    const int j = std::stoi(f[2]);
    const double t = std::stod(f[1]), q = std::stod(f[3]), vc = std::stod(f[6]);
    const double qd = traj.joint(j - 1, t).q;
    const double e = qd - q;
    JointResult& r = per[j];
    r.max_abs_error_rad = std::fmax(r.max_abs_error_rad, std::fabs(e));
    r.rms_error_rad += e * e;
    r.final_error_rad = e;
    r.peak_voltage_V = std::fmax(r.peak_voltage_V, std::fabs(vc));
    ++count[j];
    merged << fmt::format("{},{},{},{:.9g},{:.9g},{:.9g},{},{},{},{}\n", f[0], f[1], j, qd, q, e, f[6], f[7], f[8], f[9]);
  }
  for (auto& [j, r] : per) {
    r.rms_error_rad = count[j] ? std::sqrt(r.rms_error_rad / static_cast<double>(count[j])) : 0.0;
    const nlohmann::json fw = read_json((out / fmt::format("fw{}-summary.json", j)).string());
    r.deadline_misses = fw.value("deadline_misses", 0L);
    if (fw.contains("frames_rejected") && fw["frames_rejected"].is_object()) {
      r.frames_rejected = fw["frames_rejected"].value("total", 0L);
    }
    if (sim_summary.contains("joints")) {
      for (const auto& sj : sim_summary["joints"]) {
        if (sj.value("joint", 0) == j) {
          r.deadline_misses += sj.value("missed_cycles", 0L);
          const auto& fr = sj["frames_rejected"];
          r.frames_rejected += fr.is_object() ? fr.value("total", 0L) : fr.is_number() ? fr.get<long>() : 0L;
        }
      }
    }
    r.samples = count[j];
    result.joints.push_back(r);
  }
  protocol::bus::CycleTraffic traffic;
  traffic.joints = static_cast<uint8_t>(s.joints.size());
  protocol::bus::BusConfig bc;
  bc.nominal_bps = static_cast<uint32_t>(s.bus_bitrate);
  const protocol::bus::CycleLoad load = protocol::bus::cycle_load(traffic, bc, static_cast<uint32_t>(std::llround(s.period_s * 1e9)));
  result.frames_per_cycle = load.frames;
  result.bus_load_percent = load.load_permyriad / 100.0;
  result.bus_bits_per_cycle = load.nominal_bits;
  result.real_time_factor = sim_summary.value("real_time_factor", 0.0);
  result.cycles = sim_summary.value("cycles", 0L);
  return result;
}

std::string format_table(const RunResult& r) {
  std::string t = fmt::format("{:>5} {:>14} {:>14} {:>14} {:>10} {:>9} {:>9}\n", "joint", "max |e| rad", "RMS e rad",
                              "final e rad", "peak V", "deadline", "rejected");
  for (const JointResult& j : r.joints) {
    t += fmt::format("{:>5} {:>14.6g} {:>14.6g} {:>14.6g} {:>10.4g} {:>9} {:>9}\n", j.joint, j.max_abs_error_rad,
                     j.rms_error_rad, j.final_error_rad, j.peak_voltage_V, j.deadline_misses, j.frames_rejected);
  }
  t += fmt::format("bus {} ({}): {} frames per cycle, worst case {} bit times, {:.1f}% of the cycle at the configured bitrate\n",
                   r.bus, r.mode, r.frames_per_cycle, r.bus_bits_per_cycle, r.bus_load_percent);
  if (r.real_time_factor > 0) t += fmt::format("{} cycles, real-time factor {:.2f}\n", r.cycles, r.real_time_factor);
  return t;
}

nlohmann::json to_json(const RunResult& r) {
  nlohmann::ordered_json j;
  j["joints"] = nlohmann::json::array();
  for (const JointResult& x : r.joints) {
    nlohmann::ordered_json o;
    o["joint"] = x.joint;
    o["max_abs_error_rad"] = x.max_abs_error_rad;
    o["rms_error_rad"] = x.rms_error_rad;
    o["final_error_rad"] = x.final_error_rad;
    o["peak_voltage_V"] = x.peak_voltage_V;
    o["deadline_misses"] = x.deadline_misses;
    o["frames_rejected"] = x.frames_rejected;
    j["joints"].push_back(o);
  }
  j["bus_load_percent"] = r.bus_load_percent;
  j["mode"] = r.mode;
  j["bus"] = r.bus;
  j["frames_per_cycle"] = r.frames_per_cycle;
  j["out_dir"] = r.out_dir;
  return j;
}

int plot_run(const std::string& run_dir, bool quiet) {
  // Exit status: 0 drawn, 2 not a run folder (nothing to plot), 1 the plot itself failed.
  std::error_code ec;
  const fs::path dir(run_dir);
  const fs::path csv = dir / "telemetry.csv";
  if (!fs::is_directory(dir, ec)) {
    std::fprintf(stderr, "dservo plot: %s: %s\n", run_dir.c_str(),
                 fs::exists(dir, ec) ? "not a folder (give the run's folder, e.g. runs/NAME)" : "no such folder");
    return 2;
  }
  if (!fs::is_regular_file(csv, ec)) {
    std::fprintf(stderr,
                 "dservo plot: %s has no telemetry.csv: not the folder of a run (`dservo run SCENARIO --out %s` writes one)\n",
                 run_dir.c_str(), run_dir.c_str());
    return 2;
  }
  const std::string script = std::string(DSERVO_SOURCE_DIR) + "/tools/plot.py";
  const std::string png = (dir / "tracking.png").string();
  // Debian's interpreter, which python3-matplotlib installs into (a python3 earlier on PATH
  // may be another one without it).
  const std::string py = fs::exists("/usr/bin/python3", ec) ? "/usr/bin/python3" : "python3";
  const auto quote = [](const std::string& x) {  // single-quoted for the shell
    std::string q = "'";
    for (char ch : x) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    return q + "'";
  };
  const std::string cmd = py + " " + quote(script) + " " + quote(csv.string()) + " " + quote(png);
  const int st = std::system(cmd.c_str());
  // plot.py says what went wrong itself (exit 3: matplotlib missing, 2: the telemetry is bad).
  if (st != 0) {
    const int code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    if (code == 2) return 2;
    if (code != 3) std::fprintf(stderr, "dservo plot: %s failed (status %d)\n", script.c_str(), code);
    return 1;
  }
  if (!quiet) std::fprintf(stderr, "plot: %s\n", png.c_str());
  return 0;
}

Runner add_run_command(CLI::App& app) {
  auto o = std::make_shared<RunOptions>();
  auto json = std::make_shared<bool>(false);
  auto no_plot = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand("run", "Run a scenario: simulator + one firmware process per joint on a bus");
  c->add_option("scenario", o->scenario, "scenario file (host_sim/scenarios/*.yaml)")->required();
  c->add_option("--bus", o->bus, "bus: socketcan:IFACE or loopback:NAME (default: vcan0 if the kernel has it, else loopback)");
  c->add_option("--mode", o->mode, "lockstep or realtime (default: the scenario's)")->check(CLI::IsMember({"lockstep", "realtime"}));
  c->add_option("--out", o->out_dir, "folder for telemetry, logs and plot (default runs/NAME)");
  c->add_flag("--json", *json, "print the results as one JSON object");
  c->add_flag("--no-plot", *no_plot, "do not draw the plot");
  c->add_flag("--quiet", o->quiet, "no progress lines");
  return [o, json, no_plot] {
    try {
      const RunResult r = run_scenario(*o);
      if (!*no_plot) plot_run(r.out_dir, o->quiet || *json);
      if (*json) {
        std::printf("%s\n", to_json(r).dump(2).c_str());
      } else {
        std::printf("%s", format_table(r).c_str());
        std::printf("telemetry %s/telemetry.csv, candump log %s/candump.log\n", r.out_dir.c_str(), r.out_dir.c_str());
      }
      return 0;
    } catch (const ScenarioError& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return 2;
    } catch (const sim::ModelError& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dservo run: %s\n", e.what());
      return 1;
    }
  };
}

Runner add_plot_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  CLI::App* c = app.add_subcommand("plot", "Redraw the plot of a run (q_d, q and e per joint)");
  c->add_option("run_dir", *dir, "the run's folder (runs/NAME)")->required();
  return [dir] { return plot_run(*dir, false); };
}

}  // namespace dservo::tools
