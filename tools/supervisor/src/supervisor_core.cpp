#include "dservo/supervisor/supervisor_core.hpp"

#include "dservo/joint/states.hpp"

#include <cstdio>

namespace dservo::supervisor {

namespace sys = dp::system;
namespace c402 = dp::cia402;

dp::cia402::State JointView::state() const {
  c402::State s = c402::State::kNotReadyToSwitchOn;
  if (seen) c402::decode_statusword(status.statusword, s);
  return s;
}

SupervisorCore::SupervisorCore(std::vector<int> joints, uint16_t heartbeat_period_syncs)
    : hb_period_(heartbeat_period_syncs == 0 ? 100 : heartbeat_period_syncs) {
  for (int j : joints) {
    Node n;
    n.joint = j;
    n.id = dp::controller_node_id(static_cast<uint8_t>(j));
    // Both ends start the system-bus PDO streams at counter 0 (the joints enter Operational
    // by themselves; a supervisor started later resynchronises on their first frames).
    nodes_.push_back(n);
    JointView v;
    v.joint = j;
    views_.push_back(v);
  }
}

std::size_t SupervisorCore::index_of(int joint) const {
  std::size_t i = 0;
  while (i < nodes_.size() && nodes_[i].joint != joint) ++i;
  return i;
}

const JointView* SupervisorCore::view(int joint) const {
  for (const JointView& v : views_) {
    if (v.joint == joint) return &v;
  }
  return nullptr;
}

void SupervisorCore::receive(const dp::Frame& f) {
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    Node& n = nodes_[i];
    JointView& v = views_[i];
    if (f.id == sys::system_cob_id(sys::kCobStatus, n.id)) {
      sys::Status s;
      const dp::ReceiveResult r = sys::receive_status(n.id, sys::status_checker_config(n.id), n.status_rx, f, s);
      if (r.status == dp::CodecStatus::kOk) {
        v.status = s;
        v.seen = true;
        v.status_sync = syncs_;
      } else if (r.e2e != dp::E2EStatus::kInitial) {  // the first frame only synchronises
        ++rejected_;
      }
      return;
    }
    if (f.id == sys::system_cob_id(sys::kCobPosition, n.id)) {
      sys::PositionReport p;
      const dp::ReceiveResult r = sys::receive_position(n.id, sys::position_checker_config(n.id), n.position_rx, f, p);
      if (r.status == dp::CodecStatus::kOk) {
        v.have_position = true;
        v.position_rad = sys::position_from_raw(p.position_actual);
        v.accepted_setpoint = p.accepted_setpoint_id;
      } else if (r.e2e != dp::E2EStatus::kInitial) {
        ++rejected_;
      }
      return;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kSdoTx, n.id)) {
      dp::sdo::Message m;
      if (dp::sdo::decode_response(n.id, f, m) == dp::sdo::DecodeStatus::kOk) {
        ++v.sdo_answers;
        v.last_sdo = m;
      } else {
        ++rejected_;
      }
      return;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kHeartbeat, n.id)) {
      dp::nmt::Heartbeat h;
      if (dp::nmt::decode_heartbeat(f, h)) {
        ++v.heartbeats;
        v.nmt_state = h.state;
        v.heartbeat_cycle = cycle_;
        v.silent_periods = 0;
        v.lost = false;
      }
      return;
    }
    if (f.id == dp::cob_id(dp::FunctionCode::kEmcy, n.id)) {
      uint8_t node = 0;
      dp::emcy::Emergency e;
      if (dp::emcy::decode_emcy(f, node, e)) {
        ++v.emcy;
        v.last_emcy = e;
      }
      return;
    }
  }
}

bool SupervisorCore::sdo(int joint, const dp::sdo::Message& request) {
  const std::size_t i = index_of(joint);
  if (i >= nodes_.size()) return false;
  dp::Frame f;
  if (!dp::sdo::encode_request(nodes_[i].id, request, f)) return false;
  queue_.push_back(f);
  return true;
}

