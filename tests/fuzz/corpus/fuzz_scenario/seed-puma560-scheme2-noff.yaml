# PUMA 560, the first three joints on quintic moves near their speed limits (peak joint
# speeds 1.9, 1.3 and 1.6 rad/s, about 2/3 of the amplifier's voltage at the motors), the
# wrist held by its brakes, from q = [0, pi/4, -pi/2, 0, pi/4, 0] (inside every joint limit).
# Scheme 2, omega_n = 20 rad/s, zeta = 0.8; no feedforward.
name: puma560-scheme2-noff
model: ../models/puma560.yaml
period_s: 0.001
duration_s: 2.0
mode: lockstep
initial_q_rad: [0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0]
controller:
  scheme: 2
  omega_n_rad_s: 20.0
  zeta: 0.8
  svf: {omega_nf_rad_s: 200.0, zeta_f: 1.0}
  velocity: measured
  feedforward: false
joints:
  - joint: 1
    trajectory: {type: quintic, q0_rad: 0.0, q1_rad: 1.2, t0_s: 0.2, duration_s: 1.2}
  - joint: 2
    trajectory: {type: quintic, q0_rad: 0.7853981633974483, q1_rad: 1.5853981633974483, t0_s: 0.2, duration_s: 1.2}
  - joint: 3
    trajectory: {type: quintic, q0_rad: -1.5707963267948966, q1_rad: -0.5707963267948966, t0_s: 0.2, duration_s: 1.2}

