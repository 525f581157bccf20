// `dservo move`, `dservo status`, `dservo stop`: terminal commands against running, commanded
// joint firmware (dservo-fw with a `command` section) on a bus. Each is a short supervisor
// session (tools/supervisor SupervisorCore): it steps on the bus SYNC, sends its heartbeat
// while it runs, and reports every joint's status from the joints' own frames. When a session
// ends, a joint that was moving under it stops and holds once its supervisor heartbeat times
// out; a joint at rest keeps holding; the next command takes over.
//
//   dservo status --bus SPEC --joints 1,2,3 [--json]
//   dservo move   --bus SPEC --joints 1,2,3 --to 0.3,0.2,0.1 --duration-s 1.0 [--timeout-s 10]
//   dservo stop   --bus SPEC --joints 1,2,3
//   dservo stream FILE.csv --bus SPEC --joints 1,2,3 [--knot-period-ms 4] [--torque-lsb-uNm 10000]
//   dservo halt   --bus SPEC --joints 1,2,3 [--release]
//   dservo reset  --bus SPEC --joints 1,2,3
//   dservo sdo    INDEX[:SUB] --bus SPEC --joints 1 [--write VALUE [--size N]]
//
// Exit status: 0 done; 1 the bus or the joints could not be reached in time; 2 bad input (a
// stream file that does not begin where the joints are included); 3 a joint refused the
// command, reports a fault or a link stop, or did not arrive.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "dservo/buslink/filters.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/sim/model.hpp"
#include "dservo/supervisor/model_feedforward.hpp"
#include "dservo/supervisor/stream_file.hpp"
#include "dservo/supervisor/supervisor_core.hpp"

namespace dservo::tools {
namespace {

namespace dp = dservo::protocol;
namespace c402 = dservo::protocol::cia402;
using supervisor::SupervisorCore;
using Clock = std::chrono::steady_clock;

struct Common {
  std::string bus, sync_bus;
  std::vector<int> joints{1, 2, 3};
  double timeout_s = 10;
  uint32_t joint_heartbeat_timeout = 300;  // SYNC periods
};

void add_common(CLI::App* c, Common& o) {
  c->add_option("--bus", o.bus, "the bus the joints' controllers are on (loopback:NAME, socketcan:IFACE)")->required();
  c->add_option("--sync-bus", o.sync_bus,
                "the drive bus, where the SYNC is, when the joints take their supervisor on a second bus (dservo-fw --system-bus)");
  c->add_option("--joints", o.joints, "the joints to command (1..6)")->delimiter(',')->check(CLI::Range(1, 6));
  c->add_option("--timeout-s", o.timeout_s, "give up after this long")->check(CLI::Range(0.1, 3600.0));
  c->add_option("--joint-heartbeat-timeout", o.joint_heartbeat_timeout,
                "SYNC periods a joint's heartbeat may be silent, once heard, before it is lost (0: never)")
      ->check(CLI::Range(0, 60000));
}

// One session on the bus: SYNC steps the core, everything else feeds it. With a second bus
// (`--sync-bus`: the SYNC is on the drive bus, the joints' controllers on `--bus`), the SYNC is
// taken from the drive bus and, before each SYNC is answered, every frame waiting on the
// system bus.
class Session {
 public:
  Session(const char* cmd, const Common& o, std::unique_ptr<hal::CanBus> bus, std::unique_ptr<hal::CanBus> sync_bus)
      : cmd_(cmd), core_(o.joints), bus_(std::move(bus)), sync_bus_(std::move(sync_bus)) {
    core_.set_joint_heartbeat_timeout(o.joint_heartbeat_timeout);
    deadline_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.timeout_s));
  }
  SupervisorCore& core() { return core_; }
  // A joint was lost (its heartbeat silent beyond the timeout): run_until stopped on it and said
  // so; the command's own "within the timeout" message would be wrong then.
  bool lost() const { return lost_; }
  // Runs until `done` says so (true), a joint is lost (false, said on stderr) or the deadline
  // passes (false).
  template <class Done>
  bool run_until(Done done) {
    hal::CanBus& waits_on = sync_bus_ ? *sync_bus_ : *bus_;
    while (Clock::now() < deadline_) {
      hal::CanFrame h;
      const hal::Status st = waits_on.receive(h, hal::Timeout::from_ms(20));
      if (sync_bus_) take_system();
      if (st != hal::Status::ok) continue;
      dp::Frame f;
      if (!buslink::to_protocol(h, f)) continue;
      dp::sync::Sync s;
      if (f.id == dp::kSyncCobId && dp::sync::decode_sync(f, s) && s.has_counter) {
        for (const dp::Frame& out : core_.at_sync(s.counter)) send(out);
        if (const supervisor::JointView* v = core_.first_lost()) {
          lost_ = true;
          std::fprintf(stderr,
                       "dservo %s: joint %d lost: no heartbeat from its controller for %llu SYNC periods "
                       "(the joints stop and hold on their own once this session's heartbeat ends)\n",
                       cmd_, v->joint, static_cast<unsigned long long>(v->silent_periods));
          return false;
        }
        if (done()) return true;
        continue;
      }
      if (!sync_bus_) core_.receive(f);
    }
    return false;
  }
  void take_system() {
    hal::CanFrame h;
    while (bus_->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
      dp::Frame f;
      if (buslink::to_protocol(h, f)) core_.receive(f);
    }
  }
  // Until every joint has reported once (its first TPDO1 only synchronises the E2E check).
  bool await_status() {
    return run_until([&] {
      for (const auto& v : core_.joints()) {
        if (!v.seen || !v.have_position) return false;
      }
      return true;
    });
  }
  uint64_t send_failures() const { return send_failures_; }

