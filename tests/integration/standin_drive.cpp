// A small stand-in drive amplifier for the integration and vm tests (the full simulator is
// dservo-sim): one motor k_m / (s (1 + s T_m)) integrated exactly per cycle for a constant
// voltage, behind the protocol (boot-up, heartbeat, SDO server, NMT slave, CiA 402 drive_step,
// E2E checked RPDO1, TPDO2 on change, TPDO1) and the SYNC producer of the bus.
//
//   standin_drive --bus SPEC [--mode lockstep|realtime] [--joint J] [--cycles N]
//                 [--k-m 0.5] [--t-m 0.0375] [--cpr 4096] [--q0-rad 0] [--k-r 100]
//                 [--wait-ms 100] [--rpdo-timeout-cycles 200]
//
// Cycle: advance the motor on the voltage in force, then the heartbeat (when due), SYNC(counter),
// TPDO2 (if changed) and TPDO1 last, in the order of rule 1 of the bus contract
// (firmware/buslink/include/dservo/buslink/lockstep.hpp); TPDO1 and the RPDO1 it waits for are
// bound to the SYNC counter (protocol/e2e.hpp). Lockstep: the next cycle starts when this
// joint's cycle has ended (rule 3: an RPDO1 of the cycle passed the binding) or after
// --wait-ms; realtime: on its own 1 ms timer. SYNC starts only after the controller's boot-up
// or heartbeat has been seen, so that both ends count cycles from the same SYNC. At the end
// (N cycles, SIGINT/SIGTERM) one line: "RESULT key=value ...".
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/hal/clock.h"
#include "dservo/hal/periodic_timer.h"
#include "dservo/protocol/protocol.hpp"

namespace {

namespace dp = dservo::protocol;
namespace hal = dservo::hal;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) {
  g_stop = 1;
}

struct Drive {
  uint8_t node = 1, controller = 0x41;
  double k_m = 0.5, T_m = 0.0375, period = 0.001, counts_per_rad = 4096 / (2 * M_PI);
  uint32_t rpdo_timeout_cycles = 200;
  hal::CanBus* bus = nullptr;
  dp::nmt::NodeMachine nmt{};
  dp::od::Store od{};
  dp::cia402::DriveState fsa{};
  dp::E2ESender st_tx{};
  dp::E2ECheckerState cmd_st{};
  uint16_t controlword = 0;
  int16_t setpoint = 0;
  uint16_t last_sw = 0xFFFF;
  bool status_due = false, fault = false;
  uint32_t stale = 0;
  uint8_t sync_counter = 0;
  double theta = 0, omega = 0, peak_v = 0;
  uint64_t cycles = 0, tpdo1_sent = 0, rpdo1_frames = 0, rpdo1_ok = 0, missing_commands = 0,
           sdo_served = 0, emcy_sent = 0, nmt_seen = 0;
  bool controller_seen = false;
  bool got_command = false;  // an RPDO1 of the current cycle passed the binding

  int64_t get(uint16_t i, uint8_t s = 0) const {
    int64_t v = 0;
    dp::od::get(od, i, s, v);
    return v;
  }
  void send(const dp::Frame& f) {
    hal::CanFrame h;
    if (dservo::buslink::to_hal(f, h)) bus->send(h, hal::Timeout::from_ms(10));
  }
  void emcy(uint16_t code) {
    dp::emcy::Emergency e;
    e.error_code = code;
    e.error_register = dp::emcy::error_register_bits(code);
    dp::Frame f;
    if (dp::emcy::encode_emcy(node, e, f)) send(f);
    ++emcy_sent;
  }

  void boot() {
    dp::od::reset_to_defaults(od);
    dp::nmt::node_boot(nmt);
    dp::Frame f;
    dp::nmt::encode_boot_up(node, f);
    send(f);
  }

