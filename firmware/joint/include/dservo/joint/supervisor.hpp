// Supervision of one joint's drive from the controller's side: every feedback (TPDO1) and
// status (TPDO2) frame is checked (id, E2E, length) before it may touch state, a watchdog
// counts the cycles without valid feedback, the measured joint position and velocity are held
// to their limits, the drive's own state is watched while the loop is closed, and the drive's
// heartbeat is consumed. It only judges: a failed check comes back as a Verdict, which the
// joint latches as its fault. No I/O, no heap.
#pragma once

#include <array>
#include <cstdint>

#include "dservo/joint/config.hpp"
#include "dservo/joint/encoder.hpp"
#include "dservo/joint/states.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"

namespace dservo::joint {

struct SupervisorConfig {
  uint8_t drive_node_id = 1;
  uint32_t feedback_missing_cycles = 5;     // bad cycles in a row that fault
  uint32_t window_cycles = 200;             // feedback quality: the last N cycles ...
  uint32_t window_bad_max = 15;             // ... may hold at most K bad ones
  uint32_t drive_heartbeat_timeout_ms = 0;  // 0: the drive's heartbeat is not watched
  Limits limits{};
  Encoder encoder{};
  proto::E2ECheckerConfig feedback{};  // TPDO1 stream
  proto::E2ECheckerConfig status{};    // TPDO2 stream

  static SupervisorConfig from(const JointConfig& c, const Encoder& e);
};

class FeedbackSupervisor {
 public:
  void configure(const SupervisorConfig& c) { cfg_ = c; }

  // New streams after a (re)start of the drive: the checkers start afresh (their counts are
  // kept), no valid feedback or status yet, the watchdog's run of bad cycles is 0.
  void reset_streams();
  // The drive's heartbeat consumer starts afresh (power-on, NMT reset).
  void reset_heartbeat() { drive_hb_ = proto::nmt::HeartbeatConsumerState{}; }
  // Start of a cycle: no frame of this cycle seen yet.
  void begin_cycle() {
    fresh_ = false;
    saw_feedback_frame_ = false;
    late_seen_ = false;
  }

  // A TPDO1 of the drive (only while the drive is started), in the cycle of SYNC counter
  // `sync_counter`: only the TPDO1 bound to that cycle is taken (protocol/e2e.hpp).
  void on_feedback(const proto::Frame& f, uint8_t sync_counter);
  // A TPDO2 of the drive (only while the drive is started).
  void on_status(const proto::Frame& f);
  // A heartbeat (or boot-up) of the drive at now_us.
  void on_drive_heartbeat(const proto::nmt::Heartbeat& hb, uint32_t now_us);

  // True on the cycle the drive's heartbeat timed out (watched only if configured).
  bool heartbeat_timed_out(uint32_t now_us);
  // One cycle of the watchdog (from the first expected feedback on): every cycle must bring one
  // valid frame; `feedback_missing_cycles` bad cycles in a row fault, missing or invalid by the
  // last bad outcome, on exactly that cycle; and more than `window_bad_max` bad cycles among
  // the last `window_cycles` fault as feedback_quality (detail: the bad cycles in the window)
  // in the first cycle with valid feedback that finds them there (its SS1 starts from it). A
  // late TPDO1 takes the most recent of the 7 cycles before out of the count again: in real
  // time a frame after its cycle's step is timing (counted as late), not lost feedback.
  Verdict watchdog();
  // The watchdog's run of bad cycles and its window start again (the first valid feedback
  // after NMT Start).
  void restart_watchdog() {
    consecutive_bad_ = 0;
    clear_window();
  }
  // The latest valid feedback against the joint's position and velocity limits.
  Verdict limits() const;
  // While the loop is closed the drive must stay in Operation enabled.
  Verdict drive_state() const;

  bool fresh() const { return fresh_; }    // valid feedback arrived in this cycle
  bool valid() const { return have_fb_; }  // feedback() holds a valid frame of this stream
  const proto::Feedback& feedback() const { return fb_; }

  // Outcomes over every stream since configuration (counts of replaced checkers included).
  proto::E2ECounters feedback_counters() const;
  proto::E2ECounters status_counters() const;
  uint32_t frames_rejected() const { return frames_rejected_; }
  uint32_t bad_feedback_cycles() const { return bad_feedback_cycles_; }
  uint32_t window_bad_peak() const { return window_peak_; }  // the most bad cycles in a window
  void clear_counters();

 private:
  SupervisorConfig cfg_{};
  proto::E2ECheckerState fb_st_{};
  proto::E2ECheckerState st_st_{};
  proto::E2ECounters fb_acc_{};  // counters of checker states replaced by resets
  proto::E2ECounters st_acc_{};
  proto::nmt::HeartbeatConsumerState drive_hb_{};

  proto::Feedback fb_{};
  bool have_fb_ = false;  // fb_ holds a valid frame (since the last reset)
  bool fresh_ = false;    // ... received in this cycle
  bool saw_feedback_frame_ = false;
  proto::DriveStatus status_{};
  bool have_status_ = false;
  uint32_t consecutive_bad_ = 0;
  proto::E2EStatus last_bad_ = proto::E2EStatus::kNoNewData;
  void clear_window();
  // The last window_cycles outcomes, one bit each (1: bad), a ring at window_pos_.
  std::array<uint64_t, kMaxFeedbackWindowCycles / 64> window_{};
  uint32_t window_pos_ = 0;
  uint32_t window_bad_ = 0;
  uint32_t window_peak_ = 0;
  bool late_seen_ = false;  // a late TPDO1 (kLate) came in this cycle
  uint32_t frames_rejected_ = 0;  // TPDO1/TPDO2 frames that failed a check (not no-data)
  uint32_t bad_feedback_cycles_ = 0;
};

}  // namespace dservo::joint
