"""The layout of the kernel's options vector and its plants, by name.

The options vector says how one run goes (plant, step, sub-steps, motor lag, battery,
limits, the stand, plant variations); the gains vector's layout is `rotortune.control.layout`.

Examples
--------
>>> N_OPTIONS, PLANTS["full"] == PLANT_FULL
(34, True)
"""
from __future__ import annotations

# ---- plants
(PLANT_ROLL, PLANT_PITCH, PLANT_YAW, PLANT_VERTICAL, PLANT_STAND_ROLL, PLANT_STAND_PITCH,
 PLANT_FULL) = range(7)
PLANTS = {"roll": PLANT_ROLL, "pitch": PLANT_PITCH, "yaw": PLANT_YAW,
          "vertical": PLANT_VERTICAL, "stand-roll": PLANT_STAND_ROLL,
          "stand-pitch": PLANT_STAND_PITCH, "full": PLANT_FULL}

# ---- options vector
(O_PLANT, O_DT, O_SUBSTEPS, O_LAG, O_RISE, O_FALL, O_VMODE, O_V0, O_V1, O_RINT, O_GYRO_HZ,
 O_DELAY, O_ANGLE_LIM, O_RATE_LIM, O_VISCOUS, O_COULOMB, O_STAND_I, O_PIVOT_X, O_PIVOT_Y,
 O_PIVOT_Z, O_DURATION, O_RATE_SP_LIM, O_VZ_SP_LIM, O_INNER_ONLY, O_MASS_SCALE,
 O_INERTIA_SCALE, O_DIST_T0, O_DIST_L, O_DIST_M, O_DIST_N, O_DIST_FZ, O_ROTOR,
 O_FAIL_T0, O_FAIL_MOTOR, N_OPTIONS) = range(35)
# O_DIST_*: a step disturbance from the control step at O_DIST_T0 (s; infinite: none) on:
# body moments L, M, N (N·m, FRD) and a body z force (N, FRD: positive down)
# O_ROTOR: the factor on the rotors' angular momentum (spin-up reaction, gyroscopic torque):
# 1 as the vehicle gives it, 0 to leave it out (the robust set's uncertainty on inertia x speed)
# O_FAIL_T0, O_FAIL_MOTOR: from the control step at O_FAIL_T0 (s) the motor output
# O_FAIL_MOTOR - 1 is dead (0: none): its duty is 0 whatever the mixer asks (it spins down)
VOLTAGE_MODES = {"constant": 0, "sag": 1, "linear": 2}
