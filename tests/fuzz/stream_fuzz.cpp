// Stateful: the CSP set-point stream of the system bus as a joint receives it
// (firmware/protocol stream.hpp: stream_receive, stream_at_sync, stream_reset), fed by a script
// from the fuzzer's bytes: SYNCs that advance the counter by 1..3 (a lost SYNC or two), knots
// a supervisor sends correctly (both halves, in either order, for a tag the fuzzer picks),
// halves alone, one-byte corruptions, replays of earlier frames, arbitrary frames, resets. The
// configuration (P = 0x60C2, O = 0x1019, W = 0x2109) comes from the input too.
//
// Twin B receives, before every frame twin A receives, a copy with one byte changed (a CRC-8
// always sees one changed byte): such a frame is counted and never acted on, so both twins
// hold the same knots and report the same view at every SYNC.
//
// Invariants at every SYNC (stream.hpp's contract):
//  - at most kStreamRing knots ahead; every buffered tag in 1..O, 1..W*P cycles ahead of the
//    SYNC, strictly increasing in distance; the next knot is the nearest one;
//  - the gap counter is 0 while a next knot exists, while no knot is in force and while the
//    knot in force is at rest, else floor(age / P) + 1;
//  - a complete knot has exactly the fields of the two halves the supervisor sent, unless a
//    replayed frame arrived within the last knot period (a replay of a part sent 15·n frames
//    earlier carries a valid CRC and the expected 4-bit counter: E2E cannot tell it apart);
//  - counters never decrease.
#include <algorithm>
#include <cstdint>
#include <vector>

#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/stream.hpp"
#include "fuzz_support.hpp"

