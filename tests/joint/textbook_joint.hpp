// The joint the joint tests run: joint 1 of the textbook two-link arm (R_a 10, k_t 2, k_v 2,
// I_m 0.01, k_r 100, b_avg 50), scheme 2 designed for omega_n 10 rad/s, zeta 0.8, with the
// feedforward (28), on a quintic move 0 -> 0.5 rad from 0.05 s, 1 s long.
#pragma once

#include <gtest/gtest.h>

#include "dservo/joint/joint.hpp"

namespace dservo::testing {

inline joint::JointConfig textbook_config() {
  joint::JointConfig c;
  control::MotorData m{10.0, 2.0, 2.0, 0.01, 100.0, 50.0, 1.0};
  control::DesignSpec spec;
  spec.scheme = control::Scheme::kPositionVelocity;
  spec.omega_n_rad_s = 10;
  spec.zeta = 0.8;
  const auto d = control::design_gains(m, spec);
  EXPECT_TRUE(d.ok());
  c.design = d.design;
  c.servo.period_s = 0.001;
  c.servo.v_max_V = 500;
  c.servo.feedforward = true;
  c.k_r = 100;
  c.encoder_cpr = 4096;
  c.voltage_lsb_uV = 20000;
  c.trajectory = {joint::TrajectoryKind::kQuintic, 0.0, 0.5, 0.05, 1.0, 0.0};
  c.limits = {-1.0, 1.0, 5.0};
  c.feedback_missing_cycles = 5;
  return c;
}

}  // namespace dservo::testing
