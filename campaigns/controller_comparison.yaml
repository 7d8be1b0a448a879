# yaml-language-server: $schema=../schema/campaign.schema.json
# The three torque controllers side by side on the case study, at three load gradients.
campaign:
  name: controller-comparison
  description: AFSMC, SMC and PID + feedforward on the case study at 5, 10 and 15 Nm/deg.

rig:
  from: ../rigs/seed_rig.yaml

simulation:
  storage_rate_Hz: 1000           # signals kept on disk at 1 kHz; criteria use the full rate

actuator: coupled
profiles:
  manoeuvre: {type: manoeuvre}
loads:
  spring: {type: proportional, gradient_Nm_per_deg: 10}
controllers:
  afsmc: {type: afsmc}
  smc: {type: smc}
  pid_ff: {type: pid_ff}

matrix:
  controller: [afsmc, smc, pid_ff]
  load.gradient_Nm_per_deg: [5, 10, 15]

criteria:
  - {id: TT-1, requirement: ELS-TRQ-01, metric: torque_rms_pct, limit: 1.0, window: {start_s: 0.5}}
  - {id: TT-2, requirement: ELS-TRQ-02, metric: torque_max_pct, limit: 3.0, window: {start_s: 0.5}}
  - {id: CE-1, requirement: ELS-DRV-01, metric: saturation_time_pct, limit: 1.0, window: {start_s: 0.5}}
