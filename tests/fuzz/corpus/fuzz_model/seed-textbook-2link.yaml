# Two-link planar arm of Siciliano, Sciavicco, Villani, Oriolo, "Robotics: Modelling,
# Planning and Control" (Springer 2009), chapter 8 (companion file param.m).
# SI units, angles in rad. Format: host_sim/README.md.
#
# [T] = value from the textbook; [C] = chosen here because the textbook does not give it
# (the reason is on the line).
# Brakes [C]: the textbook has none; holding torque by the rule of puma560.yaml: twice the
# motor's peak torque k_t I_max k_r and twice the worst static gravity torque with the 10 kg
# tip payload over the joint range, rounded up to 5 N m (tests/sim/brake_test.cpp). I_max
# here is a limit chosen never to bind, so the motor peak rules: 20 kN m. Engage 20 ms,
# release 30 ms: assumptions.
name: textbook-2link
# [T] joint axes horizontal, gravity in the plane of motion. [C] the plane is x-y of the base
# frame, y upwards, so q1 = 0 points the first link horizontally.
gravity_m_s2: [0.0, -9.81, 0.0]
joints:
  - name: shoulder
    # [T] a1 = 1 m; planar arm: alpha = 0, d = 0 (standard DH).
    dh: {a_m: 1.0, alpha_rad: 0.0, d_m: 0.0}
    # [C] the textbook sets no joint limits; +-pi keeps the arm free.
    limits_rad: [-3.141592653589793, 3.141592653589793]
    link:
      mass_kg: 50.0                 # [T] m_l1
      com_m: [-0.5, 0.0, 0.0]       # [T] l1 = 0.5 m from joint 1 (frame 1 sits at the elbow)
      # [T] zz = I_l1 = 10 kg m^2. [C] xx, yy: not used by planar motion; chosen so that the
      # tensor is physical (triangle inequality).
      inertia_kg_m2: {xx: 1.0, yy: 10.0, zz: 10.0}
    drive:
      gear_ratio: 100.0             # [T] k_r1
      rotor_inertia_kg_m2: 0.01     # [T] I_m1
      viscous_Nm_s_rad: 0.01        # [T] F_m1
      coulomb_pos_Nm: 0.0           # [T] the textbook model has no Coulomb friction
      coulomb_neg_Nm: 0.0
      R_a_ohm: 10.0                 # [T]
      k_t_Nm_A: 2.0                 # [T]
      k_v_V_s_rad: 2.0              # [T]
      G_v: 1.0                      # [T]
      # [C] no saturation in the textbook: limits high enough that its trajectories (motor
      # speeds up to ~240 rad/s, back-EMF ~480 V) never saturate.
      V_max_V: 1000.0
      I_max_A: 50.0
      encoder_cpr: 4096             # [C] no encoder in the textbook
      velocity_source: tachometer   # [T] the scheme-2 example feeds back the motor velocity
      motor_mass_kg: 5.0            # [T] m_m1 (on the base: no dynamic effect)
      carrier_link: 0               # [T] motor 1 sits on the base, at joint 1
    brake: {holding_torque_Nm: 20000.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the sizing rule: 2x the motor peak k_t I_max k_r = 10000 N m (2x gravity with the 10 kg tip payload: 2452.5)
  - name: elbow
    dh: {a_m: 1.0, alpha_rad: 0.0, d_m: 0.0}        # [T] a2 = 1 m
    limits_rad: [-3.141592653589793, 3.141592653589793]  # [C] as joint 1
    link:
      mass_kg: 50.0                 # [T] m_l2
      com_m: [-0.5, 0.0, 0.0]       # [T] l2 = 0.5 m
      inertia_kg_m2: {xx: 1.0, yy: 10.0, zz: 10.0}  # [T] zz = I_l2; [C] xx, yy as link 1
    drive:
      gear_ratio: 100.0             # [T] k_r2
      rotor_inertia_kg_m2: 0.01     # [T] I_m2
      viscous_Nm_s_rad: 0.01        # [T] F_m2
      coulomb_pos_Nm: 0.0
      coulomb_neg_Nm: 0.0
      R_a_ohm: 10.0                 # [T]
      k_t_Nm_A: 2.0                 # [T]
      k_v_V_s_rad: 2.0              # [T]
      G_v: 1.0                      # [T]
      V_max_V: 1000.0               # [C] as joint 1
      I_max_A: 50.0                 # [C]
      encoder_cpr: 4096             # [C]
      velocity_source: tachometer   # [T]
      motor_mass_kg: 5.0            # [T] m_m2, at the elbow
      carrier_link: 1               # [T] motor 2 is carried by link 1, at the elbow
      motor_position_m: [0.0, 0.0, 0.0]  # elbow = origin of frame 1
      motor_axis: [0.0, 0.0, 1.0]        # parallel to joint 2's axis
    brake: {holding_torque_Nm: 20000.0, engage_delay_s: 0.020, release_delay_s: 0.030}   # [C] the sizing rule: 2x the motor peak 10000 N m (2x gravity with the 10 kg tip payload: 686.7)
