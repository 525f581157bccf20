// A stand-in joint controller for the tests of `dservo-sim run`: node 0x40 + j, made of the
// protocol's master-side helpers only. It follows the controller side of the lockstep
// contract (host_sim/README.md): boot-up, heartbeat every 100 ms of wall clock until the first
// SYNC and every 100 cycles after; per SYNC one RPDO1, sent after the drive's TPDO1 once the
// drive is Operational, both bound to the SYNC counter (protocol/e2e.hpp). Start-up: SDO 0x6060 =
// -1, 0x2012, 0x2011, 0x1016, 0x1017, NMT Start, CiA 402 enable by
// `controlword_toward_operation_enabled`; then a PID voltage law on the joint angle. Ends when the
// drive announces NMT Stopped (the end of the simulator's run).
//
//   standin_controller --bus SPEC --joint J --target-rad Q [--kp V/rad] [--ki V/(rad s)]
//                      [--kr GEAR] [--cpr COUNTS] [--lsb-uV N] [--limit-V V] [--consumer-ms MS]
// Prints "RESULT joint=J cycles=N running=N q_rad=Q rejected=N" and exits 0; 1 on a timeout or
// an SDO abort.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "dservo/buslink/filters.hpp"
#include "dservo/buslink/frame_bridge.hpp"
#include "dservo/buslink/lockstep.hpp"
#include "dservo/buslink/sync_clock.hpp"
#include "dservo/hal/bus_factory.h"
#include "dservo/protocol/protocol.hpp"

namespace dp = dservo::protocol;
namespace c4 = dservo::protocol::cia402;
namespace nmt = dservo::protocol::nmt;
namespace hal = dservo::hal;
namespace buslink = dservo::buslink;

