# Every channel in turn on the full attitude + vertical plant, each settling before the next.
name: full-manoeuvre
description: roll doublet, pitch doublet, yaw step, then a 1 m climb
duration_s: 12.0
plant: full
signals:
  roll: {type: doublet, t0_s: 1.0, amplitude_deg: 10, width_s: 1.0}
  pitch: {type: doublet, t0_s: 4.0, amplitude_deg: 10, width_s: 1.0}
  yaw: {type: step, t0_s: 7.0, amplitude_deg: 20}
  altitude: {type: step, t0_s: 9.0, amplitude_m: 1.0}
