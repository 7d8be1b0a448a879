# The seed's rig (section 3.1.2 of the seed chapter) with a realistic torque sensor.
# Campaigns share it with `rig: {from: ../rigs/seed_rig.yaml}` and change what they
# need under `rig.set`. Every key is a parameter of qualify.rig.Rig (SI units, named).
loading_motor:
  resistance_ohm: 7.5
  inductance_d_H: 0.001
  inductance_q_H: 0.001
  torque_constant_Nm_per_A: 5.7325
  back_emf_constant_V_s_per_rad: 5.7325
  inertia_kg_m2: 0.04
  viscous_damping_Nm_s_per_rad: 0.244
  amplifier_gain_V_per_V: 10.0
  voltage_limit_V: 300.0
  current_limit_A: 30.0
shaft:
  stiffness_Nm_per_rad: 950.0
sensors:
  torque_noise_std_Nm: 0.02        # a 200 Nm sensor with 0.01 % of full-scale noise
friction:
  enabled: true
  coulomb_Nm: 2.7
  static_Nm: 3.0
  stribeck_velocity_rad_s: 0.001
  sigma0_Nm_per_rad: 260.0
  sigma1_Nm_s_per_rad: 2.5
  sigma2_Nm_s_per_rad: 0.022
