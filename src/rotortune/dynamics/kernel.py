"""The compiled closed loop: sensors, cascade PIDs, mixer, propulsion and rigid body.

One function, `run`, steps a plant for one gain candidate: the control law at the loop
rate, physics in fixed sub-steps inside each control period with the duties held, RK4 on the
rigid body with the unit forces of the sub-step. `run_batch` runs many candidates in
parallel (numba prange). Everything is flat arrays; the layouts are in `dynamics.compile`.

Plants (option O_PLANT): 0/1/2 single axis roll/pitch/yaw (alpha = tau / I_axis, collective
holding the weight); 3 vertical (m z'' = m g - T, attitude level); 4/5 rotary stand about
roll/pitch (stand inertia, pivot offset gravity torque, viscous and Coulomb friction);
6 full (Euler's equation with the full inertia tensor, quaternion attitude, vertical
translation).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..control.mixer import mix
from ..propulsion.compiled import unit_forces_at
from ..units import G0
from .compile import (G_CUTOFF, G_D, G_FF, G_I, G_ILIM, G_OLIM, G_OUTER, G_P, N_GAIN, O_ANGLE_LIM,
                      O_COULOMB, O_DELAY, O_DT, O_DURATION, O_FALL, O_GYRO_HZ, O_LAG, O_PIVOT_X,
                      O_INERTIA_SCALE, O_INNER_ONLY, O_MASS_SCALE, O_PLANT, O_RATE_LIM,
                      O_RATE_SP_LIM, O_RINT, O_RISE,
                      O_STAND_I, O_SUBSTEPS, O_V0, O_V1, O_VISCOUS, O_VMODE, O_VZ_SP_LIM)

_FAST = {"contract", "arcp", "reassoc", "afn"}  # never nnan/ninf: divergence checks need NaN
N_CHANNELS = 8  # roll, pitch, yaw [rad], p, q, r [rad/s], altitude [m, up], vz [m/s, NED]
FULL = 6
VERTICAL = 3


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def quat_to_euler(qw, qx, qy, qz):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion (body to world)."""
    roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = np.arcsin(min(max(s, -1.0), 1.0))
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def full_derivative(s, force, moment, inertia, inertia_inv, mass, ds):
    """d/dt of [qw, qx, qy, qz, p, q, r, z, vz] under a body force and moment (FRD)."""
    qw, qx, qy, qz, p, q, r = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    ds[0] = 0.5 * (-qx * p - qy * q - qz * r)
    ds[1] = 0.5 * (qw * p + qy * r - qz * q)
    ds[2] = 0.5 * (qw * q - qx * r + qz * p)
    ds[3] = 0.5 * (qw * r + qx * q - qy * p)
    hx = inertia[0, 0] * p + inertia[0, 1] * q + inertia[0, 2] * r
    hy = inertia[1, 0] * p + inertia[1, 1] * q + inertia[1, 2] * r
    hz = inertia[2, 0] * p + inertia[2, 1] * q + inertia[2, 2] * r
    # Euler: I w' = M - w x (I w)
    mx = moment[0] - (q * hz - r * hy)
    my = moment[1] - (r * hx - p * hz)
    mz = moment[2] - (p * hy - q * hx)
    ds[4] = inertia_inv[0, 0] * mx + inertia_inv[0, 1] * my + inertia_inv[0, 2] * mz
    ds[5] = inertia_inv[1, 0] * mx + inertia_inv[1, 1] * my + inertia_inv[1, 2] * mz
    ds[6] = inertia_inv[2, 0] * mx + inertia_inv[2, 1] * my + inertia_inv[2, 2] * mz
    ds[7] = s[8]
    fz_world = (2.0 * (qx * qz - qw * qy) * force[0] + 2.0 * (qy * qz + qw * qx) * force[1]
                + (1.0 - 2.0 * (qx * qx + qy * qy)) * force[2])
    ds[8] = G0 + fz_world / mass


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def axis_derivative(s, moment_axis, inertia_axis, stand, ds):
    """d/dt of [angle, rate] of a one-degree-of-freedom plant.

    stand = (is_stand, axis 0 roll / 1 pitch, mass * g, CoM-from-pivot x, y, z, viscous,
    Coulomb): the stand adds the pivot's gravity torque and bearing friction.
    """
    th, w = s[0], s[1]
    tau = moment_axis
    if stand[0] > 0.0:
        mg, cx, cy, cz = stand[2], stand[3], stand[4], stand[5]
        if stand[1] == 0.0:   # roll: gravity in body (0, g sin, g cos)
            tau += cy * mg * np.cos(th) - cz * mg * np.sin(th)
        else:                 # pitch: gravity in body (-g sin, 0, g cos)
            tau += cz * (-mg * np.sin(th)) - cx * mg * np.cos(th)
        tau -= stand[6] * w + stand[7] * np.tanh(w / 0.01)
    ds[0] = w
    ds[1] = tau / inertia_axis


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _wrap(a):
    """An angle difference into [-pi, pi]; loops only for differences beyond one turn."""
    while a > np.pi:
        a -= 2.0 * np.pi
    while a < -np.pi:
        a += 2.0 * np.pi
    return a


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def run(plant_arrays, gains, options, reference, noise, noise_sd, state0, duty_in,
        rec_meas, rec_true, rec_duty, rec_thrust, rec_volt, rec_sat):
    """Step one candidate through the whole reference; return (steps run, stable, effort,
    command noise, saturated steps).

    Parameters
    ----------
    plant_arrays : tuple
        (mass, inertia, inertia_inv, unit_params, unit_offset, unit_motors, unit_coaxial,
        unit_arm, unit_axis, unit_spin, pinv, act_unit, act_torque, volts, tmax, single,
        coax, qrange, coax_base, hover_thrust, n_motors) from `CompiledVehicle`.
    gains : (32,) ; options : (N_OPTIONS,) ; reference : (n, 4) roll, pitch, yaw [rad],
    altitude [m up] ; noise : (n, 8) standard normal draws ; noise_sd : (8,)
    state0 : (9,) full-plant state [qw, qx, qy, qz, p, q, r, z, vz]; one-axis plants use the
        axis' Euler angle (from the quaternion) and rate.
    duty_in : (n, motors) duties for an open-loop run (controller and mixer bypassed), or
        0 rows for the closed loop.
    rec_* : output arrays with n rows, or 0 rows not to record them.
    """
    (mass, inertia, inertia_inv, uparams, uoff, umotors, ucoax, uarm, uaxis, uspin, pinv,
     act_unit, act_torque, volts, tmax, single_tab, coax_tab, qrange, coax_base, hover_thrust,
     n_motors) = plant_arrays
    # plant variations: the true mass and inertia, not what the controller assumes
    mass = mass * options[O_MASS_SCALE]
    inertia = inertia * options[O_INERTIA_SCALE]
    inertia_inv = inertia_inv / options[O_INERTIA_SCALE]
    n = reference.shape[0]
    n_units = ucoax.shape[0]
    n_act = pinv.shape[0]
    plant = int(options[O_PLANT])
    dt = options[O_DT]
    nsub = int(options[O_SUBSTEPS])
    h = dt / nsub
    record_full = rec_meas.shape[0] > 0
    inner_only = options[O_INNER_ONLY] > 0.0
    open_loop = duty_in.shape[0] > 0
    record_true = rec_true.shape[0] > 0
    one_axis = plant <= 2 or plant == 4 or plant == 5
    axis = plant if plant <= 2 else (plant - 4 if plant >= 4 and plant <= 5 else -1)
    active = np.zeros(4, dtype=np.bool_)
    if plant == FULL:
        active[:] = True
    elif plant == VERTICAL:
        active[3] = True
    else:
        active[axis] = True
    # stand geometry: moments about the pivot
    arm = uarm.copy()
    stand = np.zeros(8)
    inertia_axis = 1.0
    if plant == 4 or plant == 5:
        piv = options[O_PIVOT_X:O_PIVOT_X + 3]
        for j in range(n_units):
            arm[j, 0] -= piv[0]
            arm[j, 1] -= piv[1]
            arm[j, 2] -= piv[2]
        stand[0] = 1.0
        stand[1] = float(axis)
        stand[2] = mass * G0
        stand[3], stand[4], stand[5] = -piv[0], -piv[1], -piv[2]
        stand[6], stand[7] = options[O_VISCOUS], options[O_COULOMB]
        perp = piv[1] ** 2 + piv[2] ** 2 if axis == 0 else piv[0] ** 2 + piv[2] ** 2
        inertia_axis = inertia[axis, axis] + options[O_STAND_I] + mass * perp
    elif one_axis:
        inertia_axis = inertia[axis, axis]
    # state
    s = state0.copy()
    a1 = np.zeros(2)
    if one_axis:
        e = quat_to_euler(s[0], s[1], s[2], s[3])
        a1[0] = e[axis]
        a1[1] = s[4 + axis]
    # controller state
    integ = np.zeros(4)
    saved_integ = np.zeros(4)
    dfilt = np.zeros(4)
    prev_y = np.zeros(4)
    first = True
    gyro = np.zeros(3)
    alpha_g = 1.0
    if options[O_GYRO_HZ] > 0.0:
        alpha_g = dt / (dt + 1.0 / (2.0 * np.pi * options[O_GYRO_HZ]))
    alpha_d = np.ones(4)
    for k in range(4):
        fc = gains[k * N_GAIN + G_CUTOFF]
        if fc > 0.0:
            alpha_d[k] = dt / (dt + 1.0 / (2.0 * np.pi * fc))
    # actuators
    d_cmd = np.zeros(n_motors)
    d_act = np.zeros(n_motors)
    d_prev = np.zeros(n_motors)
    lag = options[O_LAG] > 0.0
    k_rise = 1.0 - np.exp(-h / options[O_RISE]) if lag else 1.0
    k_fall = 1.0 - np.exp(-h / options[O_FALL]) if lag else 1.0
    vmode = int(options[O_VMODE])
    v0, v1, rint = options[O_V0], options[O_V1], options[O_RINT]
    voltage = v0
    current = 0.0
    tmax_now = np.zeros(n_units)
    act = np.zeros(n_act)
    demand = np.zeros(4)
    force = np.zeros(3)
    moment = np.zeros(3)
    thrust = np.zeros(n_units)
    meas = np.zeros(N_CHANNELS)
    last = np.zeros(N_CHANNELS)
    true = np.zeros(N_CHANNELS)
    k1 = np.zeros(9)
    k2 = np.zeros(9)
    k3 = np.zeros(9)
    k4 = np.zeros(9)
    tmp = np.zeros(9)
    b1 = np.zeros(2)
    b2 = np.zeros(2)
    b3 = np.zeros(2)
    b4 = np.zeros(2)
    btmp = np.zeros(2)
    effort = 0.0
    cmd_noise = 0.0
    sat_steps = 0
    stable = 1
    steps = n
    euler = (0.0, 0.0, 0.0)
    for k in range(n):
        # ---------------------------------------------------------------- true outputs
        if one_axis:
            true[:] = 0.0
            true[axis] = a1[0]
            true[3 + axis] = a1[1]
            true[6] = -s[7]
            true[7] = s[8]
        else:
            if k == 0:
                euler = quat_to_euler(s[0], s[1], s[2], s[3])
            true[0], true[1], true[2] = euler[0], euler[1], euler[2]
            true[3], true[4], true[5] = s[4], s[5], s[6]
            true[6] = -s[7]
            true[7] = s[8]
        # ------------------------------------------------------------------- sensors
        for c in range(N_CHANNELS):
            last[c] = meas[c]
            meas[c] = true[c] + noise_sd[c] * noise[k, c]
        for c in range(3):
            gyro[c] = meas[3 + c] if first else gyro[c] + alpha_g * (meas[3 + c] - gyro[c])
            meas[3 + c] = gyro[c]
        use = meas
        if options[O_DELAY] > 0.0 and not first:
            use = last
        # ---------------------------------------------------------------- controller
        saved_integ[:] = integ
        for lp in range(4):
            demand[lp] = 0.0
            if not active[lp]:
                continue
            g0 = lp * N_GAIN
            if lp < 3:
                if inner_only:
                    sp = reference[k, lp]
                else:
                    sp = gains[g0 + G_OUTER] * _wrap(reference[k, lp] - use[lp])
                lim = options[O_RATE_SP_LIM]
                y = use[3 + lp]
            else:
                if inner_only:
                    sp = -reference[k, 3]  # climb rate up -> NED vertical speed
                else:
                    sp = -gains[g0 + G_OUTER] * (reference[k, 3] - use[6])
                lim = options[O_VZ_SP_LIM]
                y = use[7]
            sp = min(max(sp, -lim), lim)
            err = sp - y
            ilim = gains[g0 + G_ILIM]
            integ[lp] = min(max(integ[lp] + gains[g0 + G_I] * err * dt, -ilim), ilim)
            if first:
                prev_y[lp] = y
            dfilt[lp] += alpha_d[lp] * (-(y - prev_y[lp]) / dt - dfilt[lp])
            prev_y[lp] = y
            u = gains[g0 + G_P] * err + integ[lp] + gains[g0 + G_D] * dfilt[lp] \
                + gains[g0 + G_FF] * sp
            olim = gains[g0 + G_OLIM]
            demand[lp] = min(max(u, -olim), olim)
        first = False
        if active[3]:
            tilt = 1.0
            if plant == FULL:
                tilt = max(np.cos(use[0]) * np.cos(use[1]), 0.5)
            demand[3] = (hover_thrust - demand[3]) / tilt
        else:
            demand[3] = hover_thrust
        # -------------------------------------------------------------------- mixer
        if open_loop:
            sat = 0
            for m in range(n_motors):
                d_cmd[m] = duty_in[k, m]
        else:
            sat = mix(pinv, act_unit, act_torque, umotors, ucoax, volts, tmax, single_tab,
                      coax_tab, qrange, coax_base, demand, voltage, tmax_now, act, thrust, d_cmd)
        if sat:
            integ[:] = saved_integ  # anti-windup: no integration while saturated
            sat_steps += 1
        for m in range(n_motors):
            d_cmd[m] = min(max(d_cmd[m], 0.0), 1.0)
            effort += d_cmd[m] * d_cmd[m]
            if k > 0:
                cmd_noise += (d_cmd[m] - d_prev[m]) ** 2
            d_prev[m] = d_cmd[m]
        # ---------------------------------------------------------------- recording
        if record_full:
            for c in range(N_CHANNELS):
                rec_meas[k, c] = use[c]
            for m in range(n_motors):
                rec_duty[k, m] = d_cmd[m]
            rec_volt[k] = voltage
            rec_sat[k] = sat
        if record_true:
            for c in range(N_CHANNELS):
                rec_true[k, c] = true[c]
        # ------------------------------------------------------------------ physics
        if k == 0:
            d_act[:] = d_cmd  # the run starts with the motors at their first command (hover)
        for sub in range(nsub):
            for m in range(n_motors):
                if lag:
                    kk = k_rise if d_cmd[m] > d_act[m] else k_fall
                    d_act[m] += (d_cmd[m] - d_act[m]) * kk
                else:
                    d_act[m] = d_cmd[m]
            if vmode == 1:
                voltage = v0 - rint * current
            elif vmode == 2:
                voltage = v0 + (v1 - v0) * min((k * nsub + sub) * h / options[O_DURATION], 1.0)
            else:
                voltage = v0
            if sub == 0 or lag or vmode != 0:
                force[:] = 0.0
                moment[:] = 0.0
                current = 0.0
                for j in range(n_units):
                    du = d_act[umotors[j, 0]]
                    dl = d_act[umotors[j, 1]] if ucoax[j] == 1 else 0.0
                    t, q, i_a = unit_forces_at(uparams, uoff[j], du, dl, voltage)
                    if record_full and sub == 0:
                        rec_thrust[k, j] = t
                    current += i_a
                    ax, ay, az = uaxis[j, 0], uaxis[j, 1], uaxis[j, 2]
                    rx, ry, rz = arm[j, 0], arm[j, 1], arm[j, 2]
                    force[0] += t * ax
                    force[1] += t * ay
                    force[2] += t * az
                    sq = uspin[j] * q
                    moment[0] += t * (ry * az - rz * ay) + sq * ax
                    moment[1] += t * (rz * ax - rx * az) + sq * ay
                    moment[2] += t * (rx * ay - ry * ax) + sq * az
            if plant == FULL:
                full_derivative(s, force, moment, inertia, inertia_inv, mass, k1)
                for i in range(9):
                    tmp[i] = s[i] + 0.5 * h * k1[i]
                full_derivative(tmp, force, moment, inertia, inertia_inv, mass, k2)
                for i in range(9):
                    tmp[i] = s[i] + 0.5 * h * k2[i]
                full_derivative(tmp, force, moment, inertia, inertia_inv, mass, k3)
                for i in range(9):
                    tmp[i] = s[i] + h * k3[i]
                full_derivative(tmp, force, moment, inertia, inertia_inv, mass, k4)
                for i in range(9):
                    s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if sub == nsub - 1:  # RK4 keeps |q| to ~1e-12 per sub-step: once a period
                    nq = 1.0 / np.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2 + s[3] ** 2)
                    for i in range(4):
                        s[i] *= nq
            elif plant == VERTICAL:
                acc = G0 + force[2] / mass
                s[7] += h * s[8] + 0.5 * h * h * acc
                s[8] += h * acc
            else:
                mom = moment[axis]
                axis_derivative(a1, mom, inertia_axis, stand, b1)
                btmp[0], btmp[1] = a1[0] + 0.5 * h * b1[0], a1[1] + 0.5 * h * b1[1]
                axis_derivative(btmp, mom, inertia_axis, stand, b2)
                btmp[0], btmp[1] = a1[0] + 0.5 * h * b2[0], a1[1] + 0.5 * h * b2[1]
                axis_derivative(btmp, mom, inertia_axis, stand, b3)
                btmp[0], btmp[1] = a1[0] + h * b3[0], a1[1] + h * b3[1]
                axis_derivative(btmp, mom, inertia_axis, stand, b4)
                a1[0] += h / 6.0 * (b1[0] + 2.0 * b2[0] + 2.0 * b3[0] + b4[0])
                a1[1] += h / 6.0 * (b1[1] + 2.0 * b2[1] + 2.0 * b3[1] + b4[1])
        # -------------------------------------------------------------- divergence
        bad = False
        if one_axis:
            bad = not (abs(a1[1]) < options[O_RATE_LIM]) or (
                axis != 2 and not (abs(a1[0]) < options[O_ANGLE_LIM]))
        else:
            # also the next step's true attitude (the vertical plant stays level)
            euler = quat_to_euler(s[0], s[1], s[2], s[3])
            bad = not (abs(euler[0]) < options[O_ANGLE_LIM]
                       and abs(euler[1]) < options[O_ANGLE_LIM])
            for i in range(4, 7):
                bad = bad or not (abs(s[i]) < options[O_RATE_LIM])
        bad = bad or not (abs(s[8]) < 100.0)
        if bad:
            stable = 0
            steps = k + 1
            break
    return steps, stable, effort, cmd_noise, sat_steps


