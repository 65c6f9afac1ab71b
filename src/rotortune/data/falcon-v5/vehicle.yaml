# Falcon V5: indoor research X8, 4 coaxial units on a symmetric X (8 motors).
# Reference vehicle bundled with rotortune. Numbers are illustrative, chosen to be plausible
# for the stated mass and size; they are not the measurements of a real airframe.
# Frames and units: body FRD (x forward, y right, z down), SI units (docs/frames-and-units.md).
name: Falcon V5
description: >-
  Indoor research platform, 4S, 10-inch propellers in coaxial pairs, 460 mm diagonal,
  2.7 kg, about 6 kgf maximum thrust.
mass_kg: 2.7
inertia_kgm2: {xx: 0.030, yy: 0.032, zz: 0.052, xy: 0.0, xz: 0.0, yz: 0.0}
center_of_mass_m: [0.0, 0.0, 0.0]
loop_rate_hz: 400
pwm_us: {min: 1000, max: 2000}
battery: {cells: 4, voltage_full_v: 16.8, voltage_empty_v: 14.0, internal_resistance_ohm: 0.015,
          capacity_ah: 5.0}
units:       # motor order as PX4's quad X for the upper rotors: FR, RL, FL, RR
  # rotor: 10-inch propeller (14 g) and motor bell (25 g, 14 mm), inertia estimated
  - {name: front-right, kind: coaxial, model: models/coaxial.json,
     position_m: [0.163, 0.163, -0.03], motors: [0, 4], spin: [ccw, cw],
     rotor: &rotor {propeller_mass_kg: 0.014, propeller_diameter_m: 0.254, bell_mass_kg: 0.025,
                    bell_radius_m: 0.014}}
  - {name: rear-left, kind: coaxial, model: models/coaxial.json,
     position_m: [-0.163, -0.163, -0.03], motors: [1, 5], spin: [ccw, cw], rotor: *rotor}
  - {name: front-left, kind: coaxial, model: models/coaxial.json,
     position_m: [0.163, -0.163, -0.03], motors: [2, 6], spin: [cw, ccw], rotor: *rotor}
  - {name: rear-right, kind: coaxial, model: models/coaxial.json,
     position_m: [-0.163, 0.163, -0.03], motors: [3, 7], spin: [cw, ccw], rotor: *rotor}
sensors:       # from rotortune bench noise bench/vibration.csv; altitude and vertical speed assumed
  noise: {attitude_rad: 0.0034, rate_rad_s: 0.029, altitude_m: 0.02, vertical_speed_m_s: 0.05}
  gyro_cutoff_hz: 80
motor_lag: {rise_s: 0.035, fall_s: 0.05}   # rotortune bench lag bench/lag.csv
controller:
  structure: cascade
  roll:  {angle: {p: 6.0}, rate: {p: 0.45, i: 0.25, d: 0.008, d_cutoff_hz: 40, i_limit: 0.3}}
  pitch: {angle: {p: 6.0}, rate: {p: 0.48, i: 0.27, d: 0.009, d_cutoff_hz: 40, i_limit: 0.3}}
  yaw:   {angle: {p: 3.0}, rate: {p: 0.35, i: 0.1, d: 0.0, i_limit: 0.2}}
  vertical: {altitude: {p: 1.2}, velocity: {p: 9.0, i: 2.5, d: 0.0, i_limit: 10.0}}
stand: {axis: roll, pivot_offset_m: [0.0, 0.0, 0.03], viscous_nms_rad: 0.01, coulomb_nm: 0.01,
        added_inertia_kgm2: 0.005, noise_scale: 0.6}
