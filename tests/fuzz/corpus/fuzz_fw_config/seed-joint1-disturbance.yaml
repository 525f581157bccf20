# Joint 1 with the disturbance feedforward table (one row per cycle, motor-side N m).
joint: 1
motor: {R_a_ohm: 10, k_t_Nm_A: 2, k_v_V_s_rad: 2, I_m_kg_m2: 0.01, k_r: 100, b_avg_kg_m2: 50}
scheme: 3
design: {omega_n_rad_s: 10, zeta: 0.8, X_R: 2000}
filter: {omega_nf_rad_s: 300, zeta_f: 0.7}
disturbance_feedforward: {table: disturbance-zero.csv}
limits: {q_min_rad: -1, q_max_rad: 1, qdot_max_rad_s: 5, v_max_V: 500}
voltage_lsb_uV: 20000
trajectory: {type: trapezoid, q0_rad: 0, q1_rad: 0.5, start_s: 0.1, duration_s: 1.0, cruise_rad_s: 0.7}
