# yaml-language-server: $schema=../schema/campaign.schema.json
# Double-ten frequency response of the torque loop: a 10 Nm sinusoidal torque reference
# with the actuator locked, from 1 to 100 Hz. A frequency passes when the amplitude stays
# within 10 % and the phase lag within 10 deg.
campaign:
  name: double-ten
  description: Torque-loop frequency response (double-ten) of the AFSMC with the actuator
    locked, 10 Nm sinusoidal reference from 1 to 100 Hz.

rig:
  from: ../rigs/seed_rig.yaml     # the realistic rig: sensors, delay, drive ratings

actuator: locked
simulation:
  duration_s: 2.4

torque_reference: {type: sine, amplitude_Nm: 10, frequency_Hz: 10}

controllers:
  afsmc: {type: afsmc}

matrix:
  torque_reference.frequency_Hz: [1, 2, 5, 10, 20, 40, 60, 80, 100]

criteria:
  - {id: DT-A, requirement: ELS-BW-01, metric: double_ten_gain_error_pct, limit: 10, window: {start_s: 0.4}}
  - {id: DT-P, requirement: ELS-BW-02, metric: double_ten_phase_lag_deg, limit: 10 deg, window: {start_s: 0.4}}
