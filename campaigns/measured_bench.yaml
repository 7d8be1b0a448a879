# yaml-language-server: $schema=../schema/campaign.schema.json
# A rig's measured log qualified with the same criteria and report as a simulation, and the
# rig model checked against it (docs/measured.md). The log is logs/bench_chirp.csv, made by
# scripts/make_rig_logs.py.
campaign:
  name: measured-bench
  description: A bench log of a 0.5-8 Hz chirp under a 3 Nm/deg spring, judged on the rig's
    readings, with the seed rig model driven by the log's command and torque reference.

rig:
  from: ../rigs/seed_rig.yaml     # the model the model check simulates
actuator: coupled
controllers:
  afsmc: {type: afsmc}            # the controller the bench ran

measured:
  bench:
    file: ../logs/bench_chirp.csv
    csv: {comment: "#"}
    columns:
      time: "Time [ms]"
      torque_ref: T_ref
      torque: T_flange
      command: Fin_cmd
      angle: Fin_pos
      u: U_amp
      current: I_q
    units: {time: ms, torque_ref: Nm, torque: Nm, command: deg, angle: deg, u: V, current: A}
    model_check: true

criteria:
  - {id: TT-1, requirement: ELS-TRQ-01, metric: torque_rms_Nm, limit: 0.5 Nm, window: {start_s: 0.5}}
  - {id: TT-3, requirement: ELS-TRQ-03, metric: torque_max_Nm, limit: 1 Nm, window: {start_s: 0.5}}
  - {id: PT-2, requirement: EMA-POS-02, metric: position_max_deg, limit: 2 deg, window: {start_s: 0.5}}
  - {id: EF-1, metric: control_effort_rms_V, limit: 5 V}