  // Returns true if `f` ends the controller's cycle (rule 3).
  bool receive(const dp::Frame& f) {
    if (f.id == dp::kNmtCobId) {
      dp::nmt::NmtRequest r;
      if (!dp::nmt::decode_nmt(f, r)) return false;
      if (dp::nmt::nmt_addresses(r.node_id, controller)) controller_seen = true;
      if (!dp::nmt::nmt_addresses(r.node_id, node)) return false;
      ++nmt_seen;
      const auto before = nmt.state;
      const auto ev = dp::nmt::node_apply(nmt, r.command);
      if (ev.reset_application) dp::od::reset_to_defaults(od);
      if (ev.send_boot_up) {
        dp::Frame b;
        dp::nmt::encode_boot_up(node, b);
        send(b);
      }
      if (nmt.state == dp::nmt::NodeState::kOperational &&
          before != dp::nmt::NodeState::kOperational) {
        status_due = true;
        stale = 0;
      }
      return false;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kHeartbeat, controller)) {
      controller_seen = true;
      return false;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kSdoRx, node)) {
      dp::Frame r;
      if (dp::nmt::sdo_allowed(nmt.state) && dp::sdo::serve(node, od, f, r)) {
        send(r);
        ++sdo_served;
      }
      return false;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kRpdo1, node)) {
      ++rpdo1_frames;
      dp::Command c;
      const dp::ReceiveResult rr = dp::receive_command_bound(node, dp::command_checker_config(node),
                                                             cmd_st, f, sync_counter, c);
      const bool bound = rr.e2e == dp::E2EStatus::kOk;  // the answer to this cycle
      got_command = got_command || bound;
      if (dp::nmt::pdo_allowed(nmt.state) && rr.status == dp::CodecStatus::kOk) {
        ++rpdo1_ok;
        controlword = c.controlword;
        setpoint = dp::setpoint_matches_mode(c.kind, static_cast<int8_t>(get(0x6060)))
                       ? c.setpoint_raw
                       : 0;
        stale = 0;
      }
      return dservo::buslink::ends_controller_cycle(f, node,
                                                    dservo::buslink::command_verdict(rr.e2e));
    }
    return false;
  }

  // One cycle: the plant on the voltage in force, then the cycle's frames.
  void cycle() {
    ++cycles;
    // The new cycle's SYNC counter first: its TPDO1 and the RPDO1 answering it are bound to it.
    sync_counter = dp::sync::next_counter(sync_counter, dp::sync::kMaxOverflow);
    dp::e2e_open_cycle(cmd_st, sync_counter);
    const bool op = nmt.state == dp::nmt::NodeState::kOperational;
    if (op && dp::cia402::power_stage_enabled(fsa.state) && !got_command) {
      if (++stale >= rpdo_timeout_cycles && !fault) {
        fault = true;
        emcy(dp::emcy::code::kRpdoTimeout);
      }
    }
    got_command = false;
    dp::cia402::DriveInputs in;
    in.controlword = op ? controlword : 0;  // leaving Operational disables (0x6007 contract)
    in.fault_present = fault;
    in.fault_reaction_done = true;
    in.voltage_present = true;
    if (fault && (controlword & 0x80)) fault = false;  // a reset request clears the cause
    const uint32_t lsb = static_cast<uint32_t>(get(0x2012));
    const double lim = static_cast<double>(get(0x2011)) * lsb * 1e-6;
    double v = 0;
    const auto st = dp::cia402::drive_step({}, fsa, in);
    if (op && dp::cia402::power_stage_enabled(st.state)) {
      v = static_cast<double>(dp::voltage_from_raw(setpoint, lsb));
      v = std::fmax(-lim, std::fmin(lim, v));
    }
    peak_v = std::fmax(peak_v, std::fabs(v));
    const double w_inf = k_m * v, a = std::exp(-period / T_m);
    theta += w_inf * period + (omega - w_inf) * T_m * (1 - a);
    omega = w_inf + (omega - w_inf) * a;

    // The cycle's burst in the order of rule 1: heartbeat (when due), SYNC, TPDO2, TPDO1.
    dp::Frame burst[3];
    std::size_t n = 0;
    dp::Frame f;
    if (cycles % 100 == 1 && dp::nmt::encode_heartbeat(node, nmt.state, f)) burst[n++] = f;
    if (op && (status_due || st.statusword != last_sw)) {
      dp::encode_drive_status(node, {st.statusword, static_cast<int8_t>(get(0x6060)), 0}, st_tx, f);
      burst[n++] = f;
      last_sw = st.statusword;
      status_due = false;
    }
    if (op) {
      dp::Feedback fb;
      fb.state = st.state;
      fb.position_counts = dp::position_to_raw(theta * counts_per_rad).raw;
      fb.velocity_raw = dp::velocity_to_raw(static_cast<float>(omega * counts_per_rad)).raw;
      dp::encode_feedback_bound(node, fb, sync_counter, f);
      burst[n++] = f;
    }
    dp::Frame sync;
    dp::sync::encode_sync({true, sync_counter}, sync);
    const dservo::buslink::DriveBurst b{burst, n};
    dp::Frame ordered[4];
    const std::size_t m = dservo::buslink::order_cycle_start(&b, 1, &sync, ordered, 4);
    for (std::size_t i = 0; i < m; ++i) send(ordered[i]);
    if (op) ++tpdo1_sent;
  }
};

}  // namespace

