# Kruk: asymmetric heavy-lift hexacopter, 4 single units and 2 coaxial units (8 motors).
# Reference vehicle bundled with rotortune. Numbers are illustrative, chosen to be plausible
# for the stated mass and size; they are not the measurements of a real airframe.
# Frames and units: body FRD (x forward, y right, z down), SI units (docs/frames-and-units.md).
name: Kruk
description: >-
  Long-endurance asymmetric hexacopter, 6S, 15-inch propellers. 5.4 kg airframe and battery
  plus 2.5 kg payload. Longer front arm carries a coaxial unit, shorter rear arm the other.
mass_kg: 7.9
inertia_kgm2: {xx: 0.31, yy: 0.37, zz: 0.60, xy: 0.0, xz: 0.010, yz: 0.0}   # about the CoM
center_of_mass_m: [0.015, 0.0, 0.02]     # in the CAD frame the unit positions use
loop_rate_hz: 400
pwm_us: {min: 1000, max: 2000}
battery: {cells: 6, voltage_full_v: 25.2, voltage_empty_v: 21.0, internal_resistance_ohm: 0.02,
          capacity_ah: 22.0}
units:        # rotor: 15-inch propeller (28 g) and motor bell (45 g, 28 mm), inertia estimated
  - {name: front, kind: coaxial, model: models/coaxial.json, position_m: [0.50, 0.0, -0.06],
     motors: [0, 1], spin: [cw, ccw],
     rotor: &rotor {propeller_mass_kg: 0.028, propeller_diameter_m: 0.381, bell_mass_kg: 0.045,
                    bell_radius_m: 0.028}}
  - {name: front-right, kind: single, model: models/single.json, position_m: [0.20, 0.46, -0.04],
     motors: [2], spin: ccw, rotor: *rotor}
  - {name: rear-right, kind: single, model: models/single.json, position_m: [-0.26, 0.42, -0.04],
     motors: [3], spin: cw, rotor: *rotor}
  - {name: rear, kind: coaxial, model: models/coaxial.json, position_m: [-0.46, 0.0, -0.06],
     motors: [4, 5], spin: [ccw, cw], rotor: *rotor}
  - {name: rear-left, kind: single, model: models/single.json, position_m: [-0.26, -0.42, -0.04],
     motors: [6], spin: ccw, rotor: *rotor}
  - {name: front-left, kind: single, model: models/single.json, position_m: [0.20, -0.46, -0.04],
     motors: [7], spin: cw, rotor: *rotor}
sensors:       # standard deviations of measurement noise (rotortune bench noise bench/vibration.csv)
  noise: {attitude_rad: 0.0041, rate_rad_s: 0.043, altitude_m: 0.05, vertical_speed_m_s: 0.08}
  gyro_cutoff_hz: 80
motor_lag: {rise_s: 0.06, fall_s: 0.09}   # rotortune bench lag bench/lag.csv
controller:    # cascade: angle P (1/s) -> rate PID giving torque (N·m per rad/s); vertical in N
  structure: cascade
  roll:  {angle: {p: 5.0}, rate: {p: 4.0, i: 2.0, d: 0.08, d_cutoff_hz: 30, i_limit: 2.0}}
  pitch: {angle: {p: 5.0}, rate: {p: 4.8, i: 2.4, d: 0.10, d_cutoff_hz: 30, i_limit: 2.0}}
  yaw:   {angle: {p: 2.5}, rate: {p: 3.0, i: 1.0, d: 0.0, i_limit: 1.5}}
  vertical: {altitude: {p: 1.0}, velocity: {p: 30.0, i: 8.0, d: 0.0, i_limit: 30.0}}
stand: {axis: pitch, pivot_offset_m: [0.0, 0.0, 0.04], viscous_nms_rad: 0.05, coulomb_nm: 0.05,
        added_inertia_kgm2: 0.02, noise_scale: 0.6}