 private:
  void send(const dp::Frame& f) {
    hal::CanFrame h;
    if (!buslink::to_hal(f, h) || bus_->send(h, hal::Timeout::from_ms(5)) != hal::Status::ok) ++send_failures_;
  }
  const char* cmd_;
  bool lost_ = false;
  SupervisorCore core_;
  std::unique_ptr<hal::CanBus> bus_, sync_bus_;
  Clock::time_point deadline_;
  uint64_t send_failures_ = 0;
};

std::unique_ptr<Session> open_session(const char* cmd, const Common& o) {
  hal::OpenResult r = hal::open_bus(o.bus);
  if (!r) {
    std::fprintf(stderr, "dservo %s: %s\n", cmd, r.error.c_str());
    return nullptr;
  }
  std::unique_ptr<hal::CanBus> sync_bus;
  if (!o.sync_bus.empty()) {
    hal::OpenResult sr = hal::open_bus(o.sync_bus);
    if (!sr) {
      std::fprintf(stderr, "dservo %s: --sync-bus: %s\n", cmd, sr.error.c_str());
      return nullptr;
    }
    buslink::CobIdList only_sync;
    only_sync.add(dp::kSyncCobId);
    hal::CanFilterTable ft;
    buslink::filter_table(only_sync, ft);
    sr.bus->set_filters(ft);
    sync_bus = std::move(sr.bus);
  }
  auto s = std::make_unique<Session>(cmd, o, std::move(r.bus), std::move(sync_bus));
  if (!s->await_status()) {
    if (s->lost()) return nullptr;
    std::fprintf(stderr, "dservo %s: no status from every joint of --joints within %g s on %s (is the firmware commanded: a `command` section in its configuration, and a SYNC producer on the bus?)\n",
                 cmd, o.timeout_s, o.bus.c_str());
    for (const auto& v : s->core().joints()) std::fprintf(stderr, "  %s\n", supervisor::describe(v).c_str());
    return nullptr;
  }
  return s;
}

void print_status(const SupervisorCore& core) {
  for (const auto& v : core.joints()) std::printf("%s\n", supervisor::describe(v).c_str());
}

bool trouble(const supervisor::JointView& v) {
  const c402::State s = v.state();
  return s == c402::State::kFault || s == c402::State::kFaultReactionActive ||
         v.bit(c402::sw::kSetpointRefused) || v.bit(c402::sw::kLinkStop);
}

