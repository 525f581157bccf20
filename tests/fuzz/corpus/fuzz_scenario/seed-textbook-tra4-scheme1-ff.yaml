# The textbook two-link planar arm with its 10 kg tip payload (Siciliano, Sciavicco, Villani,
# Oriolo 2009, ch. 8) on trajectory tra_4: trapezoidal velocity from q = [0, pi/4] to
# [pi/2, pi/2] rad in 1 s at cruise 3pi/4 and pi/3 rad/s, then hold for 1.5 s; the move starts at
# t = 0.1 s, after the drives are enabled.
# Scheme 1 (position, PI K_P(1+sT_P)/s), T_P = 0.5 s (about 10 T_m), zeta = 0.7 of the dominant pair, feedforward (27).
name: textbook-tra4-scheme1-ff
model: ../models/textbook-2link-payload.yaml
period_s: 0.001
duration_s: 2.6
mode: lockstep
initial_q_rad: [0.0, 0.7853981633974483]
controller:
  scheme: 1
  T_P_s: 0.5
  zeta: 0.7
  feedforward: true
joints:
  - joint: 1
    trajectory: {type: trapezoid, q0_rad: 0.0, q1_rad: 1.5707963267948966, t0_s: 0.1, duration_s: 1.0, cruise_rad_s: 2.356194490192345}
  - joint: 2
    trajectory: {type: trapezoid, q0_rad: 0.7853981633974483, q1_rad: 1.5707963267948966, t0_s: 0.1, duration_s: 1.0, cruise_rad_s: 1.0471975511965976}
