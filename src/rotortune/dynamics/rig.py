"""The compiled stand loop of a lab rig flying its own controller (`rotortune.control.rig`).

The physics is the kernel's own (`rotortune.dynamics.kernel`: the stand mounted on its
pivot, its gravity torque and bearing friction, the motor lag, the unit models through
`rotortune.propulsion.compiled`); this loop only puts the rig's law in the place of the
flight structures, holds its command between samples and maps it to the motors' duties.
Nothing assumes the motors hold the weight: gravity acts through the pivot offset.

Examples
--------
The EFREI bench open loop at a constant 10 % duty for 30 s: the arm lifts and settles near
where the motor's torque about the pivot balances the weight's (0.4 m · 8 N · 0.1 against
0.26 kg · g · 0.292 m · sin θ: θ = 25.5 deg; the bearing's friction holds it a little off):

>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.control.rig import initial_state, rig_law
>>> from rotortune.dynamics.compile import SimOptions, options_vector
>>> from rotortune.sim.run import compiled, plant_arrays
>>> v = load_vehicle("efrei-1dof")
>>> cv = compiled(v)
>>> opt = options_vector(cv, "stand-pitch", 50.0, 30.0, SimOptions(), None)
>>> rig = rig_law(v.spec.controller, 1)
>>> n = 1500
>>> rec, duty = np.zeros((n, N_REC)), np.zeros((n, 1))
>>> steps, stable = run_rig(plant_arrays(cv), rig.law, rig.outputs, initial_state(rig), 1,
...                         1.0, opt, np.zeros(n), np.zeros((n, 2)), np.zeros(2),
...                         np.zeros(2), np.full((n, 1), 0.1), rec, duty)
>>> steps, stable, round(float(np.rad2deg(rec[-1, REC_ANGLE])), 1)
(1500, 1, 25.5)
"""
from __future__ import annotations

import numpy as np
from numba import njit

from rotortune.control.rig import rig_command, rig_duty
from rotortune.dynamics.kernel import (
    N_STAND,
    axis_derivative,
    axis_diverged,
    motor_lag,
    mount_on_stand,
)
from rotortune.dynamics.layout import (
    O_ANGLE_LIM,
    O_DT,
    O_FALL,
    O_INERTIA_SCALE,
    O_LAG,
    O_MASS_SCALE,
    O_PLANT,
    O_RATE_LIM,
    O_RISE,
    O_SUBSTEPS,
    O_V0,
    PLANT_STAND_ROLL,
)
from rotortune.propulsion.compiled import reduce_at_voltage, unit_forces_at, unit_forces_reduced

#: rec columns: true angle [rad], true rate [rad/s], the law's command (firmware units)
REC_ANGLE, REC_RATE, REC_COMMAND = 0, 1, 2
N_REC = 3


