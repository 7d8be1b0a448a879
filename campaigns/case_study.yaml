# yaml-language-server: $schema=../schema/campaign.schema.json
# The seed's case study (its section 3.1.3-3.1.4): the actuator under test follows a
# flight-like manoeuvre while the loading motor applies a spring load of 10 Nm/deg.
# Copy this file to start a campaign of your own; `qualify validate` checks it.
campaign:
  name: case-study
  description: The seed's case study - AFSMC torque tracking and actuator position tracking
    under a 10 Nm/deg proportional load on the flight-like manoeuvre.
  unit_under_test: {name: Fin EMA (simulated), part_number: FEMA-150, serial: SIM-0001}

seed: 20261213            # every run derives its own seed from this

rig:
  from: ../rigs/seed_rig.yaml     # the realistic rig: sensors, delay, drive ratings
simulation:
  storage_rate_Hz: 1000           # signals kept on disk at 1 kHz; criteria use the full rate

actuator: coupled         # the actuator under test with its own servo

profiles:
  manoeuvre: {type: manoeuvre}          # 10 s, up to 8 deg, four reversals

loads:
  spring_10: {type: proportional, gradient_Nm_per_deg: 10}   # T_r = -10 Nm/deg x theta_cmd

controllers:
  afsmc: {type: afsmc}     # the seed's adaptive fuzzy sliding-mode controller, default gains

criteria:                 # limits in the metric's unit, or as "value unit"
  - {id: TT-1, requirement: ELS-TRQ-01, metric: torque_rms_pct, limit: 1.0, window: {start_s: 0.5}}
  - {id: TT-2, requirement: ELS-TRQ-02, metric: torque_max_pct, limit: 3.0, window: {start_s: 0.5}}
  - {id: PT-1, requirement: EMA-POS-01, metric: position_rms_deg, limit: 0.2 deg, window: {start_s: 0.5}}
  - {id: PT-2, requirement: EMA-POS-02, metric: position_max_deg, limit: 0.5 deg, window: {start_s: 0.5}}
