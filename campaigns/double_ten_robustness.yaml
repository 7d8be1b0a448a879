# yaml-language-server: $schema=../schema/campaign.schema.json
# Double-ten as a yield over model mismatch: the realistic rig's loading motor and shaft
# drawn within +-10 % of the controller's nominal model (J, K_s, R, k_t, L), the
# AFSMC's nominal model unchanged. Each draw runs a 10 Nm sine at 20 and at 50 Hz; the
# campaign passes when at least 95 % of the draws meet both limits at 50 Hz.
campaign:
  name: double-ten-robustness
  description: Double-ten yield of the AFSMC at 10 Nm, 20 and 50 Hz, with the plant drawn
    within +-10 % of the controller's nominal model (40 draws).

seed: 20261215

rig:
  from: ../rigs/seed_rig.yaml     # the realistic rig: sensors, delay, drive ratings

actuator: locked
simulation:
  duration_s: 0.6

torque_reference: {type: sine, amplitude_Nm: 10, frequency_Hz: 50}

controllers:
  afsmc: {type: afsmc}

matrix:
  torque_reference.frequency_Hz: [20, 50]

monte_carlo:
  runs: 40
  dispersions:
    rig.loading_motor.inertia_kg_m2: {distribution: uniform, spread_pct: 10}
    rig.shaft.stiffness_Nm_per_rad: {distribution: uniform, spread_pct: 10}
    rig.loading_motor.resistance_ohm: {distribution: uniform, spread_pct: 10}
    rig.loading_motor.torque_constant_Nm_per_A: {distribution: uniform, spread_pct: 10}
    rig.loading_motor.inductance_q_H: {distribution: uniform, spread_pct: 10}

criteria:
  - {id: DT-A, requirement: ELS-BW-01, metric: double_ten_gain_error_pct, limit: 10, window: {start_s: 0.3}, min_yield_pct: 95}
  - {id: DT-P, requirement: ELS-BW-02, metric: double_ten_phase_lag_deg, limit: 10 deg, window: {start_s: 0.3}, min_yield_pct: 95}
