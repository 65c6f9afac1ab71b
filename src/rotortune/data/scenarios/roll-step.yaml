# A 10 degree roll step: the roll axis simulation's basic test.
name: roll-step
description: 10 degree roll step at 0.5 s
duration_s: 4.0
plant: axis
axis: roll
signals:
  roll: {type: step, t0_s: 0.5, amplitude_deg: 10}
