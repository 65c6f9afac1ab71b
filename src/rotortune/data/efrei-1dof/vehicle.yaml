# EFREI 1-DOF drone bench (InnovationLab-EFREIParis/Stage_1DOF_DroneBench; recordings in
# ../shared/data/stand/efrei-1dof): one motor and propeller at the tip of an arm that pivots
# from hanging vertical, the arm angle from an MPU6050, the bench's own PID at 50 Hz.
# ASSUMED, not measured (the upstream repository gives no masses or lengths): a 0.40 m arm of
# 20x20 aluminium profile (0.14 kg), 0.12 kg of motor, propeller, ESC and mount at its tip,
# a motor of 8 N at full command on the 24 V bench supply, thrust proportional to the duty
# (docs/efrei-1dof.md: the recordings fit it far better than a square law), light friction.
# Frame: the pivot at the origin, z down along the hanging arm, x the way the motor pushes;
# the stand's pitch angle is the arm's angle from hanging (positive lifting it).
# CoM from the pivot: (0.14 * 0.20 + 0.12 * 0.40) / 0.26 = 0.292 m; inertia about the pivot
# 0.14 * 0.40² / 3 + 0.12 * 0.40² = 0.0267 kg·m², about the CoM 0.0267 - 0.26 * 0.292² = 0.0045.
name: efrei-1dof
description: >-
  EFREI 1-DOF bench: one motor on a pivoting arm (geometry and motor assumed, see the header).
mass_kg: 0.26
inertia_kgm2: {xx: 0.0045, yy: 0.0045, zz: 0.0002}
center_of_mass_m: [0.0, 0.0, 0.292]
loop_rate_hz: 50
battery: {cells: 6, voltage_full_v: 24.0, voltage_empty_v: 21.0}   # bench supply, held at 24 V
units:
  - {name: motor, kind: single, model: motor.json, position_m: [0.0, 0.0, 0.40],
     axis: [1.0, 0.0, 0.0], motors: [0], spin: cw}
sensors:
  noise: {attitude_rad: 0.001, rate_rad_s: 0.005}
motor_lag: {rise_s: 0.08, fall_s: 0.12}
stand: {axis: pitch, pivot_offset_m: [0.0, 0.0, -0.292], viscous_nms_rad: 0.005,
        coulomb_nm: 0.005, added_inertia_kgm2: 0.0, noise_scale: 1.0}
# The bench's PID as the firmware runs it (upstream main.c, auto mode): once per 20 ms sample
# erreur = consigne - angle (deg), integre_erreur += erreur, derive_erreur = erreur - erreur_prec,
# commande = kp * erreur + ki * integre_erreur + kd * derive_erreur; defaults kp 0.001,
# ki 0.018, kd 0.1. Effective gains per recording: docs/efrei-1dof.md (the 2023-03-22
# recording ran these; the 2023-02-13 one ki 0.002: rotortune verify ... --set ki=0.002).
# The command's map to the ESC's duty is not in the recordings' source as run: offset and gain
# below come from the recordings (lift-off at a command of about 91, the hold at 52 deg at
# about 114.6) through the assumed motor line; see docs/efrei-1dof.md.
controller:
  structure: pid
  pid: {loop: angle, unit: deg, sample_time_s: 0.02, form: positional, derivative: error,
        kp: 0.001, ki: 0.018, kd: 0.1, scale: {p: 1.0, i: 1.0, d: 1.0}}
  outputs:
    - {motor: 0, side: both, offset: -0.709, gain: 0.00779, min: 0.0, max: 1.0}