const JointView* SupervisorCore::first_lost() const {
  for (const JointView& v : views_) {
    if (v.lost) return &v;
  }
  return nullptr;
}

std::vector<dp::Frame> SupervisorCore::at_sync(uint8_t counter) {
  if (syncs_ > 0) cycle_ += sys::sync_forward(sync_, counter, dp::sync::kMaxOverflow);
  ++syncs_;
  sync_ = counter;
  for (JointView& v : views_) {
    if (v.heartbeats == 0) continue;
    v.silent_periods = cycle_ - v.heartbeat_cycle;
    if (joint_hb_timeout_ > 0 && v.silent_periods > joint_hb_timeout_) v.lost = true;
  }
  std::vector<dp::Frame> out;
  if (syncs_ % hb_period_ == 1 || hb_period_ == 1) {
    dp::Frame h;
    dp::nmt::encode_heartbeat(sys::kSupervisorNodeId, dp::nmt::NodeState::kOperational, h);
    out.push_back(h);
  } else if (!queue_.empty()) {
    out.push_back(queue_.front());
    queue_.pop_front();
  }
  if (stream_.active) send_knots(counter, out);
  return out;
}

// The knot frames due in this cycle: part A / B of knot i of the joint of rank r go out in
// cycle first_tag + i P - 2P + knot_frame_offset(r, part) (knot_send_counter's rule).
void SupervisorCore::send_knots(uint8_t counter, std::vector<dp::Frame>& out) {
  StreamPlan& p = stream_.plan;
  const uint64_t period = p.period;
  const auto joints = static_cast<uint8_t>(nodes_.size());
  for (std::size_t r = 0; r < nodes_.size(); ++r) {
    Node& n = nodes_[r];
    for (bool part_b : {false, true}) {
      const uint64_t back = 2 * period - sys::knot_frame_offset(static_cast<uint8_t>(r), part_b, joints, p.period);
      const uint64_t tag_cycle = cycle_ + back;
      if (tag_cycle < stream_.first_tag || (tag_cycle - stream_.first_tag) % period != 0) continue;
      const uint64_t i = (tag_cycle - stream_.first_tag) / period;
      if (i >= p.knots.size()) continue;
      if (stream_.fill && i >= stream_.filled) {  // the knot's first frame: its offsets now
        stream_.fill(p.knots[i]);
        stream_.filled = i + 1;
      }
      const Knot& k = p.knots[i][r];
      const uint8_t tag = sys::sync_add(counter, static_cast<uint32_t>(back), dp::sync::kMaxOverflow);
      dp::Frame f;
      dp::CodecStatus st;
      if (!part_b) {
        if (sys::torque_offset_to_raw(k.torque_Nm, p.torque_lsb_uNm).status != dp::ScaleStatus::kOk) ++torque_saturated_;
        st = sys::encode_knot_position(n.id,
                                       {static_cast<uint8_t>(tag & 0xF), sys::position_to_raw(k.q_rad).raw,
                                        sys::torque_offset_to_raw(k.torque_Nm, p.torque_lsb_uNm).raw},
                                       n.ka_tx, f);
      } else {
        st = sys::encode_knot_velocity(n.id,
                                       {static_cast<uint8_t>(tag >> 4), sys::velocity_to_raw(k.qd_rad_s).raw,
                                        sys::acceleration_to_raw(k.qdd_rad_s2).raw},
                                       n.kb_tx, f);
      }
      if (st == dp::CodecStatus::kOk) {
        out.push_back(f);
        ++knots_sent_;
      }
    }
  }
  const uint64_t last_tag = stream_.first_tag + period * (p.knots.size() - 1);
  if (cycle_ + period >= last_tag) stream_.active = false;  // every frame of the last knot is out
}

