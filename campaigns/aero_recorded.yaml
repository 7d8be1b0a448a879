# yaml-language-server: $schema=../schema/campaign.schema.json
# Aerodynamic hinge-moment loads on recorded-style flight profiles: Mach, altitude and
# angle of attack from the log, the hinge moment from a table of the fin's normal force
# and centre of pressure (transonic reversal included) or from linear coefficients.
campaign:
  name: aero-recorded
  description: AFSMC tracking aerodynamic hinge moments (table and linear coefficients) on
    two recorded-style profiles, an intercept climb and a terminal dive.

rig:
  from: ../rigs/seed_rig.yaml

simulation:
  storage_rate_Hz: 1000           # signals kept on disk at 1 kHz; criteria use the full rate

actuator: coupled
profiles:
  climb: {type: recorded, file: ../profiles/intercept_climb.csv}
  dive: {type: recorded, file: ../profiles/terminal_dive.csv}
loads:
  table:
    type: hinge_moment
    fin: {area_m2: 0.025, chord_m: 0.18, hinge_position_frac: 0.35}
    coefficients: {type: table, file: ../tables/fin_hinge_moment.csv}
  linear:
    type: hinge_moment
    coefficients: {type: linear, C_h0: 0.0, C_h_alpha_per_deg: -0.004, C_h_delta_per_deg: -0.008}
    angle_source: measured        # the load follows the actuator's actual deflection
controllers:
  afsmc: {type: afsmc}

criteria:
  - {id: TT-3, requirement: ELS-TRQ-03, metric: torque_max_Nm, limit: 0.5 Nm, window: {start_s: 0.5}}
  - {id: PT-2, requirement: EMA-POS-02, metric: position_max_deg, limit: 0.8 deg, window: {start_s: 0.5}}
