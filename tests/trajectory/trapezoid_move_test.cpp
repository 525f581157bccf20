// Trapezoidal moves from a moving state to rest: closed-form durations of each case, the
// limits held at every instant, continuity, the existing rest-to-rest Trapezoid reproduced,
// and the duration against an independent fine-step simulation of the greedy time-optimal
// rule (brake when the stopping distance reaches the remaining distance, else accelerate).
#include <gtest/gtest.h>

#include <cmath>

#include "dservo/trajectory/trajectory.hpp"
#include "dservo/trajectory/trapezoid_move.hpp"

namespace {

using namespace dservo::trajectory;
using S = Sample<double>;
using L = ProfileLimits<double>;

// Independent truth: Euler steps of 1 us under the greedy bang-bang rule; returns the time at
// which the state first comes to rest within tolerance of the target.
double greedy_time(double x, double v, double x1, const L& lim) {
  const double dt = 1e-6;
  double t = 0;
  for (int i = 0; i < 50'000'000; ++i) {
    const double e = x1 - x;
    if (std::fabs(e) < 2e-6 && std::fabs(v) < 2e-3) return t;
    const double dir = e > 0 ? 1.0 : -1.0;
    double a;
    const double stop = v * v / (2 * lim.d_max);
    if (v * dir < 0) {
      a = dir * lim.d_max;  // moving away: brake
    } else if (stop >= std::fabs(e)) {
      a = -dir * lim.d_max;  // brake to land on the target
    } else if (std::fabs(v) > lim.v_max) {
      a = -dir * lim.d_max;
    } else if (std::fabs(v) >= lim.v_max - lim.a_max * dt) {
      a = dir * (lim.v_max - std::fabs(v)) / dt;  // cruise
    } else {
      a = dir * lim.a_max;
    }
    v += a * dt;
    x += v * dt;
    t += dt;
  }
  return -1;
}

// Checks limits, continuity and the end state by sampling every 0.1 ms.
void expect_well_formed(const TrapezoidMove<double>& m, const S& from, double q1, const L& lim) {
  const double v_cap = std::fmax(lim.v_max, std::fabs(from.qd)) * (1 + 1e-12);
  const double t0 = m.end_s() - m.duration_s();
  S prev = m.at(t0);
  EXPECT_DOUBLE_EQ(prev.q, from.q);
  EXPECT_DOUBLE_EQ(prev.qd, from.qd);
  const double T = m.end_s();
  for (double t = t0 + 1e-4; t <= T + 1e-3; t += 1e-4) {
    const S s = m.at(t);
    EXPECT_LE(std::fabs(s.qd), v_cap) << t;
    if (s.qdd * s.qd > 1e-12) {
      EXPECT_LE(std::fabs(s.qdd), lim.a_max * (1 + 1e-12)) << t;
    }
    if (s.qdd * s.qd < -1e-12) {
      EXPECT_LE(std::fabs(s.qdd), lim.d_max * (1 + 1e-12)) << t;
    }
    // Continuity of position and velocity: the step is bounded by the limits over 0.1 ms.
    EXPECT_LE(std::fabs(s.q - prev.q), v_cap * 1e-4 * (1 + 1e-9) + 1e-12) << t;
    EXPECT_LE(std::fabs(s.qd - prev.qd), std::fmax(lim.a_max, lim.d_max) * 1e-4 * (1 + 1e-9)) << t;
    prev = s;
  }
  const S end = m.at(T);
  EXPECT_DOUBLE_EQ(end.q, q1);
  EXPECT_EQ(end.qd, 0.0);
  const S late = m.at(T - 1e-9);
  EXPECT_NEAR(late.q, q1, 1e-9);
  EXPECT_NEAR(late.qd, 0.0, 1e-7);
}

TEST(TrapezoidMove, RestToRestHasTheTextbookDurationAndMatchesTheTrapezoid) {
  const L lim{2.0, 4.0, 4.0};
  TrapezoidMove<double> m;
  ASSERT_EQ(TrapezoidMove<double>::make(S{0.5, 0, 0, 0}, 3.0, 0.2, lim, m), Status::kOk);
  // d = 2.5 > V^2/A = 1: trapezoid, T = d/V + V/A.
  EXPECT_NEAR(m.duration_s(), 2.5 / 2.0 + 2.0 / 4.0, 1e-12);
  Trapezoid<double> ref;
  ASSERT_EQ(Trapezoid<double>::make(0.5, 3.0, 0.2, m.duration_s(), 2.0, ref), Status::kOk);
  for (double t = 0.2; t <= 0.2 + m.duration_s(); t += 1e-3) {
    EXPECT_NEAR(m.at(t).q, ref.at(t).q, 1e-12) << t;
    EXPECT_NEAR(m.at(t).qd, ref.at(t).qd, 1e-12) << t;
  }
  expect_well_formed(m, S{0.5, 0, 0, 0}, 3.0, lim);
}

TEST(TrapezoidMove, TriangleWithAsymmetricLimits) {
  const L lim{10.0, 2.0, 5.0};
  TrapezoidMove<double> m;
  ASSERT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, -1.0, 0.0, lim, m), Status::kOk);
  const double up = std::sqrt(2 * 2.0 * 5.0 * 1.0 / 7.0);
  EXPECT_NEAR(m.duration_s(), up / 2.0 + up / 5.0, 1e-12);
  EXPECT_NEAR(m.peak_speed(), up, 1e-12);
  EXPECT_EQ(m.phases(), 2);
  expect_well_formed(m, S{0, 0, 0, 0}, -1.0, lim);
}

