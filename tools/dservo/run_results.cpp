// What a run left in its folder, read back: the tracking errors from the plant's true joint
// angles (plant.csv) against the scenario's q_d, each joint's faults, EMCYs, lag and end state
// from the summaries of its firmware (fwJ-summary.json) and of the simulator
// (sim-summary.json), the firmware's telemetry (fwJ.csv) and the bus log (candump.log).
// Fault kinds are the summaries' own names: this file has no list of them.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "dservo/protocol/bus_load.hpp"
#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/frame.hpp"
#include "plan.hpp"
#include "run.hpp"

namespace dservo::tools {
namespace fs = std::filesystem;

namespace {

// The file's JSON value; null when it is missing or not JSON (callers check is_object()).
nlohmann::json read_json(const fs::path& path) {
  std::ifstream f(path);
  if (!f) return nlohmann::json();
  try {
    return nlohmann::json::parse(f);
  } catch (const std::exception&) {
    return nlohmann::json();  // a summary cut short (its process died while writing it)
  }
}

long count_of(const nlohmann::json& v) {
  if (v.is_number()) return v.get<long>();
  if (v.is_object()) {
    for (const char* k : {"count", "total"}) {
      if (v.contains(k) && v[k].is_number()) return v[k].get<long>();
    }
  }
  return 0;
}

long first_cycle_of(const nlohmann::json& v) {
  if (v.is_object()) {
    for (const char* k : {"first_cycle", "cycle"}) {
      if (v.contains(k) && v[k].is_number()) return v[k].get<long>();
    }
  }
  return -1;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> f;
  std::string x;
  std::istringstream ls(line);
  while (std::getline(ls, x, ',')) f.push_back(x);
  return f;
}

// The firmware's telemetry (fwJ.csv): per cycle whether valid feedback came (`fresh`) and the
// fault latched (`fault`). What dservo run needs of it.
struct FirmwareTrace {
  bool read = false;
  std::map<std::string, long> first_row_of_kind;  // first cycle whose `fault` column is the kind
  long last_fresh_cycle = -1;
};

FirmwareTrace read_firmware_trace(const fs::path& csv) {
  FirmwareTrace t;
  std::ifstream in(csv);
  std::string line;
  if (!std::getline(in, line)) return t;
  const std::vector<std::string> head = split(line);
  int c_cycle = -1, c_fresh = -1, c_fault = -1;
  for (std::size_t i = 0; i < head.size(); ++i) {
    if (head[i] == "cycle") c_cycle = static_cast<int>(i);
    if (head[i] == "fresh") c_fresh = static_cast<int>(i);
    if (head[i] == "fault") c_fault = static_cast<int>(i);
  }
  if (c_cycle < 0 || c_fresh < 0 || c_fault < 0) return t;
  t.read = true;
  std::vector<long> fresh;  // cycles with fresh feedback
  while (std::getline(in, line)) {
    const std::vector<std::string> f = split(line);
    if (f.size() != head.size()) continue;  // a last line cut short
    long cycle = 0;
    try {
      cycle = std::stol(f[static_cast<std::size_t>(c_cycle)]);
    } catch (const std::exception&) {
      continue;
    }
    if (f[static_cast<std::size_t>(c_fresh)] == "1") fresh.push_back(cycle);
    const std::string& k = f[static_cast<std::size_t>(c_fault)];
    if (k != "none" && !t.first_row_of_kind.count(k)) t.first_row_of_kind[k] = cycle;
  }
  if (!fresh.empty()) t.last_fresh_cycle = fresh.back();
  return t;
}

// The summary's stops whose cause is an NMT command, each in a sentence.
std::vector<std::string> nmt_stops(const nlohmann::json& fw) {
  std::vector<std::string> out;
  if (!fw.contains("stops") || !fw["stops"].is_array()) return out;
  for (const auto& s : fw["stops"]) {
    if (!s.is_object() || s.value("cause", std::string()) != "nmt") continue;
    const int cs = s.value("nmt_command", 0);
    const char* what = cs == 0x02 ? "stop" : cs == 0x80 ? "enter pre-operational" : cs == 0x81 ? "reset node"
                     : cs == 0x82 ? "reset communication" : "command";
    std::string t = fmt::format("NMT {} (0x{:02X}) at cycle {}: {}", what, cs, s.value("cycle", -1L),
                                s.value("reaction", std::string()) == "ss1" ? "a controlled stop" : "torque off at once");
    const std::string outcome = s.value("outcome", std::string());
    if (outcome == "escalated") {
      t += fmt::format(", escalated to torque off by {} at cycle {}", s.value("escalated_by", std::string("?")),
                       s.value("end_cycle", -1L));
    } else if (!outcome.empty() && outcome != "immediate") {
      t += fmt::format(", ended {} at cycle {}", outcome, s.value("end_cycle", -1L));
    }
    out.push_back(t);
  }
  return out;
}

// The joint's own faults from its firmware's summary: `faults_by_kind` {kind: count, or
// {count, first_cycle}}, the first cycle else from `fault_first_cycle` {kind: cycle}, else from
// the telemetry; `final_fault` if it is not among them.
std::vector<FaultRecord> firmware_faults(const nlohmann::json& fw, const FirmwareTrace& trace) {
  std::vector<FaultRecord> out;
  auto cycle_of = [&](const std::string& kind, long from_summary) {
    if (from_summary >= 0) return from_summary;
    if (fw.contains("fault_first_cycle") && fw["fault_first_cycle"].is_object() &&
        fw["fault_first_cycle"].contains(kind) && fw["fault_first_cycle"][kind].is_number()) {
      return fw["fault_first_cycle"][kind].get<long>();
    }
    const auto it = trace.first_row_of_kind.find(kind);
    return it != trace.first_row_of_kind.end() ? it->second : -1L;
  };
  if (fw.contains("faults_by_kind") && fw["faults_by_kind"].is_object()) {
    for (const auto& [kind, v] : fw["faults_by_kind"].items()) {
      const long n = count_of(v);
      if (n <= 0) continue;
      FaultRecord f;
      f.kind = kind;
      f.count = n;
      f.first_cycle = cycle_of(kind, first_cycle_of(v));
      out.push_back(f);
    }
  }
  const std::string final_fault = fw.value("final_fault", std::string("none"));
  bool listed = final_fault == "none" || final_fault.empty();
  for (const FaultRecord& f : out) listed |= f.kind == final_fault;
  if (!listed) {
    FaultRecord f;
    f.kind = final_fault;
    f.first_cycle = cycle_of(final_fault, -1);
    out.push_back(f);
  }
  return out;
}

// EMCY frames of joint j in the candump log: 0x080 + node, the drive node j and the
// controller node 0x40 + j; the error code is bytes 0-1, little-endian.
struct BusLog {
  std::map<int, std::vector<EmcyRecord>> emcy;  // by joint
  double last_sync_s = -1;                      // the simulator's last SYNC
};

BusLog read_bus_log(const fs::path& log) {
  namespace dp = dservo::protocol;
  BusLog out;
  std::ifstream in(log);
  std::string line;
  while (std::getline(in, line)) {
    // (SECONDS.MICROS) IFACE ID#DATA
    const auto close = line.find(')'), hash = line.find('#');
    const auto sp = line.rfind(' ', hash);
    if (line.empty() || line[0] != '(' || close == std::string::npos || hash == std::string::npos ||
        sp == std::string::npos || hash - sp - 1 != 3) {
      continue;
    }
    unsigned id = 0;
    try {
      id = static_cast<unsigned>(std::stoul(line.substr(sp + 1, 3), nullptr, 16));
    } catch (const std::exception&) {
      continue;
    }
    if (id == dp::kSyncCobId) {
      try {
        out.last_sync_s = std::stod(line.substr(1, close - 1));
      } catch (const std::exception&) {
      }
      continue;
    }
    if (id < dp::kSyncCobId || id > static_cast<unsigned>(dp::FunctionCode::kEmcy) + 0x7Fu) continue;
    const unsigned node = id - static_cast<unsigned>(dp::FunctionCode::kEmcy);
    const std::string data = line.substr(hash + 1);
    if (data.size() < 4) continue;
    EmcyRecord e;
    try {
      e.code = static_cast<unsigned>(std::stoul(data.substr(2, 2) + data.substr(0, 2), nullptr, 16));
      e.time_s = std::stod(line.substr(1, close - 1));
    } catch (const std::exception&) {
      continue;
    }
    int joint = 0;
    if (node >= 1 && node <= 6) {
      joint = static_cast<int>(node);
      e.from = "drive";
    } else if (node >= dp::controller_node_id(1) && node <= dp::controller_node_id(6)) {
      joint = static_cast<int>(node) - dp::controller_node_id(1) + 1;
      e.from = "joint";
    } else {
      continue;
    }
    out.emcy[joint].push_back(e);
  }
  for (auto& [j, list] : out.emcy) {
    for (EmcyRecord& e : list) e.after_run = out.last_sync_s >= 0 && e.time_s > out.last_sync_s;
  }
  return out;
}

}  // namespace

void collect_results(const Scenario& s, RunResult& result) {
  namespace cia402 = dservo::protocol::cia402;
  const fs::path out(result.out_dir);
  const sim::ArmModel model = sim::load_model_file(s.model);
  const JointTrajectories traj(s, model.dof());
  const nlohmann::json sim_read = read_json(out / "sim-summary.json");
  result.sim_summary = sim_read.is_object();
  const nlohmann::json sim_summary = result.sim_summary ? sim_read : nlohmann::json::object();
  result.planned_cycles = s.cycles();
  result.cycles = sim_summary.value("cycles", 0L);
  result.interrupted = sim_summary.value("interrupted", false);
  result.real_time_factor = sim_summary.value("real_time_factor", 0.0);

  // The table: true joint angles from the plant against q_d from the scenario.
  std::map<int, JointResult> per;
  std::map<int, long> first_drive_fault_row, last_state, rows_cycle;
  for (const JointSpec& j : s.joints) per[j.joint].joint = j.joint;
  std::ifstream tel(out / "plant.csv");
  std::ofstream merged(out / "telemetry.csv");
  merged << "cycle,t_s,joint,q_d_rad,q_rad,e_rad,v_c_V,v_a_V,current_A,d_Nm\n";
  std::string line;
  std::getline(tel, line);  // header: columns by name (the simulator may add columns)
  const std::vector<std::string> head = split(line);
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < head.size(); ++i) col[head[i]] = i;
  const std::size_t columns = head.size();
  bool have_all = true;
  for (const char* c : {"cycle", "t_s", "joint", "q_rad", "v_c_V", "v_a_V", "current_A", "d_Nm", "drive_state"}) have_all &= col.count(c) > 0;
  long last_cycle = -1;
  while (have_all && std::getline(tel, line)) {
    const std::vector<std::string> f = split(line);
    if (f.size() != columns) continue;  // a last line cut short by a killed simulator
    const auto at = [&](const char* name) -> const std::string& { return f[col.at(name)]; };
    int j = 0;
    double t = 0, q = 0, vc = 0;
    long cycle = 0, state = -1;
    try {
      cycle = std::stol(at("cycle"));
      j = std::stoi(at("joint"));
      t = std::stod(at("t_s"));
      q = std::stod(at("q_rad"));
      vc = std::stod(at("v_c_V"));
      state = std::stol(at("drive_state"));
    } catch (const std::exception&) {
      continue;
    }
    if (!per.count(j)) continue;
    last_cycle = std::max(last_cycle, cycle);
    const double qd = traj.joint(j - 1, t).q;
    const double e = qd - q;
    JointResult& r = per[j];
    r.max_abs_error_rad = std::fmax(r.max_abs_error_rad, std::fabs(e));
    r.rms_error_rad += e * e;
    r.final_error_rad = e;
    r.peak_voltage_V = std::fmax(r.peak_voltage_V, std::fabs(vc));
    ++r.samples;
    last_state[j] = state;
    const bool fault = state == static_cast<long>(cia402::State::kFault) ||
                       state == static_cast<long>(cia402::State::kFaultReactionActive);
    if (fault && !first_drive_fault_row.count(j)) first_drive_fault_row[j] = cycle;
    merged << fmt::format("{},{},{},{:.9g},{:.9g},{:.9g},{},{},{},{}\n", at("cycle"), at("t_s"), j, qd, q, e, at("v_c_V"),
                          at("v_a_V"), at("current_A"), at("d_Nm"));
  }
  if (!result.sim_summary) result.cycles = last_cycle + 1;  // what the plant ran, as far as it was written