uint64_t SupervisorCore::stream_cycles() const {
  const std::size_t n = stream_.plan.knots.size();
  return n < 2 ? 0 : static_cast<uint64_t>(stream_.plan.period) * (n - 2);
}

bool SupervisorCore::stream(const StreamPlan& plan, uint8_t lead_syncs, KnotFill fill) {
  if (syncs_ == 0 || stream_.active || plan.knots.empty() || plan.period == 0 ||
      dp::sync::kMaxOverflow % plan.period != 0 || !sys::torque_lsb_valid(plan.torque_lsb_uNm)) {
    return false;
  }
  const auto at_rest = [](const Knot& k) { return k.qd_rad_s == 0 && k.qdd_rad_s2 == 0; };
  for (std::size_t i = 0; i < plan.knots.size(); ++i) {
    const std::vector<Knot>& row = plan.knots[i];
    if (row.size() != nodes_.size()) return false;
    for (const Knot& k : row) {
      if (sys::position_to_raw(k.q_rad).status != dp::ScaleStatus::kOk ||
          sys::velocity_to_raw(k.qd_rad_s).status != dp::ScaleStatus::kOk ||
          sys::acceleration_to_raw(k.qdd_rad_s2).status != dp::ScaleStatus::kOk ||
          (!fill && sys::torque_offset_to_raw(k.torque_Nm, plan.torque_lsb_uNm).status != dp::ScaleStatus::kOk)) {
        return false;
      }
      if ((i == 0 || i + 1 == plan.knots.size()) && !at_rest(k)) return false;
    }
  }
  if (queue_.size() + 2 * nodes_.size() + lead_syncs + 2 >= 110) return false;
  for (Node& n : nodes_) queue_command(n, c402::cw::kCmdEnableOperation, 8);
  // Knot 0's opening copy is sent from 2P before its tag: after every queued frame (and a
  // heartbeat every hb_period_ SYNCs) and the lead.
  const std::size_t frames = queue_.size();
  const uint64_t ahead = frames + frames / hb_period_ + 1 + lead_syncs;
  stream_.plan = plan;
  stream_.plan.knots.insert(stream_.plan.knots.begin(), plan.knots.front());
  stream_.first_tag = cycle_ + ahead + 2u * plan.period;
  stream_.fill = std::move(fill);
  stream_.filled = 0;
  stream_.active = true;
  stream_start_ = sys::sync_add(sync_, static_cast<uint32_t>(stream_.first_tag + plan.period - cycle_),
                                dp::sync::kMaxOverflow);
  return true;
}

void SupervisorCore::halt(bool on, uint8_t lead_syncs) {
  const auto cw = static_cast<uint16_t>(c402::cw::kCmdEnableOperation | (on ? c402::cw::kHalt : 0u));
  // The release carries one start counter for every joint, past all the frames queued with it
  // (as a move's start): a PP move goes on in one cycle on every joint.
  uint8_t start = 0;
  if (!on && syncs_ > 0) {
    const std::size_t frames = queue_.size() + nodes_.size();
    const std::size_t ahead = frames + frames / hb_period_ + 1 + lead_syncs;
    start = sys::sync_add(sync_, static_cast<uint32_t>(ahead), dp::sync::kMaxOverflow);
    move_start_ = start;
  }
  for (std::size_t i = 0; i < nodes_.size(); ++i) queue_command(nodes_[i], cw, mode_of(i), start);
}

void SupervisorCore::push(const dp::Frame& f, bool& primed, dp::E2ESender& tx) {
  queue_.push_back(f);
  if (primed) return;
  primed = true;
  tx.counter = static_cast<uint8_t>((tx.counter + 1) % dp::kAliveCounterModulo);  // the copy's
  // The same content again with the next alive counter (byte 1 bits 0..3) and its CRC.
  dp::Frame again = f;
  const uint8_t counter = static_cast<uint8_t>(((f.data[1] & 0x0Fu) + 1u) % dp::kAliveCounterModulo);
  again.data[1] = static_cast<uint8_t>((f.data[1] & 0xF0u) | counter);
  again.data[0] = dp::e2e_crc(static_cast<uint16_t>(0xD000u | f.id), again);
  queue_.push_back(again);
}

