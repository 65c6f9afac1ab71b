# A 1 m climb (altitude is positive up).
name: climb-step
description: 1 m altitude step at 0.5 s
duration_s: 6.0
plant: axis
axis: vertical
signals:
  altitude: {type: step, t0_s: 0.5, amplitude_m: 1.0}
