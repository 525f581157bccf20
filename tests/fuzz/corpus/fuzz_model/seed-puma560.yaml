# PUMA 560, six revolute joints, standard DH. SI units, angles in rad. Format: host_sim/README.md.
#
# [K] = Peter Corke's Robotics Toolbox, models/DH/Puma560.py (MATLAB mdl_puma560.m), which
#       cites Corke & Armstrong-Helouvry, "A search for consensus among model parameters
#       reported for the PUMA 560 robot" (ICRA 1994): DH, masses, centres of mass, inertias
#       about the centre of mass in the link frame (products zero), rotor inertia Jm, gear
#       ratio G, motor viscous friction B, motor Coulomb friction Tc, joint limits qlim.
# [C] = chosen here; the toolbox gives no armature data, no amplifier, no encoder, no motor
#       masses or placement. The armature values are plausible for the brushed DC servo motors
#       of a PUMA-class arm (k_t = k_v in SI units, as for an ideal DC motor); they are NOT
#       measured PUMA data: do not quote them as such.
#
# Gear ratios: [K] G is signed; here gear_ratio = G with the same sign, q_m = G q (a negative
# ratio means the motor turns against the joint). The toolbox's Coulomb levels Tc+ / Tc- are
# indexed by the sign of the joint velocity; coulomb_pos_Nm / coulomb_neg_Nm here are indexed
# by the sign of the MOTOR velocity, so for the joints with G < 0 (1 and 3) the two are
# swapped to give the same friction at the joint.
# Motor placement [C]: each motor on the preceding link, on its joint's axis (the default).
# The real wrist motors sit in the forearm and drive through coupled transmissions; that
# coupling is not modelled. Motor masses [C] 0 (the toolbox lumps them into the links).
# Brakes [C]: the toolbox gives none; one per joint (an assumption). Sizing rule: the brake holds
# twice the motor's peak torque, so that it holds a joint the motor no longer can (a payload
# beyond the rating); at the link H = max(2x the worst static gravity torque of the rated
# 2.5 kg payload over the joint range, 2 k_t I_max |k_r|), rounded up to a multiple of 5 N m
# (tests/sim/brake_test.cpp computes it from this file). Engage 20 ms, release 30 ms (the
# order of a spring-applied servo-motor brake's data-sheet times; not PUMA data).
name: puma560
gravity_m_s2: [0.0, 0.0, -9.81]   # [K]
joints:
  - name: waist
    dh: {a_m: 0.0, alpha_rad: 1.5707963267948966, d_m: 0.67183}   # [K]
    limits_rad: [-2.792526803190927, 2.792526803190927]   # [K] +-160 deg
    link:   # [K]
      mass_kg: 0.0
      com_m: [0, 0, 0]
      inertia_kg_m2: {xx: 0, yy: 0.35, zz: 0}
    drive:
      gear_ratio: -62.6111        # [K] G
      rotor_inertia_kg_m2: 0.0002   # [K] Jm
      viscous_Nm_s_rad: 0.00148      # [K] B, at the motor
      coulomb_pos_Nm: 0.435        # [K] Tc, at the motor (swapped, G < 0)
      coulomb_neg_Nm: 0.395
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 1.6      # [C]
      k_t_Nm_A: 0.23      # [C]
      k_v_V_s_rad: 0.23   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 6.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 175.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 86.4 N m (no gravity on the waist)
  - name: shoulder
    dh: {a_m: 0.4318, alpha_rad: 0.0, d_m: 0.0}   # [K]
    limits_rad: [-1.9198621771937625, 1.9198621771937625]   # [K] +-110 deg
    link:   # [K]
      mass_kg: 17.4
      com_m: [-0.3638, 0.006, 0.2275]
      inertia_kg_m2: {xx: 0.13, yy: 0.524, zz: 0.539}
    drive:
      gear_ratio: 107.815        # [K] G
      rotor_inertia_kg_m2: 0.0002   # [K] Jm
      viscous_Nm_s_rad: 0.000817      # [K] B, at the motor
      coulomb_pos_Nm: 0.126        # [K] Tc, at the motor
      coulomb_neg_Nm: 0.071
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 1.6      # [C]
      k_t_Nm_A: 0.23      # [C]
      k_v_V_s_rad: 0.23   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 6.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 300.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 148.8 N m (2x gravity with the rated payload: 138.1)
  - name: elbow
    dh: {a_m: 0.0203, alpha_rad: -1.5707963267948966, d_m: 0.15005}   # [K]
    limits_rad: [-2.356194490192345, 2.356194490192345]   # [K] +-135 deg
    link:   # [K]
      mass_kg: 4.8
      com_m: [-0.0203, -0.0141, 0.07]
      inertia_kg_m2: {xx: 0.066, yy: 0.086, zz: 0.0125}
    drive:
      gear_ratio: -53.7063        # [K] G
      rotor_inertia_kg_m2: 0.0002   # [K] Jm
      viscous_Nm_s_rad: 0.00138      # [K] B, at the motor
      coulomb_pos_Nm: 0.105        # [K] Tc, at the motor (swapped, G < 0)
      coulomb_neg_Nm: 0.132
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 1.6      # [C]
      k_t_Nm_A: 0.23      # [C]
      k_v_V_s_rad: 0.23   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 6.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 150.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 74.1 N m (2x gravity: 43.7)
  - name: wrist_roll
    dh: {a_m: 0.0, alpha_rad: 1.5707963267948966, d_m: 0.4318}   # [K]
    limits_rad: [-4.642575810304916, 4.642575810304916]   # [K] +-266 deg
    link:   # [K]
      mass_kg: 0.82
      com_m: [0, 0.019, 0]
      inertia_kg_m2: {xx: 0.0018, yy: 0.0013, zz: 0.0018}
    drive:
      gear_ratio: 76.0364        # [K] G
      rotor_inertia_kg_m2: 3.3e-05   # [K] Jm
      viscous_Nm_s_rad: 7.12e-05      # [K] B, at the motor
      coulomb_pos_Nm: 0.0112        # [K] Tc, at the motor
      coulomb_neg_Nm: 0.0169
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 4.0      # [C]
      k_t_Nm_A: 0.075      # [C]
      k_v_V_s_rad: 0.075   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 2.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 25.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 11.4 N m (2x gravity: 4.9)
  - name: wrist_bend
    dh: {a_m: 0.0, alpha_rad: -1.5707963267948966, d_m: 0.0}   # [K]
    limits_rad: [-1.7453292519943295, 1.7453292519943295]   # [K] +-100 deg
    link:   # [K]
      mass_kg: 0.34
      com_m: [0, 0, 0]
      inertia_kg_m2: {xx: 0.0003, yy: 0.0004, zz: 0.0003}
    drive:
      gear_ratio: 71.923        # [K] G
      rotor_inertia_kg_m2: 3.3e-05   # [K] Jm
      viscous_Nm_s_rad: 8.26e-05      # [K] B, at the motor
      coulomb_pos_Nm: 0.00926        # [K] Tc, at the motor
      coulomb_neg_Nm: 0.0145
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 4.0      # [C]
      k_t_Nm_A: 0.075      # [C]
      k_v_V_s_rad: 0.075   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 2.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 25.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 10.8 N m (2x gravity: 5.0)
  - name: wrist_swivel
    dh: {a_m: 0.0, alpha_rad: 0.0, d_m: 0.0}   # [K]
    limits_rad: [-4.642575810304916, 4.642575810304916]   # [K] +-266 deg
    link:   # [K]
      mass_kg: 0.09
      com_m: [0, 0, 0.032]
      inertia_kg_m2: {xx: 0.00015, yy: 0.00015, zz: 4e-05}
    drive:
      gear_ratio: 76.686        # [K] G
      rotor_inertia_kg_m2: 3.3e-05   # [K] Jm
      viscous_Nm_s_rad: 3.67e-05      # [K] B, at the motor
      coulomb_pos_Nm: 0.00396        # [K] Tc, at the motor
      coulomb_neg_Nm: 0.0105
      coulomb_smoothing_rad_s: 1.0   # [C] smoothing of the Coulomb step
      R_a_ohm: 4.0      # [C]
      k_t_Nm_A: 0.075      # [C]
      k_v_V_s_rad: 0.075   # [C] = k_t (SI)
      G_v: 4.0           # [C] +-10 V command to +-40 V
      V_max_V: 40.0      # [C]
      I_max_A: 2.0      # [C]
      encoder_cpr: 1000  # [C] 250-line quadrature encoder on the motor
      velocity_source: encoder   # [C] velocity differentiated from the encoder
      motor_mass_kg: 0.0         # [C]
    brake: {holding_torque_Nm: 25.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the rule: 2x the motor peak 11.5 N m (no static gravity torque)
