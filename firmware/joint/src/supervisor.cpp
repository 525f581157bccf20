#include "dservo/joint/supervisor.hpp"

#include "dservo/protocol/arith.hpp"
#include "dservo/protocol/cia402.hpp"

namespace dservo::joint {

namespace cia402 = proto::cia402;
using proto::E2EStatus;
using proto::sat_add;

namespace {

void accumulate(proto::E2ECounters& into, const proto::E2ECounters& c) {
  into.ok = sat_add(into.ok, c.ok);
  into.ok_some_lost = sat_add(into.ok_some_lost, c.ok_some_lost);
  into.lost_frames = sat_add(into.lost_frames, c.lost_frames);
  into.initial = sat_add(into.initial, c.initial);
  into.repeated = sat_add(into.repeated, c.repeated);
  into.wrong_sequence = sat_add(into.wrong_sequence, c.wrong_sequence);
  into.wrong_crc = sat_add(into.wrong_crc, c.wrong_crc);
  into.wrong_length = sat_add(into.wrong_length, c.wrong_length);
  into.no_new_data = sat_add(into.no_new_data, c.no_new_data);
  into.late = sat_add(into.late, c.late);
}

}  // namespace

SupervisorConfig SupervisorConfig::from(const JointConfig& c, const Encoder& e) {
  SupervisorConfig s;
  s.drive_node_id = c.drive_node_id;
  s.feedback_missing_cycles = c.feedback_missing_cycles;
  s.window_cycles = c.supervision.feedback_window_cycles;
  s.window_bad_max = c.supervision.feedback_window_bad_max;
  s.drive_heartbeat_timeout_ms = c.drive_heartbeat_timeout_ms;
  s.limits = c.limits;
  s.encoder = e;
  s.feedback = proto::feedback_checker_config(c.drive_node_id, c.feedback_max_delta);
  s.status = proto::drive_status_checker_config(c.drive_node_id);
  return s;
}

void FeedbackSupervisor::reset_streams() {
  accumulate(fb_acc_, fb_st_.counters);
  accumulate(st_acc_, st_st_.counters);
  fb_st_ = proto::E2ECheckerState{};
  st_st_ = proto::E2ECheckerState{};
  have_fb_ = false;
  have_status_ = false;
  consecutive_bad_ = 0;
  clear_window();
}

void FeedbackSupervisor::clear_window() {
  window_.fill(0);
  window_pos_ = 0;
  window_bad_ = 0;
}

void FeedbackSupervisor::clear_counters() {
  frames_rejected_ = 0;
  bad_feedback_cycles_ = 0;
}

void FeedbackSupervisor::on_feedback(const proto::Frame& f, uint8_t sync_counter) {
  saw_feedback_frame_ = true;
  proto::Feedback fb;
  const proto::ReceiveResult r =
      proto::receive_feedback_bound(cfg_.drive_node_id, cfg_.feedback, fb_st_, f, sync_counter, fb);
  if (r.status == proto::CodecStatus::kOk) {
    fb_ = fb;
    have_fb_ = true;
    fresh_ = true;
  } else {
    // kInitial is the checker synchronising on a good frame, not a bad one.
    if (r.e2e != E2EStatus::kInitial) frames_rejected_ = sat_add(frames_rejected_, 1);
    if (r.e2e == E2EStatus::kLate) late_seen_ = true;
    last_bad_ = r.e2e;
  }
}

void FeedbackSupervisor::on_status(const proto::Frame& f) {
  proto::DriveStatus st;
  const proto::ReceiveResult r =
      proto::receive_drive_status(cfg_.drive_node_id, cfg_.status, st_st_, f, st);
  if (r.status == proto::CodecStatus::kOk) {
    status_ = st;
    have_status_ = true;
  } else if (r.e2e != E2EStatus::kInitial) {
    frames_rejected_ = sat_add(frames_rejected_, 1);
  }
}

void FeedbackSupervisor::on_drive_heartbeat(const proto::nmt::Heartbeat& hb, uint32_t now_us) {
  const proto::nmt::HeartbeatConsumerConfig hc{cfg_.drive_node_id,
                                               cfg_.drive_heartbeat_timeout_ms * 1000u};
  proto::nmt::heartbeat_consumer_receive(hc, drive_hb_, hb, now_us);
}

bool FeedbackSupervisor::heartbeat_timed_out(uint32_t now_us) {
  if (cfg_.drive_heartbeat_timeout_ms == 0) return false;  // armed by the first heartbeat
  const proto::nmt::HeartbeatConsumerConfig hc{cfg_.drive_node_id,
                                               cfg_.drive_heartbeat_timeout_ms * 1000u};
  return proto::nmt::heartbeat_consumer_poll(hc, drive_hb_, now_us).timeout_edge;
}

Verdict FeedbackSupervisor::watchdog() {
  if (!saw_feedback_frame_) {
    proto::e2e_check_no_data(fb_st_);
    last_bad_ = E2EStatus::kNoNewData;
  }
  // The window: this cycle's outcome replaces the one of window_cycles cycles ago.
  const uint32_t n = cfg_.window_cycles >= 2 && cfg_.window_cycles <= kMaxFeedbackWindowCycles
                         ? cfg_.window_cycles
                         : kMaxFeedbackWindowCycles;
  // A late frame (the feedback of one of the 7 cycles before, kLate) did come, after its
  // cycle's step: that is timing (counted as late), not lost feedback, so the most recent bad
  // cycle among those 7 leaves the window's count.
  if (late_seen_) {
    uint32_t p = window_pos_;
    for (int back = 0; back < 7; ++back) {
      p = p == 0 ? n - 1 : p - 1;
      const uint64_t b = uint64_t{1} << (p % 64u);
      if ((window_[p / 64u] & b) != 0) {
        window_[p / 64u] &= ~b;
        --window_bad_;
        break;
      }
    }
  }
  const uint32_t word = window_pos_ / 64u;
  const uint64_t bit = uint64_t{1} << (window_pos_ % 64u);
  const bool was_bad = (window_[word] & bit) != 0;
  const bool bad = !fresh_;
  if (bad) {
    window_[word] |= bit;
  } else {
    window_[word] &= ~bit;
  }
  if (bad && !was_bad) ++window_bad_;
  if (!bad && was_bad) --window_bad_;
  window_pos_ = window_pos_ + 1u >= n ? 0u : window_pos_ + 1u;
  if (window_bad_ > window_peak_) window_peak_ = window_bad_;
  if (fresh_) {
    consecutive_bad_ = 0;
    // Judged in a cycle with valid feedback, so that its controlled stop starts from a
    // measured state of this cycle.
    if (window_bad_ > cfg_.window_bad_max) {
      return Verdict{FaultKind::kFeedbackQuality, static_cast<uint16_t>(window_bad_)};
    }
    return {};
  }
  consecutive_bad_ = sat_add(consecutive_bad_, 1);
  bad_feedback_cycles_ = sat_add(bad_feedback_cycles_, 1);
  if (consecutive_bad_ < cfg_.feedback_missing_cycles) return {};
  return Verdict{last_bad_ == E2EStatus::kNoNewData ? FaultKind::kFeedbackMissing
                                                    : FaultKind::kFeedbackInvalid,
                 static_cast<uint16_t>(last_bad_)};
}

Verdict FeedbackSupervisor::limits() const {
  const double q = cfg_.encoder.joint_rad(fb_.position_counts);
  const double qdot = cfg_.encoder.joint_rad_s(fb_.velocity_raw);
  const Limits& l = cfg_.limits;
  if (!(q >= l.q_min_rad && q <= l.q_max_rad)) return Verdict{FaultKind::kPositionLimit, 0};
  if (!(qdot <= l.qdot_max_rad_s && qdot >= -l.qdot_max_rad_s)) {
    return Verdict{FaultKind::kVelocityLimit, 0};
  }
  return {};
}

Verdict FeedbackSupervisor::drive_state() const {
  const cia402::State ds = fb_.state;
  if (ds == cia402::State::kOperationEnabled) return {};
  const bool drive_fault = ds == cia402::State::kFault || ds == cia402::State::kFaultReactionActive;
  return Verdict{drive_fault ? FaultKind::kDriveFault : FaultKind::kDriveLeftEnabled,
                 have_status_ ? status_.error_code : uint16_t{0}};
}

proto::E2ECounters FeedbackSupervisor::feedback_counters() const {
  proto::E2ECounters c = fb_acc_;
  accumulate(c, fb_st_.counters);
  return c;
}

proto::E2ECounters FeedbackSupervisor::status_counters() const {
  proto::E2ECounters c = st_acc_;
  accumulate(c, st_st_.counters);
  return c;
}

}  // namespace dservo::joint
