# Fault row "NMT reset of all nodes": the default scenario, a broadcast NMT "reset node" (000#8100) from another node in cycle 800, mid-move.
name: fault-nmt-reset-all
model: ../../../host_sim/models/puma560.yaml
period_s: 0.001
duration_s: 2.0
mode: lockstep
initial_q_rad: [0.0, 0.7853981633974483, -1.5707963267948966, 0.0, 0.7853981633974483, 0.0]
controller:
  scheme: 3
  omega_n_rad_s: 20.0
  zeta: 0.8
  X_R_ratio: 4.0
  svf: {omega_nf_rad_s: 200.0, zeta_f: 1.0}
  velocity: measured
  feedforward: true
  model_feedforward: true
joints:
  - joint: 1
    trajectory: {type: quintic, q0_rad: 0.0, q1_rad: 1.2, t0_s: 0.2, duration_s: 1.2}
  - joint: 2
    trajectory: {type: quintic, q0_rad: 0.7853981633974483, q1_rad: 1.5853981633974483, t0_s: 0.2, duration_s: 1.2}
  - joint: 3
    trajectory: {type: quintic, q0_rad: -1.5707963267948966, q1_rad: -0.5707963267948966, t0_s: 0.2, duration_s: 1.2}
inject_frames:
  - {cycle: 800, id: 0x000, data: [0x81, 0x00]}
