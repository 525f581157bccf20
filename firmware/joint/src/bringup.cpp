#include "dservo/joint/bringup.hpp"

#include "dservo/protocol/arith.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/sdo.hpp"

namespace dservo::joint {

namespace cia402 = proto::cia402;
namespace nmt = proto::nmt;
namespace sdo = proto::sdo;

BringupConfig BringupConfig::from(const JointConfig& c) {
  BringupConfig b;
  b.drive_node_id = c.drive_node_id;
  b.writes = startup_writes(c);
  b.drive_boot_timeout_cycles = c.drive_boot_timeout_cycles;
  b.sdo_timeout_cycles = c.sdo_timeout_cycles;
  b.start_timeout_cycles = c.start_timeout_cycles;
  b.enable_timeout_cycles = c.enable_timeout_cycles;
  return b;
}

void DriveBringup::begin(uint32_t cycle) {
  phase_cycle_ = cycle;
  drive_seen_ = false;
  drive_started_ = false;
  sdo_step_ = 0;
  sdo_pending_ = false;
}

void DriveBringup::on_sdo_response(const proto::Frame& f, Phase phase) {
  if (!sdo_pending_ || phase != Phase::kConfigure) return;
  sdo::Message m;
  if (sdo::decode_response(cfg_.drive_node_id, f, m) != sdo::DecodeStatus::kOk) return;
  const SdoWrite& w = cfg_.writes[sdo_step_];
  if (m.index != w.index || m.subindex != w.subindex) return;  // not the answer we wait for
  if (m.kind == sdo::Kind::kDownloadResponse) {
    sdo_done_ = true;
  } else if (m.kind == sdo::Kind::kAbort) {
    sdo_abort_ = true;
    sdo_abort_code_ = m.data;
  }
}

BringupStep DriveBringup::apply(Phase phase, uint32_t cycle, const BringupFeedback& fb,
                                 uint16_t& controlword, bool enable_allowed) {
  BringupStep s;
  s.phase = phase;
  const auto enter = [&](Phase p) {
    s.phase = p;
    phase_cycle_ = cycle;
  };
  switch (phase) {
    case Phase::kWaitDrive:
      if (drive_seen_) {
        enter(Phase::kConfigure);
        sdo_step_ = 0;
        sdo_pending_ = false;
      } else if (since(cycle) >= cfg_.drive_boot_timeout_cycles) {
        s.fault = Verdict{FaultKind::kDriveHeartbeat, 0};
      }
      break;
    case Phase::kConfigure:
      if (sdo_abort_) {
        proto::sat_increment(sdo_aborts_);
        s.fault = Verdict{FaultKind::kSdoAbort, cfg_.writes[sdo_step_].index};
        break;
      }
      if (sdo_done_) {
        sdo_pending_ = false;
        ++sdo_step_;
      }
      if (sdo_step_ >= cfg_.writes.size()) {
        s.send = nmt::encode_nmt({nmt::Command::kStart, cfg_.drive_node_id}, s.frame);
        drive_started_ = true;
        s.event = BringupEvent::kDriveStarted;
        enter(Phase::kStartDrive);
        break;
      }
      if (!sdo_pending_) {
        const SdoWrite& w = cfg_.writes[sdo_step_];
        const sdo::Message m{sdo::Kind::kDownloadRequest, w.index, w.subindex, w.size, w.value};
        s.send = sdo::encode_request(cfg_.drive_node_id, m, s.frame);
        sdo_pending_ = true;
        sdo_sent_cycle_ = cycle;
      } else if (cycle - sdo_sent_cycle_ >= cfg_.sdo_timeout_cycles) {
        s.fault = Verdict{FaultKind::kSdoTimeout, cfg_.writes[sdo_step_].index};
      }
      break;
    case Phase::kStartDrive:
      if (fb.fresh && !enable_allowed) {
        phase_cycle_ = cycle;  // started, feedback flows: waiting to be enabled, no timeout
      } else if (fb.fresh) {
        enter(Phase::kEnabling);
        s.event = BringupEvent::kFeedbackArrived;
        s.fault = fb.limits;
        if (fb.limits.ok()) {
          controlword = cia402::controlword_toward_operation_enabled(fb.state, controlword);
        }
      } else if (since(cycle) >= cfg_.start_timeout_cycles) {
        s.fault = Verdict{FaultKind::kStartTimeout, 0};
      }
      break;
    case Phase::kEnabling:
      if (fb.valid && fb.state == cia402::State::kOperationEnabled && fb.fresh) {
        enter(Phase::kRunning);
        s.event = BringupEvent::kEnabled;
        controlword = cia402::cw::kCmdEnableOperation;
      } else if (since(cycle) >= cfg_.enable_timeout_cycles) {
        s.fault = Verdict{FaultKind::kEnableTimeout, static_cast<uint16_t>(fb.state)};
      } else if (fb.fresh) {
        controlword = cia402::controlword_toward_operation_enabled(fb.state, controlword);
      }
      break;
    case Phase::kIdle:
    case Phase::kRunning:
    case Phase::kStopping:
    case Phase::kFault:
    case Phase::kShutdown:
      break;
  }
  return s;
}

}  // namespace dservo::joint
