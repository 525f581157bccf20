// A drive amplifier in the test process: the protocol's own pieces (NMT slave, SDO server on the
// object dictionary, CiA 402 drive_step, E2E senders and checker) around a motor
// k_m / (s (1 + s T_m)) integrated exactly for a constant voltage over each cycle. Tests feed
// the joint's output frames in with receive() and take the next cycle's frames from produce().
// Hooks let a test corrupt, drop or replace what the drive sends.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "dservo/buslink/lockstep.hpp"
#include "dservo/protocol/protocol.hpp"

namespace dservo::testing {

namespace dp = dservo::protocol;

struct ScriptedDrive {
  uint8_t node = 1;
  double k_m = 0.5;       // rad/(V s), G_v / k_v
  double T_m_s = 0.0375;  // motor time constant
  double period_s = 0.001;
  uint32_t cpr = 4096;
  bool initialised = true;
  bool fault_present = false;
  // Stand-ins for what goes wrong: a load on the motor as an equivalent voltage (added after
  // the drive's limit: what the drive cannot counter), and an encoder that stops updating
  // (the feedback repeats the last reported count while the motor moves on).
  double load_V = 0;
  bool freeze_encoder = false;
  int32_t last_counts = 0;

  dp::nmt::NodeMachine nmt{};
  dp::od::Store od{};
  dp::cia402::DriveState fsa{};
  dp::E2ESender st_tx{};
  dp::E2ECheckerState cmd_st{};  // bound to sync_counter (protocol/e2e.hpp)
  uint16_t controlword = 0;
  int16_t setpoint_raw = 0;
  uint16_t last_statusword = 0xFFFF;
  bool send_status = false;
  double theta_rad = 0, omega_rad_s = 0, applied_V = 0;
  std::vector<dp::Frame> pending;  // answers queued for the next produce()
  std::vector<uint16_t> controlwords_seen;
  std::vector<dp::sdo::Message> sdo_writes_seen;
  std::vector<dp::Frame> rpdo_seen;
  uint32_t cycle = 0;
  // The SYNC counter of the cycle produce() made last (what the joint's step must be given as
  // StepInputs::sync_counter): its TPDO1 and the RPDO1 answering it are bound to it.
  uint8_t sync_counter = 0;

  ScriptedDrive() { dp::od::reset_to_defaults(od); }

  int64_t get(uint16_t i, uint8_t s = 0) const {
    int64_t v = 0;
    dp::od::get(od, i, s, v);
    return v;
  }

  dp::Frame boot() {
    dp::nmt::node_boot(nmt);
    dp::Frame f;
    dp::nmt::encode_boot_up(node, f);
    return f;
  }

  void receive(const dp::Frame& f) {
    if (f.id == 0) {
      dp::nmt::NmtRequest r;
      if (dp::nmt::decode_nmt(f, r) && dp::nmt::nmt_addresses(r.node_id, node)) {
        const auto before = nmt.state;
        const auto ev = dp::nmt::node_apply(nmt, r.command);
        if (ev.reset_application) dp::od::reset_to_defaults(od);
        if (ev.send_boot_up) {
          dp::Frame b;
          dp::nmt::encode_boot_up(node, b);
          pending.push_back(b);
        }
        if (nmt.state == dp::nmt::NodeState::kOperational &&
            before != dp::nmt::NodeState::kOperational) {
          send_status = true;
        }
      }
      return;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kSdoRx, node)) {
      dp::sdo::Message m;
      if (dp::sdo::decode_request(node, f, m) == dp::sdo::DecodeStatus::kOk &&
          m.kind == dp::sdo::Kind::kDownloadRequest) {
        sdo_writes_seen.push_back(m);
      }
      dp::Frame r;
      if (dp::sdo::serve(node, od, f, r)) pending.push_back(r);
      return;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kRpdo1, node)) {
      rpdo_seen.push_back(f);
      if (!dp::nmt::pdo_allowed(nmt.state)) return;
      dp::Command c;
      const auto cfg = dp::command_checker_config(node);
      if (dp::receive_command_bound(node, cfg, cmd_st, f, sync_counter, c).status ==
          dp::CodecStatus::kOk) {
        controlword = c.controlword;
        setpoint_raw = c.setpoint_raw;
        if (controlwords_seen.empty() || controlwords_seen.back() != c.controlword) {
          controlwords_seen.push_back(c.controlword);
        }
      }
    }
  }

  // Advance the motor one cycle on the voltage in force, then the frames of the new cycle in the
  // order of rule 1 of the bus contract (no SYNC here: the joint does not need it): queued
  // answers, heartbeat every 100 cycles, TPDO2 on change, TPDO1 last.
  std::vector<dp::Frame> produce() {
    sync_counter = dp::sync::next_counter(sync_counter, dp::sync::kMaxOverflow);
    dp::e2e_open_cycle(cmd_st, sync_counter);
    std::vector<dp::Frame> out;
    out.swap(pending);
    const bool op = nmt.state == dp::nmt::NodeState::kOperational;
    dp::cia402::DriveInputs in;
    in.controlword = op ? controlword : 0;  // leaving Operational disables (0x6007 contract)
    in.initialised = initialised;
    in.fault_present = fault_present;
    in.fault_reaction_done = true;
    in.voltage_present = true;
    const auto st = dp::cia402::drive_step({}, fsa, in);
    const uint32_t lsb = static_cast<uint32_t>(get(0x2012));
    const double lim = static_cast<double>(get(0x2011)) * lsb * 1e-6;
    double v = 0;
    if (dp::cia402::power_stage_enabled(st.state) && op &&
        dp::setpoint_matches_mode(dp::SetpointKind::kVoltage, static_cast<int8_t>(get(0x6060)))) {
      v = static_cast<double>(dp::voltage_from_raw(setpoint_raw, lsb));
      v = std::fmax(-lim, std::fmin(lim, v));
    }
    applied_V = v;
    v += load_V;
    const double w_inf = k_m * v, a = std::exp(-period_s / T_m_s);
    theta_rad += w_inf * period_s + (omega_rad_s - w_inf) * T_m_s * (1 - a);
    omega_rad_s = w_inf + (omega_rad_s - w_inf) * a;
    if (cycle % 100 == 0 && nmt.state != dp::nmt::NodeState::kInitialising) {
      dp::Frame h;
      dp::nmt::encode_heartbeat(node, nmt.state, h);
      out.push_back(h);
    }
    ++cycle;
    if (op) {
      if (send_status || st.statusword != last_statusword) {
        dp::DriveStatus s{st.statusword, static_cast<int8_t>(get(0x6060)), 0};
        dp::Frame f;
        dp::encode_drive_status(node, s, st_tx, f);
        out.push_back(f);
        last_statusword = st.statusword;
        send_status = false;
      }
      dp::Feedback fb;
      fb.state = st.state;
      const double counts_per_rad = cpr / (2 * M_PI);
      fb.position_counts =
          freeze_encoder ? last_counts : dp::position_to_raw(theta_rad * counts_per_rad).raw;
      last_counts = fb.position_counts;
      fb.velocity_raw = dp::velocity_to_raw(static_cast<float>(omega_rad_s * counts_per_rad)).raw;
      dp::Frame f;
      dp::encode_feedback_bound(node, fb, sync_counter, f);
      out.push_back(f);
    }
    std::vector<dp::Frame> ordered(out.size());
    const dservo::buslink::DriveBurst burst{out.data(), out.size()};
    ordered.resize(
        dservo::buslink::order_cycle_start(&burst, 1, nullptr, ordered.data(), ordered.size()));
    return ordered;
  }
};

}  // namespace dservo::testing