@njit(cache=True, parallel=True, error_model="numpy")
def run_batch(plant_arrays, gains, options, reference, noise, noise_sd, state0, rec_true,
              steps, stable, effort, cmd_noise, sat_steps):
    """`run` for every row of `gains` (candidates) in parallel; records true outputs only."""
    empty2 = np.zeros((0, 0))
    empty1 = np.zeros(0)
    empty_i = np.zeros(0, dtype=np.int8)
    for c in prange(gains.shape[0]):
        r = run(plant_arrays, gains[c], options, reference, noise, noise_sd, state0, empty2,
                empty2, rec_true[c], empty2, empty2, empty1, empty_i)
        steps[c], stable[c], effort[c], cmd_noise[c], sat_steps[c] = r


@njit(cache=True, parallel=True, error_model="numpy")
def run_variations(plant_arrays, gains, options, reference, noise, noise_sd, state0, rec_true,
                   steps, stable, effort, cmd_noise, sat_steps):
    """Every candidate (rows of `gains`) on every plant variation (rows of `options`, with
    their own `noise` draws) in one parallel call; outputs are (candidates, variations, ...)."""
    empty2 = np.zeros((0, 0))
    empty1 = np.zeros(0)
    empty_i = np.zeros(0, dtype=np.int8)
    nc, nv = gains.shape[0], options.shape[0]
    for job in prange(nc * nv):
        c, v = job // nv, job % nv
        r = run(plant_arrays, gains[c], options[v], reference, noise[v], noise_sd, state0,
                empty2, empty2, rec_true[c, v], empty2, empty2, empty1, empty_i)
        steps[c, v], stable[c, v], effort[c, v], cmd_noise[c, v], sat_steps[c, v] = r
