# The realistic rig: the seed's loading motor, shaft and friction (section 3.1.2 of the
# seed chapter), a drive and a measurement chain of the class an electric load simulator
# is built from. Every shipped campaign uses it (`rig: {from: ../rigs/seed_rig.yaml}`) and
# changes what it needs under `rig.set`. Every key is a parameter of qualify.rig.Rig (SI
# units, named); the values are those of Rig() (a test keeps the two equal), and
# docs/model.md ("The measurement chain") gives the reasoning. The actuator under test
# is Rig()'s default (docs/model.md, "The actuator under test").
loading_motor:
  resistance_ohm: 7.5                  # seed
  inductance_d_H: 0.001                # seed L
  inductance_q_H: 0.001                # seed L
  torque_constant_Nm_per_A: 5.7325     # seed
  back_emf_constant_V_s_per_rad: 5.7325  # seed
  pole_pairs: 4                        # assumed; only the d-q cross-coupling uses it
  inertia_kg_m2: 0.04                  # seed
  viscous_damping_Nm_s_per_rad: 0.244  # seed
  amplifier_gain_V_per_V: 10.0         # seed k_u
  voltage_limit_V: 300.0               # q-axis limit of a drive on a 325 V DC bus (230 VAC)
  current_limit_A: 30.0                # drive peak current: 172 Nm, 2.5 x continuous (drives: 2-3 x)
  continuous_current_A: 12.0           # drive continuous rating: 69 Nm, 1.1 kW copper loss at 7.5 ohm
  thermal_time_constant_s: 12.0        # I^2 t: from cold the 30 A peak lasts 2.1 s, then folds back to 12 A
  amplifier_bandwidth_Hz: 5000.0       # PWM stage at 16 kHz: about half a switching period (31 us) of lag
  d_axis_bandwidth_Hz: 1000.0          # analog PI holding i_d = 0 (current loops: 1-3 kHz)
shaft:
  stiffness_Nm_per_rad: 950.0          # seed K_s, torque flange and shaft together
sensors:
  torque:                              # torque flange, 200 Nm range
    bandwidth_Hz: 2000.0               # 2nd-order anti-alias filter at fs/5; dominates the flange's 1-6 kHz
    damping_ratio: 0.7071              # Butterworth
    noise_std_Nm: 0.02                 # 0.01 % of full scale (datasheets: 0.01-0.03 %)
    resolution_Nm: 0.006103515625      # 16-bit converter over +-200 Nm
    gain_error_pct: 0.05               # accuracy class 0.05
    offset_Nm: 0.02                    # zero error left after taring, 0.01 % of full scale
  motor_encoder:
    counts_per_rev: 1048576.0          # 20-bit absolute optical encoder (class: 17-23 bit)
  actuator_encoder:
    counts_per_rev: 1048576.0          # 20-bit encoder on the rig's output shaft
  speed_estimation:
    method: observer                   # tracking observer, as a resolver-to-digital converter's loop
    bandwidth_Hz: 1000.0               # both poles at 1 kHz (RDC loops: 1-2 kHz)
  acceleration_filter_time_constant_s: 0.0005  # 318 Hz low-pass on the differenced speed estimate
  current:
    noise_std_A: 0.01                  # phase-current converter noise
    resolution_A: 0.0244140625         # 12-bit converter over +-50 A
timing:
  computation_delay_samples: 1         # the command computed at t_k is written at the next interrupt
friction:
  enabled: true
  coulomb_Nm: 2.7                      # seed F_c
  static_Nm: 3.0                       # seed F_s
  stribeck_velocity_rad_s: 0.001       # seed v_s ("alpha")
  sigma0_Nm_per_rad: 260.0             # seed
  sigma1_Nm_s_per_rad: 2.5             # seed
  sigma2_Nm_s_per_rad: 0.022           # seed (printed as a second sigma0)
