// Bringing one drive up, from the controller's side: wait for the drive (its boot-up or
// heartbeat) -> configure it (the expedited SDO writes of startup_writes, one at a time, each
// answered or aborted or timed out) -> start it (NMT Start, then the first valid feedback) ->
// enable it (CiA 402: shutdown -> switch on -> enable operation) -> running. Each phase has its
// timeout in cycles. Config / State / apply: apply() decides the cycle's step and says what to
// send and what to latch; the joint does both. No I/O, no heap.
#pragma once

#include <array>
#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/joint/states.hpp"
#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/frame.hpp"

namespace dservo::joint {

struct BringupConfig {
  uint8_t drive_node_id = 1;
  std::array<SdoWrite, kSdoWrites> writes{};
  uint32_t drive_boot_timeout_cycles = 3000;
  uint32_t sdo_timeout_cycles = 100;
  uint32_t start_timeout_cycles = 500;
  uint32_t enable_timeout_cycles = 1000;

  static BringupConfig from(const JointConfig& c);
};

// What the bring-up needs to know of this cycle's feedback (from the supervisor).
struct BringupFeedback {
  bool fresh = false;  // valid feedback arrived in this cycle
  bool valid = false;  // `state` is from a valid frame since the drive was started
  proto::cia402::State state = proto::cia402::State::kNotReadyToSwitchOn;
  Verdict limits{};  // the feedback against the joint's limits
};

enum class BringupEvent : uint8_t {
  kNone,
  kDriveStarted,     // NMT Start is out: the drive's PDO streams start afresh
  kFeedbackArrived,  // the first valid feedback after the start: enabling begins
  kEnabled,          // the drive reached Operation enabled: close the loop (bumpless) now
};

// The outcome of one cycle: the phase after it, at most one frame to send, an event for the
// joint, and a fault to latch (Verdict::ok() when none).
struct BringupStep {
  Phase phase = Phase::kIdle;
  bool send = false;
  proto::Frame frame{};
  BringupEvent event = BringupEvent::kNone;
  Verdict fault{};
};

class DriveBringup {
 public:
  void configure(const BringupConfig& c) { cfg_ = c; }
  // Start-up begins at `cycle` (NMT Operational): waiting for the drive, nothing sent yet.
  void begin(uint32_t cycle);
  // Start of a cycle: no SDO answer of this cycle yet.
  void begin_cycle() {
    sdo_done_ = false;
    sdo_abort_ = false;
  }

  // The drive's boot-up or heartbeat (it is there).
  void on_drive_seen() { drive_seen_ = true; }
  // An SDO answer of the drive, while configuring.
  void on_sdo_response(const proto::Frame& f, Phase phase);
  // The drive is told to leave Operational (the joint left it): true if it had been started,
  // i.e. the caller must send NMT Enter pre-operational to it.
  bool revoke_start() {
    const bool was = drive_started_;
    drive_started_ = false;
    return was;
  }

  // One cycle of the phases kWaitDrive .. kEnabling (other phases come back unchanged). Updates
  // the controlword of the enabling sequence in `controlword`.
  // `enable_allowed` false: the drive is started and its feedback flows, but enabling waits
  // (a commanded joint whose supervisor has not enabled it), with no timeout.
  BringupStep apply(Phase phase, uint32_t cycle, const BringupFeedback& fb, uint16_t& controlword,
                    bool enable_allowed = true);
  // Enabling again a started and configured drive (a commanded joint re-enabled after its
  // supervisor disabled it): the CiA 402 sequence from `cycle`, with its timeout.
  void begin_enabling(uint32_t cycle) { phase_cycle_ = cycle; }

  bool drive_started() const { return drive_started_; }  // NMT Start sent (and not revoked)
  uint32_t sdo_aborts() const { return sdo_aborts_; }
  void clear_counters() { sdo_aborts_ = 0; }

 private:
  uint32_t since(uint32_t cycle) const { return cycle - phase_cycle_; }

  BringupConfig cfg_{};
  uint32_t phase_cycle_ = 0;  // the cycle the current phase began
  bool drive_seen_ = false;
  bool drive_started_ = false;
  std::size_t sdo_step_ = 0;  // the write in progress
  bool sdo_pending_ = false;  // its request is out
  uint32_t sdo_sent_cycle_ = 0;
  bool sdo_done_ = false;  // set by a matching response in this cycle
  bool sdo_abort_ = false;
  uint32_t sdo_abort_code_ = 0;
  uint32_t sdo_aborts_ = 0;
};

}  // namespace dservo::joint
