# A 30 degree yaw step (nose right).
name: yaw-step
description: 30 degree yaw step at 0.5 s
duration_s: 5.0
plant: axis
axis: yaw
signals:
  yaw: {type: step, t0_s: 0.5, amplitude_deg: 30}