namespace {

namespace dp = dservo::protocol;
namespace sys = dservo::protocol::system;
using dservo::fuzz::Bytes;

constexpr uint8_t kNode = 0x42;

struct Sender {
  dp::E2ESender a{}, b{};
  // Both halves or neither: a refused field (a symmetric extreme) leaves both counters as they
  // were, as a supervisor that checks the knot before it sends does.
  bool frames(const sys::Knot& k, dp::Frame& fa, dp::Frame& fb) {
    dp::E2ESender na = a, nb = b;
    const bool ok =
        sys::encode_knot_position(kNode, {static_cast<uint8_t>(k.tag & 0xF), k.position, k.torque_offset}, na,
                                  fa) == dp::CodecStatus::kOk &&
        sys::encode_knot_velocity(kNode, {static_cast<uint8_t>(k.tag >> 4), k.velocity, k.acceleration}, nb, fb) ==
            dp::CodecStatus::kOk;
    if (ok) {
      a = na;
      b = nb;
    }
    return ok;
  }
};

struct Receiver {
  sys::StreamConfig cfg;
  sys::StreamState st{};
  explicit Receiver(const sys::StreamConfig& c) : cfg(c) {
    sys::e2e_expect_counter_zero(st.a);
    sys::e2e_expect_counter_zero(st.b);
  }
};

bool same_knot(const sys::Knot& x, const sys::Knot& y) {
  return x.tag == y.tag && x.position == y.position && x.velocity == y.velocity &&
         x.acceleration == y.acceleration && x.torque_offset == y.torque_offset;
}

bool same_view(const sys::StreamView& x, const sys::StreamView& y) {
  return x.has_current == y.has_current && (!x.has_current || same_knot(x.current, y.current)) &&
         x.current_age == y.current_age && x.has_next == y.has_next && (!x.has_next || same_knot(x.next, y.next)) &&
         x.next_in == y.next_in && x.gap == y.gap;
}

bool counters_grew(const sys::StreamCounters& n, const sys::StreamCounters& o) {
  return n.knots >= o.knots && n.incomplete >= o.incomplete && n.rejected_frames >= o.rejected_frames &&
         n.late_or_early >= o.late_or_early && n.bad_tag >= o.bad_tag && n.duplicate >= o.duplicate &&
         n.overflowed >= o.overflowed;
}

void check_view(const Receiver& r, const sys::StreamView& v, uint8_t now) {
  const sys::StreamConfig& c = r.cfg;
  const uint32_t w = std::min<uint32_t>(255u, static_cast<uint32_t>(c.window_knots) * c.period_cycles);
  FUZZ_CHECK(r.st.count <= sys::kStreamRing, "%u knots buffered", r.st.count);
  uint8_t last_d = 0;
  for (uint8_t i = 0; i < r.st.count; ++i) {
    const sys::Knot& k = r.st.ring[i];
    FUZZ_CHECK(k.tag >= 1 && k.tag <= c.overflow, "buffered tag %u outside 1..%u", k.tag, c.overflow);
    const uint8_t d = sys::sync_forward(now, k.tag, c.overflow);
    FUZZ_CHECK(d >= 1 && d <= w, "buffered tag %u is %u cycles from SYNC %u (window %u)", k.tag, d, now, w);
    FUZZ_CHECK(d > last_d, "ring out of order at %u", i);
    last_d = d;
  }
  FUZZ_CHECK(v.has_next == (r.st.count > 0), "next knot without a buffered one");
  if (v.has_next) {
    FUZZ_CHECK(same_knot(v.next, r.st.ring[0]), "next is not the nearest knot");
    FUZZ_CHECK(v.next_in == sys::sync_forward(now, v.next.tag, c.overflow), "next_in");
  }
  if (v.has_current) FUZZ_CHECK(v.current.tag >= 1 && v.current.tag <= c.overflow, "current tag %u", v.current.tag);
  if (v.has_next || !v.has_current || v.current.at_rest()) {
    FUZZ_CHECK(v.gap == 0, "gap %u with next %d, current %d", v.gap, v.has_next, v.has_current);
  } else {
    const uint32_t g = static_cast<uint32_t>(v.current_age) / c.period_cycles + 1u;
    FUZZ_CHECK(v.gap == std::min<uint32_t>(g, 255u), "gap %u, expected %u", v.gap, g);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  sys::StreamConfig cfg;
  cfg.node_id = kNode;
  // A configuration the joint's object dictionary accepts: W = 0x2109 (constant), P divides O,
  // and the window W·P is shorter than the counter period O.
  cfg.window_knots = dservo::protocol::controller_od::kStreamWindowKnots;
  cfg.period_cycles = static_cast<uint8_t>(1 + in.u8() % 8);
  cfg.overflow = static_cast<uint8_t>(15 * (1 + in.u8() % 16));  // 15..240
  while (cfg.overflow % cfg.period_cycles != 0 || cfg.window_knots * cfg.period_cycles >= cfg.overflow) {
    --cfg.period_cycles;
  }
  (void)in.u8();  // a spare byte (the seeds keep their layout)
  Receiver a(cfg), b(cfg);
  Sender tx;
  uint8_t now = static_cast<uint8_t>(1 + in.u8() % cfg.overflow);
  std::vector<dp::Frame> history;
  sys::StreamCounters last{};
  uint32_t syncs = 0, replay_sync = 0;
  bool replayed = false;
  // Twin A's view of the last complete knot, and what the supervisor sent for it.
  // `genuine`: a frame as the supervisor encoded it, or a replay of one; twin B gets a one-byte
  // corruption of it first, which must fail the CRC (a corruption of an arbitrary frame may by
  // chance produce a valid one: those go to both twins unchanged).
  auto receive = [&](const dp::Frame& f, const sys::Knot* sent, bool genuine) {
    dp::Frame c = f;
    const uint8_t salt = static_cast<uint8_t>(history.size() * 29u + 3u);
    if (genuine && c.len > 0) {
      c.data[salt % c.len] ^= static_cast<uint8_t>(1u + salt % 255u);
      const sys::KnotReceive rc = sys::stream_receive(b.cfg, b.st, c, now);
      const bool knot_frame = c.id == sys::system_cob_id(sys::kCobKnotPosition, kNode) ||
                              c.id == sys::system_cob_id(sys::kCobKnotVelocity, kNode);
      if (knot_frame) FUZZ_CHECK(rc.event == sys::KnotEvent::kRejected, "a corrupted knot frame was taken");
    }
    const sys::KnotReceive ra = sys::stream_receive(a.cfg, a.st, f, now);
    const sys::KnotReceive rb = sys::stream_receive(b.cfg, b.st, f, now);
    FUZZ_CHECK(ra.event == rb.event, "a corrupted frame changed how the next one is taken");
    const bool replay_recent = replayed && syncs - replay_sync <= cfg.period_cycles;
    if (ra.event == sys::KnotEvent::kComplete && sent != nullptr && !replay_recent) {
      // The knot just buffered is the one sent (when both halves came from the supervisor).
      bool found = false;
      for (uint8_t i = 0; i < a.st.count; ++i) found = found || same_knot(a.st.ring[i], *sent);
      if (!found) {
        for (uint8_t i = 0; i < a.st.count; ++i)
          std::fprintf(stderr, "ring %u: tag %u q %d v %d a %d t %d\n", i, a.st.ring[i].tag, a.st.ring[i].position,
                       a.st.ring[i].velocity, a.st.ring[i].acceleration, a.st.ring[i].torque_offset);
        std::fprintf(stderr, "sent: tag %u q %d v %d a %d t %d now %u\n", sent->tag, sent->position, sent->velocity,
                     sent->acceleration, sent->torque_offset, now);
      }
      FUZZ_CHECK(found, "the complete knot differs from the one sent (tag %u)", sent->tag);
    }
    if (genuine && history.size() < 32) history.push_back(f);
  };
  for (int step = 0; step < 400 && !in.empty(); ++step) {
    const uint8_t op = in.u8();
    switch (op % 8) {
      case 0:
      case 1: {  // SYNC, possibly after lost ones
        const uint8_t n = static_cast<uint8_t>(1u + (op >> 3) % 3u);
        now = sys::sync_add(now, n, cfg.overflow);
        syncs += n;
        const sys::StreamView va = sys::stream_at_sync(a.cfg, a.st, now);
        const sys::StreamView vb = sys::stream_at_sync(b.cfg, b.st, now);
        check_view(a, va, now);
        FUZZ_CHECK(same_view(va, vb), "twin B's view differs at SYNC %u", now);
        FUZZ_CHECK(counters_grew(a.st.counters, last), "a stream counter decreased");
        last = a.st.counters;
        break;
      }
      case 2:
      case 3: {  // a knot sent correctly, both halves (order from the op), tag 0..O+1 ahead
        sys::Knot k;
        k.tag = sys::sync_add(now, in.u8() % (cfg.overflow + 1u), cfg.overflow);
        k.position = static_cast<int32_t>(in.u32());
        k.velocity = (op & 0x10) ? 0 : static_cast<int32_t>(in.u32());
        k.acceleration = (op & 0x10) ? int16_t{0} : static_cast<int16_t>(in.u16());
        k.torque_offset = static_cast<int16_t>(in.u16());
        dp::Frame fa, fb;
        if (!tx.frames(k, fa, fb)) break;  // a field the encoder refuses (a symmetric extreme)
        if (op & 0x20) {
          receive(fb, nullptr, true);
          receive(fa, &k, true);
        } else {
          receive(fa, nullptr, true);
          receive(fb, &k, true);
        }
        break;
      }
      case 4: {  // one half alone (its partner lost)
        sys::Knot k;
        k.tag = sys::sync_add(now, 1u + in.u8() % 8u, cfg.overflow);
        dp::Frame fa, fb;
        if (!tx.frames(k, fa, fb)) break;
        receive((op & 0x10) ? fb : fa, nullptr, true);
        break;
      }
      case 5:  // a replay
        if (!history.empty()) {
          replayed = true;
          replay_sync = syncs;
          receive(history[in.u8() % history.size()], nullptr, true);
        }
        break;
      case 6: {  // an arbitrary frame, often with a knot id
        dp::Frame f = in.frame();
        if (f.len > 8) f.len = 8;
        if (op & 0x10) f.id = sys::system_cob_id((op & 0x20) ? sys::kCobKnotVelocity : sys::kCobKnotPosition, kNode);
        receive(f, nullptr, false);
        break;
      }
      default:  // a stop for a gap, leaving CSP, NMT Start
        sys::stream_reset(a.st);
        sys::stream_reset(b.st);
        FUZZ_CHECK(a.st.count == 0 && !a.st.has_current, "reset left knots");
        break;
    }
  }
  return 0;
}
