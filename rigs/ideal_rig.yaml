# The ideal preset: the seed rig with a perfect measurement chain (exact torque, angles,
# speeds and currents), no computation delay and an ideal amplifier. For characterising
# the plant model against its analytic transfer function (campaigns/rig_characterisation.yaml),
# never for a verdict on a controller: a real rig measures through sensors. Rig.ideal() in
# Python; the drive's ratings are the same as the realistic rig's.
loading_motor:
  amplifier_bandwidth_Hz: 0.0
sensors:
  torque: {bandwidth_Hz: 0.0, noise_std_Nm: 0.0, resolution_Nm: 0.0, gain_error_pct: 0.0, offset_Nm: 0.0}
  motor_encoder: {counts_per_rev: 0.0}
  actuator_encoder: {counts_per_rev: 0.0}
  speed_estimation: {method: ideal}
  current: {noise_std_A: 0.0, resolution_A: 0.0}
timing:
  computation_delay_samples: 0