void SupervisorCore::queue_command(Node& n, uint16_t cw, int8_t mode, uint8_t start) {
  dp::Frame f;
  if (sys::encode_command(n.id, {cw, mode, start, setpoint_id_}, n.cmd_tx, f) == dp::CodecStatus::kOk) {
    n.controlword = cw;
    n.mode = mode;
    push(f, n.cmd_primed, n.cmd_tx);
  }
}

void SupervisorCore::enable(int8_t mode) {
  for (uint16_t cw : {c402::cw::kCmdShutdown, c402::cw::kCmdSwitchOn, c402::cw::kCmdEnableOperation}) {
    for (Node& n : nodes_) queue_command(n, cw, mode);
  }
}

bool SupervisorCore::move(const std::vector<MoveTarget>& targets, uint16_t duration_ms, uint8_t lead_syncs) {
  if (syncs_ == 0 || duration_ms == 0) return false;
  for (const MoveTarget& t : targets) {
    if (index_of(t.joint) == nodes_.size() || sys::position_to_raw(t.q_rad).status != dp::ScaleStatus::kOk) {
      return false;
    }
  }
  if (queue_.size() + 4 * targets.size() + lead_syncs + 2 >= 110) return false;
  setpoint_id_ = static_cast<uint8_t>((setpoint_id_ + 1) & 0xF);
  // Before the starts: an RPDO1 clearing bit 4 and the RPDO2 of each joint.
  for (const MoveTarget& t : targets) {
    Node& n = nodes_[index_of(t.joint)];
    queue_command(n, c402::cw::kCmdEnableOperation, 1);
    dp::Frame p;
    if (sys::encode_setpoint(n.id, {setpoint_id_, sys::position_to_raw(t.q_rad).raw, duration_ms}, n.sp_tx, p) ==
        dp::CodecStatus::kOk) {
      push(p, n.sp_primed, n.sp_tx);
    }
  }
  // The start: after every queued frame and the RPDO1s with bit 4 are out (a heartbeat may
  // take a cycle every hb_period_ SYNCs), plus the lead; start_rule takes up to O/2 - 1 ahead.
  const std::size_t frames = queue_.size() + targets.size();
  const std::size_t ahead = frames + frames / hb_period_ + 1 + lead_syncs;
  move_start_ = sys::sync_add(sync_, static_cast<uint32_t>(ahead), dp::sync::kMaxOverflow);
  for (const MoveTarget& t : targets) {
    queue_command(nodes_[index_of(t.joint)], c402::cw::kCmdEnableOperation | c402::cw::kNewSetpoint, 1,
                  move_start_);
  }
  return true;
}

int8_t SupervisorCore::mode_of(std::size_t i) const {
  const JointView& v = views_[i];
  const int8_t m = v.seen ? v.status.mode_display : nodes_[i].mode;
  return m == 1 || m == 8 ? m : nodes_[i].mode;
}

void SupervisorCore::quick_stop() {
  for (std::size_t i = 0; i < nodes_.size(); ++i) queue_command(nodes_[i], c402::cw::kCmdQuickStop, mode_of(i));
}

bool SupervisorCore::faulted(std::size_t i) const {
  const c402::State s = views_[i].state();
  return !views_[i].seen || s == c402::State::kFault || s == c402::State::kFaultReactionActive;
}

std::size_t SupervisorCore::fault_reset() {
  std::size_t n = 0;
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (faulted(i)) queue_command(nodes_[i], c402::cw::kCmdDisableVoltage, mode_of(i));
  }
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (faulted(i)) {
      queue_command(nodes_[i], c402::cw::kCmdFaultReset, mode_of(i));
      ++n;
    }
  }
  return n;
}