TEST(TrapezoidMove, EveryInitialVelocityCaseHasItsClosedFormDuration) {
  const L lim{1.5, 3.0, 2.0};
  auto rest_time = [&](double d) {  // rest-to-rest time over distance d
    const double up = std::sqrt(2 * lim.a_max * lim.d_max * d / (lim.a_max + lim.d_max));
    if (up <= lim.v_max) return up / lim.a_max + up / lim.d_max;
    const double V = lim.v_max;
    return V / lim.a_max + V / lim.d_max +
           (d - V * V / (2 * lim.a_max) - V * V / (2 * lim.d_max)) / V;
  };
  struct Case {
    double v0, q1, expected;
  };
  const double V = lim.v_max, A = lim.a_max, D = lim.d_max;
  const Case cases[] = {
      // toward the target, below v_max, long move: accelerate, cruise, brake
      {1.0, 3.0, (V - 1.0) / A + V / D + (3.0 - (V * V - 1.0) / (2 * A) - V * V / (2 * D)) / V},
      // above v_max: brake to v_max, cruise, brake
      {2.5, 4.0, (2.5 - V) / D + V / D + (4.0 - 2.5 * 2.5 / (2 * D)) / V},
      // cannot stop in time: brake past the target, then come back over the excess
      {2.0, 0.3, 2.0 / D + rest_time(2.0 * 2.0 / (2 * D) - 0.3)},
      // moving away: brake, then the whole way back
      {-1.2, 1.0, 1.2 / D + rest_time(1.0 + 1.2 * 1.2 / (2 * D))},
      // already at the target but moving
      {0.8, 0.0, 0.8 / D + rest_time(0.8 * 0.8 / (2 * D))},
  };
  for (const Case& c : cases) {
    TrapezoidMove<double> m;
    const S from{0.0, c.v0, 7.0, 0};  // the initial acceleration is not used
    ASSERT_EQ(TrapezoidMove<double>::make(from, c.q1, 0.0, lim, m), Status::kOk);
    EXPECT_NEAR(m.duration_s(), c.expected, 1e-12) << c.v0 << " -> " << c.q1;
    expect_well_formed(m, from, c.q1, lim);
    // Independent: the greedy rule simulated in 1 us steps arrives at the same time.
    EXPECT_NEAR(greedy_time(0.0, c.v0, c.q1, lim), m.duration_s(), 2e-3) << c.v0 << " " << c.q1;
    // Mirror image.
    TrapezoidMove<double> mm;
    ASSERT_EQ(TrapezoidMove<double>::make(S{0.0, -c.v0, 0, 0}, -c.q1, 0.0, lim, mm), Status::kOk);
    EXPECT_NEAR(mm.duration_s(), m.duration_s(), 1e-12);
    for (double t = 0; t < m.duration_s(); t += 0.01) EXPECT_NEAR(mm.at(t).q, -m.at(t).q, 1e-12);
  }
}

TEST(TrapezoidMove, NullMoveAndRefusals) {
  const L lim{1.0, 1.0, 1.0};
  TrapezoidMove<double> m;
  ASSERT_EQ(TrapezoidMove<double>::make(S{0.7, 0, 0, 0}, 0.7, 1.0, lim, m), Status::kOk);
  EXPECT_EQ(m.duration_s(), 0.0);
  EXPECT_EQ(m.at(5.0).q, 0.7);
  EXPECT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, 1.0, 0.0, L{0.0, 1.0, 1.0}, m),
            Status::kBadLimit);
  EXPECT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, 1.0, 0.0, L{1.0, -1.0, 1.0}, m),
            Status::kBadLimit);
  EXPECT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, 1.0, 0.0, L{1.0, 1.0, INFINITY}, m),
            Status::kBadLimit);
  EXPECT_EQ(TrapezoidMove<double>::make(S{0, std::nan(""), 0, 0}, 1.0, 0.0, lim, m),
            Status::kBadState);
  EXPECT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, std::nan(""), 0.0, lim, m),
            Status::kBadValue);
}

TEST(TrapezoidMove, ANewMoveDuringAMoveKeepsPositionAndVelocity) {
  const L lim{2.0, 4.0, 4.0};
  TrapezoidMove<double> a;
  ASSERT_EQ(TrapezoidMove<double>::make(S{0, 0, 0, 0}, 3.0, 0.0, lim, a), Status::kOk);
  const double ts = 0.6;
  const S s = a.at(ts);
  TrapezoidMove<double> b;
  ASSERT_EQ(TrapezoidMove<double>::make(s, -1.0, ts, lim, b), Status::kOk);
  EXPECT_DOUBLE_EQ(b.at(ts).q, s.q);
  EXPECT_DOUBLE_EQ(b.at(ts).qd, s.qd);
  EXPECT_NEAR(b.at(ts + 1e-9).qd, s.qd, 1e-8);
  EXPECT_DOUBLE_EQ(b.at(b.end_s()).q, -1.0);
}

}  // namespace