int main(int argc, char** argv) {
  std::string bus_spec, mode = "lockstep";
  long max_cycles = -1;
  int joint = 1;
  double wait_ms = 100, q0 = 0, k_r = 100;
  Drive d;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--bus")
      bus_spec = v;
    else if (a == "--mode")
      mode = v;
    else if (a == "--joint")
      joint = std::atoi(v.c_str());
    else if (a == "--cycles")
      max_cycles = std::atol(v.c_str());
    else if (a == "--k-m")
      d.k_m = std::atof(v.c_str());
    else if (a == "--t-m")
      d.T_m = std::atof(v.c_str());
    else if (a == "--cpr")
      d.counts_per_rad = std::atof(v.c_str()) / (2 * M_PI);
    else if (a == "--q0-rad")
      q0 = std::atof(v.c_str());
    else if (a == "--k-r")
      k_r = std::atof(v.c_str());
    else if (a == "--wait-ms")
      wait_ms = std::atof(v.c_str());
    else if (a == "--rpdo-timeout-cycles")
      d.rpdo_timeout_cycles = static_cast<uint32_t>(std::atol(v.c_str()));
    else {
      std::fprintf(stderr, "standin_drive: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (bus_spec.empty() || (mode != "lockstep" && mode != "realtime") || joint < 1 || joint > 6) {
    std::fprintf(stderr, "usage: standin_drive --bus SPEC [--mode lockstep|realtime] ...\n");
    return 2;
  }
  d.node = dp::drive_node_id(static_cast<uint8_t>(joint));
  d.controller = dp::controller_node_id(static_cast<uint8_t>(joint));
  d.theta = q0 * k_r;
  std::signal(SIGINT, on_stop);
  std::signal(SIGTERM, on_stop);
  hal::OpenResult bus = hal::open_bus(bus_spec);
  if (!bus) {
    std::fprintf(stderr, "standin_drive: %s\n", bus.error.c_str());
    return 4;
  }
  d.bus = bus.bus.get();
  hal::CanFrame h;
  dservo::buslink::FrameBridge bridge;
  dp::Frame f;
  // Wait for the controller (boot-up or heartbeat) before the first SYNC.
  while (!g_stop && !d.controller_seen) {
    if (d.bus->receive(h, hal::Timeout::from_ms(100)) == hal::Status::ok &&
        bridge.to_protocol(h, f)) {
      d.receive(f);
    }
  }
  d.boot();
  hal::PosixClock clock;
  hal::PeriodicTimer timer(clock, static_cast<int64_t>(d.period * 1e9));
  timer.start();
  while (!g_stop && (max_cycles < 0 || static_cast<long>(d.cycles) < max_cycles)) {
    if (mode == "realtime") {
      timer.wait();
      while (d.bus->receive(h, hal::Timeout::no_wait()) == hal::Status::ok) {
        if (bridge.to_protocol(h, f)) d.receive(f);
      }
      d.cycle();
    } else {
      d.cycle();
      // Lockstep: the cycle ends with the end of this joint's cycle (bounded wait).
      const hal::TimeNs until = hal::add_ns(clock.now_ns(), static_cast<int64_t>(wait_ms * 1e6));
      bool got = false;
      while (!got && !g_stop) {
        const int64_t left = hal::elapsed_ns(until, clock.now_ns());
        if (left <= 0) break;
        if (d.bus->receive(h, hal::Timeout::from_ns(left)) != hal::Status::ok) continue;
        if (bridge.to_protocol(h, f)) got = d.receive(f);
      }
      if (!got) ++d.missing_commands;
    }
  }
  std::printf(
      "RESULT cycles=%llu tpdo1_sent=%llu rpdo1_frames=%llu rpdo1_ok=%llu rpdo1_late=%u "
      "rpdo1_repeated=%u rpdo1_wrong_crc=%u rpdo1_wrong_sequence=%u missing_commands=%llu "
      "sdo_served=%llu emcy_sent=%llu overruns=%llu q_final_rad=%.9f peak_V=%.6f state=%u\n",
      static_cast<unsigned long long>(d.cycles), static_cast<unsigned long long>(d.tpdo1_sent),
      static_cast<unsigned long long>(d.rpdo1_frames), static_cast<unsigned long long>(d.rpdo1_ok),
      d.cmd_st.counters.late, d.cmd_st.counters.repeated, d.cmd_st.counters.wrong_crc,
      d.cmd_st.counters.wrong_sequence, static_cast<unsigned long long>(d.missing_commands),
      static_cast<unsigned long long>(d.sdo_served), static_cast<unsigned long long>(d.emcy_sent),
      static_cast<unsigned long long>(timer.overruns()), d.theta / k_r, d.peak_v,
      static_cast<unsigned>(d.fsa.state));
  std::fflush(stdout);
  return 0;
}