bool SupervisorCore::all_in(c402::State s) const {
  for (const JointView& v : views_) {
    if (v.state() != s) return false;
  }
  return !views_.empty();
}

bool SupervisorCore::all_reached_after(uint64_t sync) const {
  for (const JointView& v : views_) {
    if (v.status_sync <= sync || !v.bit(c402::sw::kTargetReached) || v.bit(c402::sw::kSetpointRefused)) {
      return false;
    }
  }
  return !views_.empty();
}

const char* state_name(c402::State s) {
  switch (s) {
    case c402::State::kNotReadyToSwitchOn:
      return "Not ready to switch on";
    case c402::State::kSwitchOnDisabled:
      return "Switch on disabled";
    case c402::State::kReadyToSwitchOn:
      return "Ready to switch on";
    case c402::State::kSwitchedOn:
      return "Switched on";
    case c402::State::kOperationEnabled:
      return "Operation enabled";
    case c402::State::kQuickStopActive:
      return "Quick stop active";
    case c402::State::kFaultReactionActive:
      return "Fault reaction active";
    case c402::State::kFault:
      return "Fault";
  }
  return "?";
}

const char* nmt_state_name(dp::nmt::NodeState s) {
  switch (s) {
    case dp::nmt::NodeState::kInitialising:
      return "Initialising";
    case dp::nmt::NodeState::kStopped:
      return "Stopped";
    case dp::nmt::NodeState::kOperational:
      return "Operational";
    case dp::nmt::NodeState::kPreOperational:
      return "Pre-operational";
  }
  return "?";
}

std::string emcy_cause(const dp::emcy::Emergency& e) {
  if (e.error_code == dp::emcy::code::kNoError) return "";
  const uint8_t kind = dp::emcy::controller_fault_kind(e);
  const char* name = kind > 0 && kind < joint::kFaultKinds ? joint::to_string(static_cast<joint::FaultKind>(kind))
                                                           : "unknown fault kind";
  const unsigned detail = dp::emcy::controller_fault_detail(e);
  char buf[96];
  if (detail != 0) {
    std::snprintf(buf, sizeof buf, ", EMCY 0x%04X %s (detail 0x%04X)", e.error_code, name, detail);
  } else {
    std::snprintf(buf, sizeof buf, ", EMCY 0x%04X %s", e.error_code, name);
  }
  return buf;
}

static std::string lost_suffix(const JointView& v) {
  if (!v.lost) return "";
  char buf[80];
  std::snprintf(buf, sizeof buf, ", lost: no heartbeat for %llu SYNC periods",
                static_cast<unsigned long long>(v.silent_periods));
  return buf;
}

std::string describe(const JointView& v) {
  if (!v.seen) return "joint " + std::to_string(v.joint) + ": no status received" + lost_suffix(v);
  const char* mode = v.status.mode_display == 1 ? "PP" : v.status.mode_display == 8 ? "CSP" : "no mode";
  std::string flags;
  const auto flag = [&](uint16_t m, const char* name) {
    if (v.bit(m)) flags += std::string(", ") + name;
  };
  flag(c402::sw::kTargetReached, "target reached");
  flag(c402::sw::kFollowingError, "following error");
  flag(c402::sw::kSetpointRefused, "set-point refused");
  flag(c402::sw::kLinkStop, "link stop");
  flag(c402::sw::kInternalLimitActive, "internal limit");
  char buf[320];
  std::snprintf(buf, sizeof buf, "joint %d: %s, %s%s, q = %.6f rad, e = %.6f rad, statusword 0x%04X", v.joint,
                state_name(v.state()), mode, flags.c_str(), v.position_rad, v.following_error_rad(),
                v.status.statusword);
  return buf + emcy_cause(v.last_emcy) + lost_suffix(v);
}

}  // namespace dservo::supervisor
