# Kruk: vehicle.yaml calibrated by rotortune verify --calibrate friction
# calibrated: stand friction; from the log stand-pitch.csv (0.000-3.002 s, stand plant)
# log sha256: 6423e9c895b65cfc913687091e02da5d8e0371e26337f4d716cfbac14b28dc3d
name: Kruk
description: Long-endurance asymmetric hexacopter, 6S, 15-inch propellers. 5.4 kg
  airframe and battery plus 2.5 kg payload. Longer front arm carries a coaxial unit,
  shorter rear arm the other.
mass_kg: 7.9
inertia_kgm2:
  xx: 0.31
  yy: 0.37
  zz: 0.6
  xy: 0.0
  xz: 0.01
  yz: 0.0
center_of_mass_m:
- 0.015
- 0.0
- 0.02
loop_rate_hz: 400
pwm_us:
  min: 1000
  max: 2000
battery:
  cells: 6
  voltage_full_v: 25.2
  voltage_empty_v: 21.0
  internal_resistance_ohm: 0.02
  capacity_ah: 22.0
units:
- name: front
  kind: coaxial
  model: src/rotortune/data/kruk/models/coaxial.json
  position_m:
  - 0.5
  - 0.0
  - -0.06
  motors:
  - 0
  - 1
  spin:
  - cw
  - ccw
  rotor: &id001
    propeller_mass_kg: 0.028
    propeller_diameter_m: 0.381
    bell_mass_kg: 0.045
    bell_radius_m: 0.028
- name: front-right
  kind: single
  model: src/rotortune/data/kruk/models/single.json
  position_m:
  - 0.2
  - 0.46
  - -0.04
  motors:
  - 2
  spin: ccw
  rotor: *id001
- name: rear-right
  kind: single
  model: src/rotortune/data/kruk/models/single.json
  position_m:
  - -0.26
  - 0.42
  - -0.04
  motors:
  - 3
  spin: cw
  rotor: *id001
- name: rear
  kind: coaxial
  model: src/rotortune/data/kruk/models/coaxial.json
  position_m:
  - -0.46
  - 0.0
  - -0.06
  motors:
  - 4
  - 5
  spin:
  - ccw
  - cw
  rotor: *id001
- name: rear-left
  kind: single
  model: src/rotortune/data/kruk/models/single.json
  position_m:
  - -0.26
  - -0.42
  - -0.04
  motors:
  - 6
  spin: ccw
  rotor: *id001
- name: front-left
  kind: single
  model: src/rotortune/data/kruk/models/single.json
  position_m:
  - 0.2
  - -0.46
  - -0.04
  motors:
  - 7
  spin: cw
  rotor: *id001
sensors:
  noise:
    attitude_rad: 0.0041
    rate_rad_s: 0.043
    altitude_m: 0.05
    vertical_speed_m_s: 0.08
  gyro_cutoff_hz: 80
motor_lag:
  rise_s: 0.06
  fall_s: 0.09
controller:
  structure: cascade
  roll:
    angle:
      p: 5.0
    rate:
      p: 4.0
      i: 2.0
      d: 0.08
      d_cutoff_hz: 30
      i_limit: 2.0
  pitch:
    angle:
      p: 5.0
    rate:
      p: 4.8
      i: 2.4
      d: 0.1
      d_cutoff_hz: 30
      i_limit: 2.0
  yaw:
    angle:
      p: 2.5
    rate:
      p: 3.0
      i: 1.0
      d: 0.0
      i_limit: 1.5
  vertical:
    altitude:
      p: 1.0
    velocity:
      p: 30.0
      i: 8.0
      d: 0.0
      i_limit: 30.0
stand:
  axis: pitch
  pivot_offset_m:
  - 0.0
  - 0.0
  - 0.04
  viscous_nms_rad: 0.280959
  coulomb_nm: 0.040126
  added_inertia_kgm2: 0.02
  noise_scale: 0.6