namespace {

struct Args {
  std::string bus;
  int joint = 1;
  double target_rad = 0.0;
  double kp = 2000.0, ki = 5000.0;
  double kr = 100.0;
  double cpr = 4096.0;
  std::uint32_t lsb_uV = 20000;
  double limit_V = 200.0;
  std::uint16_t consumer_ms = 500;
};

bool parse(int argc, char** argv, Args& a) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--bus") {
      a.bus = v;
    } else if (k == "--joint") {
      a.joint = std::atoi(v);
    } else if (k == "--target-rad") {
      a.target_rad = std::atof(v);
    } else if (k == "--kp") {
      a.kp = std::atof(v);
    } else if (k == "--ki") {
      a.ki = std::atof(v);
    } else if (k == "--kr") {
      a.kr = std::atof(v);
    } else if (k == "--cpr") {
      a.cpr = std::atof(v);
    } else if (k == "--lsb-uV") {
      a.lsb_uV = static_cast<std::uint32_t>(std::atol(v));
    } else if (k == "--limit-V") {
      a.limit_V = std::atof(v);
    } else if (k == "--consumer-ms") {
      a.consumer_ms = static_cast<std::uint16_t>(std::atoi(v));
    } else {
      std::fprintf(stderr, "standin_controller: unknown option %s\n", k.c_str());
      return false;
    }
  }
  return !a.bus.empty() && a.joint >= 1 && a.joint <= 6;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  if (!parse(argc, argv, a)) return 2;
  hal::OpenResult r = hal::open_bus(a.bus);
  if (!r) {
    std::fprintf(stderr, "standin_controller: %s\n", r.error.c_str());
    return 1;
  }
  hal::CanBus& bus = *r.bus;
  const auto joint = static_cast<std::uint8_t>(a.joint);
  const std::uint8_t drive = dp::drive_node_id(joint);
  const std::uint8_t self = dp::controller_node_id(joint);
  // The controller's side of the bus contract (firmware/buslink): only its drive's frames, the
  // one frame bridge, the cycle number from the SYNC, its RPDO1 last in every cycle.
  hal::CanFilterTable filters;
  buslink::filter_table(buslink::controller_listens_to(drive), filters);
  bus.set_filters(filters);
  buslink::FrameBridge bridge;
  buslink::SyncClock sync_clock;
  auto send = [&](const dp::Frame& f) {
    hal::CanFrame h;
    if (buslink::to_hal(f, h)) bus.send(h, hal::Timeout::from_ms(100));
  };

  const auto limit_raw = static_cast<std::uint32_t>(std::lround(a.limit_V * 1e6 / a.lsb_uV));
  struct Write {
    std::uint16_t index;
    std::uint8_t sub, size;
    std::uint32_t value;
  };
  const Write writes[] = {{0x6060, 0, 1, 0xFF},
                          {0x2012, 0, 4, a.lsb_uV},
                          {0x2011, 0, 2, limit_raw},
                          {0x1016, 1, 4, nmt::consumer_entry(self, a.consumer_ms)},
                          {0x1017, 0, 2, 100}};
  const std::size_t n_writes = sizeof writes / sizeof writes[0];

  enum class Phase { kConfigure, kEnabling, kRunning } phase = Phase::kConfigure;
  std::size_t next_write = 0;
  bool sdo_pending = false;
  bool expect_feedback = false;  // the drive is Operational: step on its TPDO1
  bool synced = false;
  std::uint32_t cycles = 0, running = 0, rejected = 0;
  dp::E2ECheckerState fb_rx, st_rx;
  dp::Feedback fb;
  bool have_fb = false;
  std::uint16_t cw = 0;
  double integral = 0.0;
  const double period_s = 0.001;
  const double counts_to_rad = 2.0 * M_PI / a.cpr / a.kr;

  dp::Frame f;
  nmt::encode_boot_up(self, f);
  send(f);
  auto last_hb = std::chrono::steady_clock::now();

  // One control step: the frames of the cycle are in; send what is due, RPDO1 last.
  auto act = [&]() {
    double v = 0.0;
    if (phase == Phase::kConfigure) {
      if (!sdo_pending && next_write < n_writes) {
        const Write& w = writes[next_write];
        dp::Frame rq;
        dp::sdo::encode_request(
            drive, {dp::sdo::Kind::kDownloadRequest, w.index, w.sub, w.size, w.value}, rq);
        send(rq);
        sdo_pending = true;
      } else if (!sdo_pending && next_write == n_writes) {
        dp::Frame s;
        nmt::encode_nmt({nmt::Command::kStart, drive}, s);
        send(s);
        phase = Phase::kEnabling;
      }
    } else if (phase == Phase::kEnabling) {
      const c4::State st = have_fb ? fb.state : c4::State::kNotReadyToSwitchOn;
      cw = c4::controlword_toward_operation_enabled(st, cw);
      if (have_fb && fb.state == c4::State::kOperationEnabled) phase = Phase::kRunning;
    }
    if (phase == Phase::kRunning && have_fb) {
      ++running;
      const double q = static_cast<double>(fb.position_counts) * counts_to_rad;
      const double e = a.target_rad - q;
      const double u = a.kp * e + a.ki * integral;
      v = std::fmax(-a.limit_V, std::fmin(a.limit_V, u));
      if (v == u) integral += e * period_s;  // anti-windup: integrate only unsaturated
    }
    dp::Frame cmd;
    if (dp::encode_command_bound(drive,
                                 {cw, dp::SetpointKind::kVoltage,
                                  dp::voltage_to_raw(static_cast<float>(v), a.lsb_uV).raw},
                                 sync_clock.counter(), cmd) == dp::CodecStatus::kOk) {
      send(cmd);
    }
    if (phase != Phase::kConfigure) expect_feedback = true;
  };

  for (;;) {
    hal::CanFrame h;
    const hal::Status st = bus.receive(h, hal::Timeout::from_ms(synced ? 5000 : 100));
    if (!synced) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last_hb > std::chrono::milliseconds(100)) {
        nmt::encode_heartbeat(self, nmt::NodeState::kPreOperational, f);
        send(f);
        last_hb = now;
      }
    }
    if (st == hal::Status::timeout) {
      if (synced) {
        std::fprintf(stderr, "standin_controller: no frame for 5 s\n");
        return 1;
      }
      continue;
    }
    if (st != hal::Status::ok) return 1;
    dp::Frame in;
    if (!bridge.to_protocol(h, in)) continue;  // not a protocol frame: never acted on

    dp::sync::Sync s;
    if (dp::sync::decode_sync(in, s)) {
      synced = true;
      const buslink::SyncClock::Tick tick = sync_clock.on_sync(s);
      if (!tick.new_cycle) continue;  // a duplicated SYNC
      cycles = tick.cycle + 1;
      if (cycles % 100 == 1) {
        nmt::encode_heartbeat(self, nmt::NodeState::kOperational, f);
        send(f);
      }
      if (!expect_feedback) act();
      continue;
    }
    if (buslink::is_cycle_feedback(in, drive)) {
      const dp::ReceiveResult rr = dp::receive_feedback_bound(
          drive, dp::feedback_checker_config(drive), fb_rx, in, sync_clock.counter(), fb);
      if (rr.status == dp::CodecStatus::kOk) {
        have_fb = true;
      } else {
        ++rejected;
      }
      if (expect_feedback) act();
      continue;
    }
    if (in.id == dp::cob_id(dp::FunctionCode::kTpdo2, drive)) {
      dp::DriveStatus ds;
      if (dp::receive_drive_status(drive, dp::drive_status_checker_config(drive), st_rx, in, ds)
              .status != dp::CodecStatus::kOk) {
        ++rejected;
      }
      continue;
    }
    dp::sdo::Message m;
    if (dp::sdo::decode_response(drive, in, m) == dp::sdo::DecodeStatus::kOk) {
      if (m.kind == dp::sdo::Kind::kAbort) {
        std::fprintf(stderr, "standin_controller: SDO abort 0x%08X on 0x%04X\n", m.data, m.index);
        return 1;
      }
      if (m.kind == dp::sdo::Kind::kDownloadResponse && sdo_pending) {
        sdo_pending = false;
        ++next_write;
      }
      continue;
    }
    nmt::Heartbeat hb;
    if (nmt::decode_heartbeat(in, hb) && hb.node_id == drive &&
        hb.state == nmt::NodeState::kStopped) {
      break;  // the simulator ended its run
    }
  }
  const double q = static_cast<double>(fb.position_counts) * counts_to_rad;
  std::printf("RESULT joint=%d cycles=%u running=%u q_rad=%.9f rejected=%u\n", a.joint, cycles,
              running, q, rejected);
  return 0;
}
