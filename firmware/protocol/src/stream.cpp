#include "dservo/protocol/stream.hpp"

namespace dservo::protocol::system {
namespace {

uint8_t alive(const Frame& f) {
  return static_cast<uint8_t>(f.data[1] & kAliveCounterMask);
}

void bump(uint32_t& c) {
  if (c != UINT32_MAX) ++c;
}

uint8_t sat_add8(uint8_t a, uint8_t b) {
  const uint32_t s = static_cast<uint32_t>(a) + b;
  return static_cast<uint8_t>(s > 255u ? 255u : s);
}

uint8_t window_cycles(const StreamConfig& cfg) {
  const uint32_t w = static_cast<uint32_t>(cfg.window_knots) * cfg.period_cycles;
  return static_cast<uint8_t>(w > 255u ? 255u : w);
}

// Pairs the two halves (same alive counter) and applies the binding rules.
KnotEvent pair(const StreamConfig& cfg, StreamState& st, uint8_t now) {
  if (!st.have_a || !st.have_b) return KnotEvent::kHalf;
  if (st.counter_a != st.counter_b) return KnotEvent::kHalf;  // caller dropped the stale one
  st.have_a = false;
  st.have_b = false;
  Knot k;
  k.tag = static_cast<uint8_t>(st.half_a.tag_low | (st.half_b.tag_high << 4));
  k.position = st.half_a.position;
  k.torque_offset = st.half_a.torque_offset;
  k.velocity = st.half_b.velocity;
  k.acceleration = st.half_b.acceleration;
  if (k.tag < 1u || k.tag > cfg.overflow) {
    bump(st.counters.bad_tag);
    return KnotEvent::kRejected;
  }
  const uint8_t d = sync_forward(now, k.tag, cfg.overflow);
  if (d < 1u || d > window_cycles(cfg)) {
    bump(st.counters.late_or_early);
    return KnotEvent::kRejected;
  }
  if (st.has_current && st.current.tag == k.tag) {
    bump(st.counters.duplicate);
    return KnotEvent::kRejected;
  }
  uint8_t at = st.count;
  for (uint8_t i = 0; i < st.count; ++i) {
    const uint8_t di = sync_forward(now, st.ring[i].tag, cfg.overflow);
    if (di == d) {
      bump(st.counters.duplicate);
      return KnotEvent::kRejected;
    }
    if (di > d && at == st.count) at = i;
  }
  if (st.count >= kStreamRing) {
    bump(st.counters.overflowed);
    return KnotEvent::kRejected;
  }
  for (uint8_t i = st.count; i > at; --i) st.ring[i] = st.ring[i - 1];
  st.ring[at] = k;
  ++st.count;
  bump(st.counters.knots);
  return KnotEvent::kComplete;
}

}  // namespace

KnotReceive stream_receive(const StreamConfig& cfg, StreamState& st, const Frame& f, uint8_t now) {
  const bool is_a = f.id == system_cob_id(kCobKnotPosition, cfg.node_id);
  const bool is_b = f.id == system_cob_id(kCobKnotVelocity, cfg.node_id);
  if (!is_a && !is_b) return {KnotEvent::kIgnored, {CodecStatus::kWrongId, E2EStatus::kNoNewData}};
  ReceiveResult r;
  if (is_a) {
    KnotPosition v;
    r = receive_knot_position(cfg.node_id, knot_position_checker_config(cfg.node_id), st.a, f, v);
    if (r.status != CodecStatus::kOk) {
      bump(st.counters.rejected_frames);
      return {KnotEvent::kRejected, r};
    }
    if (st.have_a) bump(st.counters.incomplete);  // the previous A never found its B
    st.half_a = v;
    st.counter_a = alive(f);
    st.have_a = true;
    st.age_a = 0;
    if (st.have_b && st.counter_b != st.counter_a) {
      bump(st.counters.incomplete);
      st.have_b = false;
    }
  } else {
    KnotVelocity v;
    r = receive_knot_velocity(cfg.node_id, knot_velocity_checker_config(cfg.node_id), st.b, f, v);
    if (r.status != CodecStatus::kOk) {
      bump(st.counters.rejected_frames);
      return {KnotEvent::kRejected, r};
    }
    if (st.have_b) bump(st.counters.incomplete);
    st.half_b = v;
    st.counter_b = alive(f);
    st.have_b = true;
    st.age_b = 0;
    if (st.have_a && st.counter_a != st.counter_b) {
      bump(st.counters.incomplete);
      st.have_a = false;
    }
  }
  return {pair(cfg, st, now), r};
}

StreamView stream_at_sync(const StreamConfig& cfg, StreamState& st, uint8_t now) {
  const uint8_t delta = st.have_last_sync ? sync_forward(st.last_sync, now, cfg.overflow) : 0u;
  st.have_last_sync = true;
  st.last_sync = now;
  if (st.has_current) st.current_age = sat_add8(st.current_age, delta);
  // A half waiting longer than one knot period lost its partner (stream.hpp).
  if (st.have_a) {
    st.age_a = sat_add8(st.age_a, delta);
    if (st.age_a >= cfg.period_cycles) {
      st.have_a = false;
      bump(st.counters.incomplete);
    }
  }
  if (st.have_b) {
    st.age_b = sat_add8(st.age_b, delta);
    if (st.age_b >= cfg.period_cycles) {
      st.have_b = false;
      bump(st.counters.incomplete);
    }
  }
  // Knots whose tag has come (d == 0) or passed (d beyond the window: wrapped behind now) are in
  // force; the newest of them becomes the current knot, older ones are done.
  const uint8_t w = window_cycles(cfg);
  uint8_t popped = 0;
  while (popped < st.count) {
    const uint8_t d = sync_forward(now, st.ring[popped].tag, cfg.overflow);
    if (d != 0u && d <= w) break;
    st.current = st.ring[popped];
    st.has_current = true;
    st.current_age = d == 0u ? 0u : static_cast<uint8_t>(cfg.overflow - d);
    ++popped;
  }
  for (uint8_t i = popped; i < st.count; ++i) st.ring[i - popped] = st.ring[i];
  st.count = static_cast<uint8_t>(st.count - popped);

  StreamView v;
  v.has_current = st.has_current;
  v.current = st.current;
  v.current_age = st.current_age;
  if (st.count > 0) {
    v.has_next = true;
    v.next = st.ring[0];
    v.next_in = sync_forward(now, st.ring[0].tag, cfg.overflow);
  }
  if (!v.has_next && v.has_current && !v.current.at_rest() && cfg.period_cycles > 0) {
    const uint32_t g = static_cast<uint32_t>(v.current_age) / cfg.period_cycles + 1u;
    v.gap = static_cast<uint8_t>(g > 255u ? 255u : g);
  }
  return v;
}

void stream_reset(StreamState& st) {
  st.have_a = false;
  st.have_b = false;
  st.count = 0;
  st.has_current = false;
  st.current_age = 0;
}

}  // namespace dservo::protocol::system
