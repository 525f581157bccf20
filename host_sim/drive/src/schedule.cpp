#include <fmt/format.h>

#include "dservo/protocol/frame.hpp"
#include "dservo/sim/bus_run.hpp"
#include "schedulers.hpp"

namespace dservo::sim {

namespace {
// Wall-clock heartbeat of the drives while waiting for the controllers (before cycle 0).
constexpr std::int64_t kStartHeartbeat_ns = 100'000'000;
}  // namespace

void wait_for_controllers(Schedule& s, double timeout_s, const std::string& bus_spec) {
  namespace dp = dservo::protocol;
  s.recorder.start_clock();
  s.port.send(s.core.boot());
  const hal::TimeNs t0 = s.clock.now_ns();
  hal::TimeNs next_hb = hal::add_ns(t0, kStartHeartbeat_ns);
  const auto timeout_ns = static_cast<std::int64_t>(timeout_s * 1e9);
  for (;;) {
    if (s.core.controllers_seen() || s.stop != 0) break;
    if (s.port.lost()) throw RunError(fmt::format("--bus {}: the bus went away", bus_spec));
    const hal::TimeNs now = s.clock.now_ns();
    if (hal::elapsed_ns(now, t0) > timeout_ns) {
      std::string missing;
      for (std::size_t k = 0; k < s.core.drive_count(); ++k) {
        if (s.core.controller_seen(k)) continue;
        const auto joint = static_cast<std::uint8_t>(s.core.joint(k));
        missing +=
            fmt::format("{}{} (0x{:03X})", missing.empty() ? "" : ", ", s.core.joint(k),
                        dp::cob_id(dp::FunctionCode::kHeartbeat, dp::controller_node_id(joint)));
      }
      throw RunError(fmt::format(
          "--start-timeout-s {}: no boot-up or heartbeat from the controller of joint {} on {}",
          timeout_s, missing, bus_spec));
    }
    if (hal::time_reached(now, next_hb)) {
      // The drives keep announcing themselves, so a controller started after the simulator
      // still finds them (the boot-up went out before it listened).
      s.port.send(s.core.announce());
      next_hb = hal::add_ns(next_hb, kStartHeartbeat_ns);
    }
    s.port.receive_one(10'000'000);
  }
  // The last word before cycle 0: every drive announces itself once more, so that every
  // controller's first cycle starts from the same knowledge of its drive whether or not it
  // heard the boot-up (a lockstep run must not depend on which process started first).
  s.port.send(s.core.announce());
}

void finish_cycle(Schedule& s) {
  const SimCore::CycleEnd& e = s.core.end_cycle();
  // The first cycle each drive ended in Fault or Fault reaction active (the summary's
  // first_fault_cycle).
  for (std::size_t r = 0; r < e.row_count; ++r) {
    const auto st = static_cast<protocol::cia402::State>(e.rows[r].drive_state);
    if (st != protocol::cia402::State::kFault && st != protocol::cia402::State::kFaultReactionActive) continue;
    for (JointSummary& j : s.summary.joints) {
      if (j.joint == e.rows[r].joint && j.first_fault_cycle < 0) j.first_fault_cycle = e.rows[r].cycle;
    }
  }
  s.port.send(e.frames, e.cycle);
  s.recorder.rows(e.rows.data(), e.row_count);
  s.recorder.close_cycle();
}

}  // namespace dservo::sim
