# Fault row "an SDO write during operation": the default scenario; in cycle 800, mid-move, another node writes 0x2012 (the voltage resolution, 1000 -> 100 uV per LSB: the commands 10x) to joint 2's drive.
name: fault-sdo-write-in-motion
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
  - {cycle: 800, id: 0x602, data: [0x23, 0x12, 0x20, 0x00, 0x64, 0x00, 0x00, 0x00]}
