# An 8 degree pitch doublet: +8 degrees for 1 s, then -8 degrees for 1 s, then level.
name: pitch-doublet
description: 8 degree pitch doublet, 1 s pulses from 0.5 s
duration_s: 4.0
plant: axis
axis: pitch
signals:
  pitch: {type: doublet, t0_s: 0.5, amplitude_deg: 8, width_s: 1.0}
