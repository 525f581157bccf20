# Joint 1 of the textbook arm: motor data of section 3, scheme 2 designed for omega_n = 10 rad/s,
# zeta = 0.8; a quintic move of 0.5 rad in 1 s. Runs against tests/integration/standin_drive
# (k_m = G_v/k_v = 0.5, T_m = R_a I_T/(k_v k_t) = 0.0375 s).
joint: 1
period_s: 0.001
motor:
  R_a_ohm: 10
  k_t_Nm_A: 2
  k_v_V_s_rad: 2
  I_m_kg_m2: 0.01
  k_r: 100
  b_avg_kg_m2: 50
  G_v: 1
  encoder_cpr: 4096
scheme: 2
design:
  omega_n_rad_s: 10
  zeta: 0.8
feedforward: true
limits:
  q_min_rad: -1.0
  q_max_rad: 1.0
  qdot_max_rad_s: 5
  v_max_V: 500
voltage_lsb_uV: 20000
timeouts:
  feedback_missing_cycles: 5
trajectory:
  type: quintic
  q0_rad: 0
  q1_rad: 0.5
  start_s: 0.1
  duration_s: 1.0
lockstep:
  feedback_wait_ms: 100
