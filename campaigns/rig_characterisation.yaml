# yaml-language-server: $schema=../schema/campaign.schema.json
# Characterise the rig itself: open-loop sine into the amplifier, actuator locked,
# friction off, ideal sensing (rigs/ideal_rig.yaml). Each frequency's T_L/u must match the analytic transfer
# function K_s k_t k_u / ((L s + R)(J s^2 + B s + K_s) + k_t k_b s) (with the hold).
campaign:
  name: rig-characterisation
  description: Open-loop frequency response of the locked rig from 1 to 80 Hz against its
    analytic transfer function.

rig:
  from: ../rigs/ideal_rig.yaml   # ideal sensing: the plant against its analytic transfer function
  set:
    friction.enabled: false

actuator: locked
simulation:
  duration_s: 2.5

controllers:
  open_loop: {type: open_loop, amplitude_V: 1.0, frequency_Hz: 1.0}

matrix:
  controller.frequency_Hz: [1, 2, 5, 10, 20, 24.5, 40, 80]

criteria:
  - {id: RC-A, requirement: RIG-TF-01, metric: rig_gain_error_pct, limit: 0.5, window: {start_s: 0.5}}
  - {id: RC-P, requirement: RIG-TF-02, metric: rig_phase_error_deg, limit: 0.5 deg, window: {start_s: 0.5}}