@njit(cache=True, error_model="numpy")
def run_rig(plant_arrays, law, outputs, law_state, every, thrust_scale, options, reference,
            noise, noise_sd, start, duty_in, rec, rec_duty):
    """Step a stand rig with its own controller (or open loop) through a reference.

    Parameters
    ----------
    plant_arrays : PlantArrays (`rotortune.sim.run.plant_arrays`)
    law, outputs : the rig's law and motor map (`rotortune.control.rig.RigLaw`)
    law_state : (N_RIG_STATE,) the law's state before the first sample (updated in place)
    every : the law runs once every `every` control steps (its sample time over the step)
    thrust_scale : factor on every unit's thrust and torque
    options : (N_OPTIONS,) the kernel's options (stand plant, step, sub-steps, lag, voltage,
        friction, pivot, inertia and mass scales, divergence limits)
    reference : (n,) the setpoint of the law's loop (angle rad, or rate rad/s)
    noise : (n, 2) standard normal draws; noise_sd : (2,) angle and rate sd
    start : (2,) the stand's angle and rate at the first step
    duty_in : (n, motors) open-loop duties, or 0 rows for the closed loop
    rec : (n, N_REC) written: true angle, rate, command; rec_duty : (n, motors) the duties

    Returns
    -------
    steps : int ; stable : int (0 when the stand left its limits)
    """
    pa = plant_arrays
    mass = pa.mass_kg * options[O_MASS_SCALE]
    inertia = pa.inertia * options[O_INERTIA_SCALE]
    axis = int(options[O_PLANT]) - PLANT_STAND_ROLL
    arm = pa.unit_arm.copy()
    stand = np.zeros(N_STAND)
    inertia_axis = mount_on_stand(options, axis, mass, inertia, arm, stand)
    umotors, ucoax, uaxis, uspin = pa.unit_motors, pa.unit_coaxial, pa.unit_axis, pa.unit_spin
    uparams, uoff = pa.unit_params, pa.unit_offset
    n_units = ucoax.shape[0]
    n_motors = pa.n_motors
    rate_loop = law[1] > 0.0
    n = reference.shape[0]
    dt = options[O_DT]
    nsub = int(options[O_SUBSTEPS])
    h = dt / nsub
    lag = options[O_LAG] > 0.0
    k_rise = 1.0 - np.exp(-h / options[O_RISE]) if lag else 1.0
    k_fall = 1.0 - np.exp(-h / options[O_FALL]) if lag else 1.0
    v0 = options[O_V0]
    reduced = reduce_at_voltage(uparams, uoff, v0)
    open_loop = duty_in.shape[0] > 0
    a1 = start.copy()
    d_cmd = np.zeros(n_motors)
    d_act = np.zeros(n_motors)
    b1 = np.zeros(2)
    b2 = np.zeros(2)
    b3 = np.zeros(2)
    b4 = np.zeros(2)
    btmp = np.zeros(2)
    u = 0.0
    stable = 1
    steps = n
    for k in range(n):
        angle = a1[0] + noise_sd[0] * noise[k, 0]
        rate = a1[1] + noise_sd[1] * noise[k, 1]
        if open_loop:
            for m in range(n_motors):
                d_cmd[m] = min(max(duty_in[k, m], 0.0), 1.0)
        elif k % every == 0:  # the law's sample: the command held until the next
            y = rate if rate_loop else angle
            u = rig_command(law, law_state, reference[k] - y, y)
            rig_duty(outputs, u, d_cmd)
        rec[k, REC_ANGLE] = a1[0]
        rec[k, REC_RATE] = a1[1]
        rec[k, REC_COMMAND] = u
        for m in range(n_motors):
            rec_duty[k, m] = d_cmd[m]
        if k == 0:
            d_act[:] = d_cmd
        for _ in range(nsub):
            for m in range(n_motors):
                d_act[m] = motor_lag(d_act[m], d_cmd[m], k_rise, k_fall) if lag else d_cmd[m]
            mom = 0.0
            for j in range(n_units):
                du = d_act[umotors[j, 0]]
                dl = d_act[umotors[j, 1]] if ucoax[j] == 1 else 0.0
                t, q, _ = unit_forces_reduced(reduced, j, du, dl)
                if t != t:  # the reduced form defers (NaN)
                    t, q, _ = unit_forces_at(uparams, uoff[j], du, dl, v0)
                t *= thrust_scale
                q *= thrust_scale
                ax, ay, az = uaxis[j, 0], uaxis[j, 1], uaxis[j, 2]
                rx, ry, rz = arm[j, 0], arm[j, 1], arm[j, 2]
                if axis == 0:
                    mom += t * (ry * az - rz * ay) + uspin[j] * q * ax
                else:
                    mom += t * (rz * ax - rx * az) + uspin[j] * q * ay
            axis_derivative(a1, mom, inertia_axis, stand, b1)
            btmp[0], btmp[1] = a1[0] + 0.5 * h * b1[0], a1[1] + 0.5 * h * b1[1]
            axis_derivative(btmp, mom, inertia_axis, stand, b2)
            btmp[0], btmp[1] = a1[0] + 0.5 * h * b2[0], a1[1] + 0.5 * h * b2[1]
            axis_derivative(btmp, mom, inertia_axis, stand, b3)
            btmp[0], btmp[1] = a1[0] + h * b3[0], a1[1] + h * b3[1]
            axis_derivative(btmp, mom, inertia_axis, stand, b4)
            a1[0] += h / 6.0 * (b1[0] + 2.0 * b2[0] + 2.0 * b3[0] + b4[0])
            a1[1] += h / 6.0 * (b1[1] + 2.0 * b2[1] + 2.0 * b3[1] + b4[1])
        if axis_diverged(a1[0], a1[1], False, options[O_ANGLE_LIM], options[O_RATE_LIM]):
            stable = 0
            steps = k + 1
            break
    return steps, stable


__all__ = ["N_REC", "REC_ANGLE", "REC_COMMAND", "REC_RATE", "run_rig"]
