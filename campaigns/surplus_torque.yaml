# yaml-language-server: $schema=../schema/campaign.schema.json
# Surplus torque: an ideal (prescribed) actuator moves sinusoidally and the loading motor
# must apply zero torque. Suppression is measured against the uncompensated loading motor.
campaign:
  name: surplus-torque
  description: Surplus-torque suppression by the AFSMC with the actuator prescribed on a
    5 deg sine at 1 to 5 Hz and a zero torque reference.

rig:
  from: ../rigs/seed_rig.yaml     # the realistic rig: sensors, delay, drive ratings
simulation:
  storage_rate_Hz: 1000           # signals kept on disk at 1 kHz; criteria use the full rate

actuator: prescribed
profiles:
  sine: {type: sine, amplitude_deg: 5, frequency_Hz: 2, duration_s: 3}
controllers:
  afsmc: {type: afsmc}

matrix:
  profile.frequency_Hz: [1, 2, 3, 5]

criteria:
  - {id: ST-1, requirement: ELS-SUR-01, metric: surplus_suppression_pct, limit: 95, window: {start_s: 1.0}}
  - {id: ST-2, requirement: ELS-SUR-02, metric: surplus_peak_Nm, limit: 0.5 Nm, window: {start_s: 1.0}}