int status_cmd(const Common& o, bool json) {
  auto s = open_session("status", o);
  if (!s) return 1;
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& v : s->core().joints()) {
      j.push_back({{"joint", v.joint},
                   {"state", supervisor::state_name(v.state())},
                   {"mode", v.status.mode_display},
                   {"statusword", v.status.statusword},
                   {"target_reached", v.bit(c402::sw::kTargetReached)},
                   {"link_stop", v.bit(c402::sw::kLinkStop)},
                   {"q_rad", v.position_rad},
                   {"following_error_rad", v.following_error_rad()},
                   {"heartbeats", v.heartbeats},
                   {"nmt_state", v.heartbeats > 0 ? nlohmann::json(supervisor::nmt_state_name(v.nmt_state))
                                                  : nlohmann::json(nullptr)}});
    }
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    print_status(s->core());
  }
  return 0;
}

int move_cmd(const Common& o, const std::vector<double>& to, double duration_s) {
  if (to.size() != o.joints.size()) {
    std::fprintf(stderr, "dservo move: --to has %zu targets for %zu joints (--joints): one per joint\n", to.size(),
                 o.joints.size());
    return 2;
  }
  auto s = open_session("move", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  if (!core.all_in(c402::State::kOperationEnabled)) {
    core.enable(1);
    if (!s->run_until([&] { return core.queue_empty() && core.all_in(c402::State::kOperationEnabled); })) {
      if (!s->lost()) std::fprintf(stderr, "dservo move: the joints did not reach Operation enabled within %g s\n", o.timeout_s);
      print_status(core);
      return 3;
    }
  }
  std::vector<supervisor::MoveTarget> targets;
  for (std::size_t i = 0; i < to.size(); ++i) targets.push_back({o.joints[i], to[i]});
  if (!core.move(targets, static_cast<uint16_t>(std::lround(duration_s * 1000)))) {
    std::fprintf(stderr, "dservo move: --to: a target the protocol cannot carry (|q| <= 214.7 rad)\n");
    return 2;
  }
  const uint64_t queued_at = core.syncs();
  const uint8_t start = core.move_start();
  const uint64_t settle = queued_at + 40 + static_cast<uint64_t>(duration_s * 1000);
  const bool ok = s->run_until([&] {
    for (const auto& v : core.joints()) {
      if (trouble(v) && v.status_sync > queued_at + 5) return true;
    }
    return core.queue_empty() && core.syncs() > settle && core.all_reached_after(settle);
  });
  std::printf("move: start at SYNC counter %u on every joint, %g s\n", start, duration_s);
  print_status(core);
  for (const auto& v : core.joints()) {
    if (trouble(v)) return 3;
  }
  if (!ok) {
    if (!s->lost()) std::fprintf(stderr, "dservo move: not every joint reported target reached within %g s\n", o.timeout_s);
    return 3;
  }
  return 0;
}

int stop_cmd(const Common& o) {
  auto s = open_session("stop", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  core.quick_stop();
  const bool ok = s->run_until([&] { return core.queue_empty() && core.all_in(c402::State::kQuickStopActive); });
  print_status(core);
  if (!ok) {
    if (!s->lost()) std::fprintf(stderr, "dservo stop: not every joint reached Quick stop active within %g s\n", o.timeout_s);
    return 3;
  }
  return 0;
}

// Shutdown, Switch on, Enable operation in `mode` unless every joint is in Operation enabled.
bool ensure_enabled(Session& s, const Common& o, const char* cmd, int8_t mode) {
  SupervisorCore& core = s.core();
  if (core.all_in(c402::State::kOperationEnabled)) return true;
  core.enable(mode);
  if (s.run_until([&] { return core.queue_empty() && core.all_in(c402::State::kOperationEnabled); })) return true;
  if (!s.lost()) std::fprintf(stderr, "dservo %s: the joints did not reach Operation enabled within %g s\n", cmd, o.timeout_s);
  print_status(core);
  return false;
}

struct StreamOptions {
  std::string file;
  int knot_period_ms = 4;
  int torque_lsb_uNm = 10000;
  double start_window_rad = 0.01;
  std::string model;          // the online model-based feedforward from this arm model
  std::vector<double> arm_q;  // with --model: every joint's position (the streamed ones unused)
};

int stream_cmd(const Common& o, const StreamOptions& so) {
  if (240 % so.knot_period_ms != 0) {
    std::fprintf(stderr, "dservo stream: --knot-period-ms: %d must divide 240 (the joints' 0x60C2 sub 1)\n",
                 so.knot_period_ms);
    return 2;
  }
  std::ifstream in(so.file, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "dservo stream: %s: cannot be read\n", so.file.c_str());
    return 2;
  }
  std::ostringstream text;
  text << in.rdbuf();
  supervisor::StreamPlan plan;
  const supervisor::StreamFileResult r =
      supervisor::parse_stream_file(text.str(), so.file, o.joints, static_cast<uint8_t>(so.knot_period_ms),
                                    static_cast<uint32_t>(so.torque_lsb_uNm), plan);
  if (!r.ok) {
    std::fprintf(stderr, "dservo stream: %s\n", r.error.c_str());
    return 2;
  }
  std::unique_ptr<supervisor::ModelFeedforward> ff;
  if (!so.model.empty()) {
    if (!r.torque_column.empty()) {
      std::fprintf(stderr, "dservo stream: %s: %s: a stream file with torque offsets and --model: the offsets come from one or the other\n",
                   so.file.c_str(), r.torque_column.c_str());
      return 2;
    }
    try {
      const sim::ArmModel m = sim::load_model_file(so.model);
      for (int j : o.joints) {
        if (j > m.dof()) {
          std::fprintf(stderr, "dservo stream: --joints: joint %d is not in %s (%d joints)\n", j, so.model.c_str(), m.dof());
          return 2;
        }
      }
      if (!so.arm_q.empty() && static_cast<int>(so.arm_q.size()) != m.dof()) {
        std::fprintf(stderr, "dservo stream: --arm-q has %zu positions for the %d joints of %s\n", so.arm_q.size(), m.dof(),
                     so.model.c_str());
        return 2;
      }
      ff = std::make_unique<supervisor::ModelFeedforward>(m, o.joints, so.arm_q);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "dservo stream: --model: %s\n", e.what());
      return 2;
    }
  }
  auto s = open_session("stream", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  // The stream begins where the joints are: a knot far from the joint would be a step.
  for (std::size_t k = 0; k < o.joints.size(); ++k) {
    const supervisor::JointView& v = core.joints()[k];
    const double q0 = plan.knots.front()[k].q_rad;
    if (std::fabs(v.position_rad - q0) > so.start_window_rad) {
      std::fprintf(stderr,
                   "dservo stream: %s: q%d_rad of the first row is %.6f rad but joint %d is at %.6f rad (more than "
                   "--start-window-rad %g away): move it there first (dservo move --joints %d --to %.6f)\n",
                   so.file.c_str(), o.joints[k], q0, o.joints[k], v.position_rad, so.start_window_rad, o.joints[k], q0);
      return 2;
    }
  }
  if (!ensure_enabled(*s, o, "stream", 8)) return 3;
  supervisor::SupervisorCore::KnotFill fill;
  if (ff) fill = [&ff](std::vector<supervisor::Knot>& row) { ff->fill(row); };
  if (!core.stream(plan, 10, fill)) {
    std::fprintf(stderr, "dservo stream: the supervisor cannot queue the stream now (a command still queued)\n");
    return 3;
  }
  const uint64_t queued_at = core.syncs();
  const uint8_t start = core.stream_start();
  // The lead (at most about 20 + 3P SYNCs), the stream, and 50 SYNCs for the status after it.
  const uint64_t settle = queued_at + 70 + core.stream_cycles() + 4u * plan.period;
  const bool ok = s->run_until([&] {
    for (const auto& v : core.joints()) {
      if (trouble(v) && v.status_sync > queued_at + 5) return true;
    }
    return !core.streaming() && core.syncs() > settle && core.all_reached_after(settle);
  });
  std::printf("stream: %zu knots per joint every %d ms from SYNC counter %u on every joint, %g s%s\n",
              plan.knots.size(), so.knot_period_ms, start, static_cast<double>(core.stream_cycles()) * 1e-3,
              ff ? ", torque offsets from the model online" : "");
  if (core.torque_offsets_saturated() > 0) {
    std::fprintf(stderr, "dservo stream: %llu torque offsets beyond what --torque-lsb-uNm carries were sent saturated\n",
                 static_cast<unsigned long long>(core.torque_offsets_saturated()));
  }
  print_status(core);
  for (const auto& v : core.joints()) {
    if (trouble(v)) return 3;
  }
  if (!ok) {
    if (!s->lost()) std::fprintf(stderr, "dservo stream: not every joint was at rest after the stream within %g s\n", o.timeout_s);
    return 3;
  }
  return 0;
}

// Halt: every joint ramps to rest along its 0x6084 and holds (status bit 10 when at rest);
// --release: the joints go on (PP: the same target from the held state).
int halt_cmd(const Common& o, bool release) {
  auto s = open_session("halt", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  core.halt(!release);
  const uint64_t queued_at = core.syncs();
  const bool ok = s->run_until([&] {
    return core.queue_empty() && core.syncs() > queued_at + 30 && (release || core.all_reached_after(queued_at + 20));
  });
  print_status(core);
  if (!ok) {
    if (!s->lost()) std::fprintf(stderr, "dservo halt: not every joint came to rest within %g s\n", o.timeout_s);
    return 3;
  }
  return 0;
}

// Fault reset (controlword bit 7 rising): a joint whose fault's cause is gone leaves Fault for
// Switch on disabled; it starts again from where it is when next enabled.
int reset_cmd(const Common& o) {
  auto s = open_session("reset", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  if (core.fault_reset() == 0) {
    std::printf("reset: no joint in Fault\n");
    print_status(core);
    return 0;
  }
  const uint64_t queued_at = core.syncs();
  const auto no_fault = [&] {
    for (const auto& v : core.joints()) {
      const c402::State st = v.state();
      if (v.status_sync <= queued_at || st == c402::State::kFault || st == c402::State::kFaultReactionActive) {
        return false;
      }
    }
    return true;
  };
  const bool ok = s->run_until([&] { return core.queue_empty() && core.syncs() > queued_at + 30 && no_fault(); });
  print_status(core);
  if (!ok) {
    if (!s->lost()) std::fprintf(stderr, "dservo reset: a joint is still in Fault after %g s (is its cause gone?)\n", o.timeout_s);
    return 3;
  }
  return 0;
}

// What an SDO abort code says (CiA 301), for the terminal.
const char* abort_meaning(uint32_t code) {
  namespace a = dp::sdo::abort_code;
  switch (code) {
    case a::kTimeout: return "SDO protocol timed out";
    case a::kInvalidCommandSpecifier: return "command specifier not valid or unknown";
    case a::kUnsupportedAccess: return "unsupported access to an object";
    case a::kWriteOnly: return "attempt to read a write-only object";
    case a::kReadOnly: return "attempt to write a read-only object";
    case a::kObjectDoesNotExist: return "object does not exist in the object dictionary";
    case a::kParameterIncompatible: return "general parameter incompatibility";
    case a::kLengthMismatch: return "data type does not match, length of service parameter does not match";
    case a::kLengthTooHigh: return "data type does not match, length of service parameter too high";
    case a::kLengthTooLow: return "data type does not match, length of service parameter too low";
    case a::kSubindexDoesNotExist: return "sub-index does not exist";
    case a::kValueRange: return "invalid value for parameter";
    case a::kValueTooHigh: return "value of parameter written too high";
    case a::kValueTooLow: return "value of parameter written too low";
    case a::kMaxLessThanMin: return "maximum value is less than minimum value";
    case a::kCannotStore: return "data cannot be transferred or stored (an RPDO-only object)";
    case a::kLocalControl: return "data cannot be transferred or stored because of local control";
    case a::kDeviceState: return "data cannot be transferred or stored in the present device state";
    default: return "abort";
  }
}

struct SdoOptions {
  std::string object;  // INDEX[:SUB]
  bool write = false;
  long long value = 0;
  int size = 0;  // 0: the object's own size (from the joint controller's dictionary), else 1, 2, 4
};

// One expedited SDO read or write of an object of every joint's controller (its object
// dictionary: firmware/protocol/README.md, "Joint controller object dictionary").
int sdo_cmd(const Common& o, const SdoOptions& so) {
  unsigned index = 0, sub = 0;
  {
    const std::size_t colon = so.object.find(':');
    char* end = nullptr;
    const std::string is = so.object.substr(0, colon);
    index = static_cast<unsigned>(std::strtoul(is.c_str(), &end, 0));
    bool ok = !is.empty() && *end == '\0' && index <= 0xFFFF;
    if (colon != std::string::npos) {
      const std::string ss = so.object.substr(colon + 1);
      sub = static_cast<unsigned>(std::strtoul(ss.c_str(), &end, 0));
      ok = ok && !ss.empty() && *end == '\0' && sub <= 0xFF;
    }
    if (!ok) {
      std::fprintf(stderr, "dservo sdo: %s: an object is INDEX or INDEX:SUB (0x6081, 0x1018:2; index 0..0xFFFF, sub 0..0xFF)\n",
                   so.object.c_str());
      return 2;
    }
  }
  const int at = dp::od::find_entry(dp::controller_od::table(), static_cast<uint16_t>(index), static_cast<uint8_t>(sub));
  const dp::od::Entry* entry = at >= 0 ? &dp::controller_od::entries()[static_cast<std::size_t>(at)] : nullptr;
  dp::sdo::Message req;
  req.index = static_cast<uint16_t>(index);
  req.subindex = static_cast<uint8_t>(sub);
  if (so.write) {
    const int size = so.size != 0 ? so.size : entry != nullptr ? dp::od::size_bytes(entry->type) : 4;
    const long long lo = -(1ll << (8 * size - 1)), hi = (1ll << (8 * size)) - 1;
    if (so.value < lo || so.value > hi) {
      std::fprintf(stderr, "dservo sdo: --write: %lld does not fit %d bytes (%lld..%lld)\n", so.value, size, lo, hi);
      return 2;
    }
    req.kind = dp::sdo::Kind::kDownloadRequest;
    req.size = static_cast<uint8_t>(size);
    req.data = static_cast<uint32_t>(static_cast<uint64_t>(so.value) & ((1ull << (8 * size)) - 1));
  }
  auto s = open_session("sdo", o);
  if (!s) return 1;
  SupervisorCore& core = s->core();
  std::vector<uint32_t> before;
  for (const auto& v : core.joints()) before.push_back(v.sdo_answers);
  // One joint at a time: each answers in its own slot, and a client waits for each answer.
  int status = 0;
  for (std::size_t k = 0; k < core.joints().size(); ++k) {
    const int joint = core.joints()[k].joint;
    core.sdo(joint, req);
    const bool answered = s->run_until([&] { return core.joints()[k].sdo_answers > before[k]; });
    const std::string name = entry != nullptr ? fmt::format(" ({})", entry->name) : "";
    if (!answered) {
      if (!s->lost()) std::fprintf(stderr, "dservo sdo: joint %d: no answer to 0x%04X:%u within %g s\n", joint, index, sub, o.timeout_s);
      return s->lost() ? 3 : 1;
    }
    const dp::sdo::Message& a = core.joints()[k].last_sdo;
    if (a.kind == dp::sdo::Kind::kAbort) {
      std::printf("joint %d: 0x%04X:%u%s: abort 0x%08X, %s\n", joint, index, sub, name.c_str(), a.data,
                  abort_meaning(a.data));
      status = 3;
    } else if (a.kind == dp::sdo::Kind::kDownloadResponse) {
      std::printf("joint %d: 0x%04X:%u%s written: %lld\n", joint, index, sub, name.c_str(), so.value);
    } else {
      long long v = a.data;
      const int bytes = a.size != 0 ? a.size : 4;
      if (entry != nullptr && dp::od::is_signed(entry->type) && bytes < 8 && (a.data >> (8 * bytes - 1) & 1u) != 0) v -= 1ll << (8 * bytes);
      std::printf("joint %d: 0x%04X:%u%s = %lld (0x%0*X)\n", joint, index, sub, name.c_str(), v, 2 * bytes, a.data);
    }
  }
  return status;
}

}  // namespace

Runner add_supervise_commands(CLI::App& app) {
  auto status = std::make_shared<Common>();
  auto move = std::make_shared<Common>();
  auto stop = std::make_shared<Common>();
  auto json = std::make_shared<bool>(false);
  auto to = std::make_shared<std::vector<double>>();
  auto duration = std::make_shared<double>(1.0);
  CLI::App* cs = app.add_subcommand("status", "the status of commanded joints on a bus (a supervisor session)");
  add_common(cs, *status);
  cs->add_flag("--json", *json, "JSON instead of one line per joint");
  CLI::App* cm = app.add_subcommand("move", "a coordinated move of commanded joints: they start in one SYNC and arrive together");
  add_common(cm, *move);
  cm->add_option("--to", *to, "target per joint, rad")->delimiter(',')->required();
  cm->add_option("--duration-s", *duration, "the move's duration (quintic)")->check(CLI::Range(0.001, 65.535));
  CLI::App* cq = app.add_subcommand("stop", "quick stop of commanded joints: ramp to rest and hold (Quick stop active)");
  add_common(cq, *stop);
  auto stream = std::make_shared<Common>();
  auto so = std::make_shared<StreamOptions>();
  CLI::App* cr = app.add_subcommand("stream", "stream a CSV of knots (q, q', q'' and the torque offset per joint) to commanded joints in CSP");
  add_common(cr, *stream);
  cr->add_option("file", so->file, "the stream file: t_s,q{j}_rad,qd{j}_rad_s,qdd{j}_rad_s2[,tau{j}_Nm] per joint, one row per knot")
      ->required();
  cr->add_option("--knot-period-ms", so->knot_period_ms, "ms between rows: the joints' command.knot_period_ms")
      ->check(CLI::Range(1, 240));
  cr->add_option("--torque-lsb-uNm", so->torque_lsb_uNm, "the joints' command.torque_lsb_uNm")->check(CLI::Range(1, 1000000));
  cr->add_option("--start-window-rad", so->start_window_rad, "how far from the first row a joint may be")
      ->check(CLI::Range(1e-6, 1.0));
  cr->add_option("--model", so->model, "compute each knot's torque offset k_r d of (7) online from this arm model (host_sim/models/*.yaml)");
  cr->add_option("--arm-q", so->arm_q, "with --model: every joint's position, rad (the streamed joints' entries are not used; default 0)")
      ->delimiter(',');
  auto halt = std::make_shared<Common>();
  auto release = std::make_shared<bool>(false);
  CLI::App* ch = app.add_subcommand("halt", "halt commanded joints: ramp to rest and hold; --release: go on");
  add_common(ch, *halt);
  ch->add_flag("--release", *release, "release the halt");
  auto reset = std::make_shared<Common>();
  CLI::App* cf = app.add_subcommand("reset", "fault reset of commanded joints (to Switch on disabled)");
  add_common(cf, *reset);
  auto sdo = std::make_shared<Common>();
  auto sdo_o = std::make_shared<SdoOptions>();
  CLI::App* cd = app.add_subcommand("sdo", "read or write an object of commanded joints' controllers (expedited SDO)");
  add_common(cd, *sdo);
  cd->add_option("object", sdo_o->object, "INDEX or INDEX:SUB (0x6081, 0x1018:2)")->required();
  CLI::Option* wr = cd->add_option("--write", sdo_o->value, "write this integer (the object's own units) instead of reading");
  cd->add_option("--size", sdo_o->size, "bytes of the written value: 1, 2 or 4 (default: the object's)")
      ->check(CLI::IsMember({1, 2, 4}))
      ->needs(wr);
  return [=]() {
    sdo_o->write = cd->parsed() && cd->count("--write") > 0;
    if (cd->parsed()) return sdo_cmd(*sdo, *sdo_o);
    if (cs->parsed()) return status_cmd(*status, *json);
    if (cm->parsed()) return move_cmd(*move, *to, *duration);
    if (cr->parsed()) return stream_cmd(*stream, *so);
    if (ch->parsed()) return halt_cmd(*halt, *release);
    if (cf->parsed()) return reset_cmd(*reset);
    return stop_cmd(*stop);
  };
}

}  // namespace dservo::tools
