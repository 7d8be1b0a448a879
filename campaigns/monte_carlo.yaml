# yaml-language-server: $schema=../schema/campaign.schema.json
# Robustness of the AFSMC torque loop: the rig's stiffness, inertia and friction dispersed
# around the seed values while the controller keeps its nominal model. 120 runs.
campaign:
  name: monte-carlo-robustness
  description: AFSMC torque tracking on the case study with K_s, J and friction dispersed
    (normal 7 %, normal 7 %, uniform 10 %), 120 Monte Carlo runs.
  unit_under_test: {name: Fin EMA (simulated), part_number: FEMA-150}

seed: 7

rig:
  from: ../rigs/seed_rig.yaml     # shared rig definition

simulation:
  storage_rate_Hz: 200            # keep 200 Hz signals on disk (2 MB a run at 1 kHz); criteria use 10 kHz
logging:
  rate_Hz: 100                    # Rerun at 100 Hz, peaks kept (min/max): 1.1 MB a run, 8.9 at 1 kHz

actuator: coupled
profiles:
  manoeuvre: {type: manoeuvre}
loads:
  spring_10: {type: proportional, gradient_Nm_per_deg: 10}
controllers:
  afsmc: {type: afsmc}

criteria:
  - {id: TT-1, requirement: ELS-TRQ-01, metric: torque_rms_pct, limit: 1.0, window: {start_s: 0.5},
     min_yield_pct: 95, yield_confidence: 0.95}
    # passes if the yield is >= 95 % with 95 % confidence (Clopper-Pearson lower bound):
    # 120 runs all passing bound it at 97.5 %; an observed 99 % of 120 runs would not
    # prove 99 % (one failure bounds it at 96.1 %)
  - {id: TT-2, requirement: ELS-TRQ-02, metric: torque_max_pct, limit: 3.0, window: {start_s: 0.5}}
  - {id: PT-2, requirement: EMA-POS-02, metric: position_max_deg, limit: 0.5 deg, window: {start_s: 0.5}}

monte_carlo:
  runs: 120
  dispersions:
    rig.shaft.stiffness_Nm_per_rad: {distribution: normal, sigma_pct: 7}
    rig.loading_motor.inertia_kg_m2: {distribution: normal, sigma_pct: 7}
    rig.friction.coulomb_Nm: {distribution: uniform, spread_pct: 10}
    rig.friction.static_Nm: {distribution: uniform, low: 3.0, high: 3.3}   # stays above coulomb