  const BusLog bus_log = read_bus_log(out / "candump.log");
  const bool lockstep = result.mode == "lockstep";
  const bool sim_completed = result.sim_summary && !result.interrupted && result.cycles >= result.planned_cycles;
  for (auto& [j, r] : per) {
    r.rms_error_rad = r.samples ? std::sqrt(r.rms_error_rad / static_cast<double>(r.samples)) : 0.0;
    const nlohmann::json fw_read = read_json(out / fmt::format("fw{}-summary.json", j));
    const FirmwareTrace trace = read_firmware_trace(out / fmt::format("fw{}.csv", j));
    r.firmware_summary = fw_read.is_object();
    const nlohmann::json fw = r.firmware_summary ? fw_read : nlohmann::json::object();
    r.deadline_misses = fw.value("deadline_misses", 0L);
    r.joint_missed_cycles = fw.contains("missed_cycles") ? count_of(fw["missed_cycles"]) : 0;
    if (fw.contains("sync_to_command_us") && fw["sync_to_command_us"].is_object()) {
      const nlohmann::json& l = fw["sync_to_command_us"];
      r.sync_to_command.samples = l.value("samples", 0L);
      r.sync_to_command.p50_upper_us = l.value("p50_upper", 0.0);
      r.sync_to_command.p99_upper_us = l.value("p99_upper", 0.0);
      r.sync_to_command.max_us = l.value("max", 0.0);
    }
    r.final_fault = fw.value("final_fault", std::string());
    r.final_phase = fw.value("final_phase", std::string());
    if (fw.contains("frames_rejected")) r.frames_rejected = count_of(fw["frames_rejected"]);
    r.faults = firmware_faults(fw, trace);
    r.nmt_stops = nmt_stops(fw);
    const nlohmann::json* sj = nullptr;
    if (sim_summary.contains("joints") && sim_summary["joints"].is_array()) {
      for (const auto& x : sim_summary["joints"]) {
        if (x.is_object() && x.value("joint", 0) == j) sj = &x;
      }
    }
    if (sj != nullptr) {
      r.missed_cycles = sj->value("missed_cycles", 0L);
      r.late_commands = sj->value("late_commands", 0L);
      if (sj->contains("frames_rejected")) r.frames_rejected += count_of((*sj)["frames_rejected"]);
      r.final_drive_state = sj->value("final_drive_state", -1);
      const long drive_faults = sj->contains("drive_faults") ? count_of((*sj)["drive_faults"]) : 0;
      if (drive_faults > 0) {
        FaultRecord f;
        f.kind = "drive_fault";
        f.source = "drive";
        f.count = drive_faults;
        f.first_cycle = sj->contains("first_fault_cycle") && (*sj)["first_fault_cycle"].is_number()
                            ? (*sj)["first_fault_cycle"].get<long>()
                            : (first_drive_fault_row.count(j) ? first_drive_fault_row[j] : -1L);
        r.faults.push_back(f);
      }
    } else if (last_state.count(j)) {
      r.final_drive_state = static_cast<int>(last_state[j]);
    }
    r.ended_disabled = r.final_drive_state >= 0 && r.final_drive_state != static_cast<int>(cia402::State::kOperationEnabled);
    // A fault after the simulator's last cycle belongs to the end of the run (the drives
    // stopped), not to the run. Lockstep: the firmware's cycle is the simulator's, so a fault
    // from cycle `cycles` on. Either mode: a fault after the firmware's last fresh feedback
    // (real time: its cycles are its own timer's) of a joint whose firmware sent no EMCY
    // before the simulator's last SYNC but did after it (every fault sends one when it latches).
    if (bus_log.emcy.count(j)) r.emcy = bus_log.emcy.at(j);
    bool emcy_in_run = false, emcy_after = false;
    for (const EmcyRecord& e : r.emcy) {
      if (e.from != "joint") continue;
      (e.after_run ? emcy_after : emcy_in_run) = true;
    }
    for (FaultRecord& f : r.faults) {
      if (f.source != "joint" || f.first_cycle < 0 || !sim_completed) continue;
      f.after_run = (lockstep && f.first_cycle >= result.cycles) ||
                    (!emcy_in_run && emcy_after && trace.last_fresh_cycle >= 0 && f.first_cycle > trace.last_fresh_cycle);
    }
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
}

}  // namespace dservo::tools
