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

from rotortune.control import ardupilot, attitude, px4
from rotortune.control.mixer import mix
from rotortune.propulsion.compiled import reduce_at_voltage, unit_forces_at, unit_forces_reduced
from rotortune.core.units import G0
from rotortune.control.layout import (F0, F_ACC_LIM, F_BAT_MAX, F_BAT_MIN, F_CURVE, F_FLTE, F_FLTT,
                                      F_GYRO_HZ, F_HOVER, F_RATE_MAX, F_SPIN_MAX, F_SPIN_MIN,
                                      F_STRUCTURE, F_THR_MAX, F_THR_MIN, F_THR_MIX, F_VZ_DOWN,
                                      F_VZ_UP, F_YAW_HEADROOM, F_YAW_WEIGHT, G_MID, G_CUTOFF, G_D,
                                      G_FF, G_I, G_ILIM, G_OLIM, G_OUTER, G_P, N_GAIN)
from rotortune.dynamics.layout import (O_ANGLE_LIM, O_COULOMB, O_DELAY, O_DT, O_DURATION, O_FALL,
                                       O_GYRO_HZ, O_LAG, O_PIVOT_X, O_INERTIA_SCALE, O_INNER_ONLY,
                                       O_MASS_SCALE, O_PLANT, O_RATE_LIM, O_RATE_SP_LIM, O_RINT,
                                       O_RISE, O_STAND_I, O_SUBSTEPS, O_V0, O_V1, O_VISCOUS,
                                       O_VMODE, O_VZ_SP_LIM)

_FAST = {"contract", "arcp", "reassoc", "afn"}  # never nnan/ninf: divergence checks need NaN
N_CHANNELS = 8  # roll, pitch, yaw [rad], p, q, r [rad/s], altitude [m, up], vz [m/s, NED]
N_NOISE = 9     # the channels and the vertical acceleration [m/s², up] (ArduPilot's accel loop)
FULL = 6
VERTICAL = 3
PX4 = 1
ARDUPILOT = 2
_I_FACTOR_RATE = np.deg2rad(400.0)  # PX4 RateControl: the integrator fades at large errors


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
def sqrt_controller(error, p, limit, dt):
    """ArduPilot's angle-to-rate law: P near zero error, sqrt(2 a e) beyond, never more
    than the whole error in one period (AP_Math control.cpp)."""
    if limit <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = np.sign(error) * np.sqrt(2.0 * limit * abs(error))
    else:
        linear = limit / (p * p)
        if error > linear:
            rate = np.sqrt(2.0 * limit * (error - 0.5 * linear))
        elif error < -linear:
            rate = -np.sqrt(2.0 * limit * (-error - 0.5 * linear))
        else:
            rate = error * p
    return min(max(rate, -abs(error) / dt), abs(error) / dt)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _alpha(dt, cutoff_hz):
    """First-order low-pass coefficient; 1 (no filter) for a cutoff of 0."""
    return dt / (dt + 1.0 / (2.0 * np.pi * cutoff_hz)) if cutoff_hz > 0.0 else 1.0


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def butterworth2(dt, cutoff_hz, c):
    """Coefficients (b0, b1, b2, a1, a2) of PX4's LowPassFilter2p into `c`; pass-through
    for a cutoff of 0 or above the Nyquist frequency."""
    if cutoff_hz <= 0.0 or cutoff_hz >= 0.5 / dt:
        c[0], c[1], c[2], c[3], c[4] = 1.0, 0.0, 0.0, 0.0, 0.0
        return
    ohm = np.tan(np.pi * cutoff_hz * dt)
    k = 1.0 + 2.0 * np.cos(np.pi / 4.0) * ohm + ohm * ohm
    c[0] = ohm * ohm / k
    c[1] = 2.0 * c[0]
    c[2] = c[0]
    c[3] = 2.0 * (ohm * ohm - 1.0) / k
    c[4] = (1.0 - 2.0 * np.cos(np.pi / 4.0) * ohm + ohm * ohm) / k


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
        coax, qrange, coax_base, hover_thrust, n_motors, px4_mix, px4_alloc, ap_factors)
        from `CompiledVehicle`.
    gains : (N_GAINS,) the loops' gains and the structure's block (`dynamics.compile`);
    options : (N_OPTIONS,) ; reference : (n, 4) roll, pitch, yaw [rad], altitude [m up] ;
    noise : (n, N_NOISE) standard normal draws ; noise_sd : (N_NOISE,)
    state0 : (9,) full-plant state [qw, qx, qy, qz, p, q, r, z, vz]; one-axis plants use the
        axis' Euler angle (from the quaternion) and rate.
    duty_in : (n, motors) duties for an open-loop run (controller and mixer bypassed), or
        0 rows for the closed loop.
    rec_* : output arrays with n rows, or 0 rows not to record them.
    """
    (mass, inertia, inertia_inv, uparams, uoff, umotors, ucoax, uarm, uaxis, uspin, pinv,
     act_unit, act_torque, volts, tmax, single_tab, coax_tab, qrange, coax_base, hover_thrust,
     n_motors, px4_mix, px4_alloc, ap_factors) = plant_arrays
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
    fw = gains[F0:]
    structure = int(fw[F_STRUCTURE])
    gyro_hz = fw[F_GYRO_HZ] if structure != 0 and fw[F_GYRO_HZ] > 0.0 else options[O_GYRO_HZ]
    alpha_g = _alpha(dt, gyro_hz)
    # the firmwares low-pass the gyro with a second-order Butterworth (LowPassFilter2p)
    gyro_biquad = structure != 0 and gyro_hz > 0.0
    gc = np.zeros(5)
    butterworth2(dt, gyro_hz, gc)
    g1 = np.zeros(3)
    g2 = np.zeros(3)
    alpha_d = np.ones(4)
    alpha_t = np.ones(4)     # ArduPilot AC_PID target and error filters
    alpha_e = np.ones(4)
    biquad = np.zeros((4, 5))  # PX4's D-term low-pass (IMU_DGYRO_CUTOFF)
    bq1 = np.zeros(4)
    bq2 = np.zeros(4)
    target = np.zeros(4)
    err_f = np.zeros(4)
    rate_lim = np.full(3, options[O_RATE_SP_LIM])
    acc_lim = np.zeros(3)
    for k in range(4):
        alpha_d[k] = _alpha(dt, gains[k * N_GAIN + G_CUTOFF])
        butterworth2(dt, gains[k * N_GAIN + G_CUTOFF], biquad[k])
        if structure == ARDUPILOT:
            alpha_t[k] = _alpha(dt, fw[F_FLTT + k])
            alpha_e[k] = _alpha(dt, fw[F_FLTE + k])
    if structure != 0:
        for k in range(3):
            if fw[F_RATE_MAX + k] > 0.0:
                rate_lim[k] = fw[F_RATE_MAX + k]
            acc_lim[k] = fw[F_ACC_LIM + k]
    quaternion_attitude = structure != 0 and plant == FULL and not inner_only
    att_rates = np.zeros(3)
    att_err = np.zeros(3)
    # ArduPilot limits the heading error to what the yaw P turns at 120 deg/s
    p_yaw = gains[2 * N_GAIN + G_OUTER]
    ap_yaw_limit = np.deg2rad(120.0) / p_yaw if structure == ARDUPILOT and p_yaw > 0.0 else 0.0
    yaw_w = min(max(fw[F_YAW_WEIGHT], 1e-4), 1.0)
    vz_up = fw[F_VZ_UP] if structure != 0 and fw[F_VZ_UP] > 0.0 else options[O_VZ_SP_LIM]
    vz_down = fw[F_VZ_DOWN] if structure != 0 and fw[F_VZ_DOWN] > 0.0 else options[O_VZ_SP_LIM]
    # saturation seen by the previous step's allocation: +1 / -1 per loop (anti-windup)
    limited = np.zeros(4)
    unallocated = np.zeros(4)
    control = np.zeros(4)
    out = np.zeros(n_motors)
    acc_up = 0.0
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
    # constant battery voltage: the unit models' voltage terms evaluated once for the run
    fixed_v = vmode == 0
    reduced = reduce_at_voltage(uparams, uoff, v0 if fixed_v else 0.0)
    tmax_now = np.zeros(n_units)
    act = np.zeros(n_act)
    demand = np.zeros(4)
    force = np.zeros(3)
    moment = np.zeros(3)
    thrust = np.zeros(n_units)
    meas = np.zeros(N_CHANNELS)
    last = np.zeros(N_CHANNELS)
    use = np.zeros(N_CHANNELS)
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
            x = meas[3 + c]
            if gyro_biquad:  # PX4/ArduPilot LowPassFilter2p, reset to the first sample
                if first:
                    g1[c] = g2[c] = x / (gc[0] + gc[1] + gc[2])
                d0 = x - g1[c] * gc[3] - g2[c] * gc[4]
                gyro[c] = d0 * gc[0] + g1[c] * gc[1] + g2[c] * gc[2]
                g2[c] = g1[c]
                g1[c] = d0
            else:
                gyro[c] = x if first else gyro[c] + alpha_g * (x - gyro[c])
            meas[3 + c] = gyro[c]
        acc_meas = acc_up + noise_sd[8] * noise[k, 8]
        # the values the controller uses (copied: an aliased array is reference-counted)
        delayed = options[O_DELAY] > 0.0 and not first
        for c in range(N_CHANNELS):
            use[c] = last[c] if delayed else meas[c]
        # ---------------------------------------------------------------- controller
        saved_integ[:] = integ
        if quaternion_attitude:  # the firmware's attitude law on all three axes at once
            qm = attitude.euler_quaternion(use[0], use[1], use[2])
            qd = attitude.euler_quaternion(reference[k, 0], reference[k, 1], reference[k, 2])
            if structure == PX4:
                attitude.px4_rates(qm[0], qm[1], qm[2], qm[3], qd[0], qd[1], qd[2], qd[3],
                                   gains[G_OUTER], gains[N_GAIN + G_OUTER],
                                   gains[2 * N_GAIN + G_OUTER], fw[F_YAW_WEIGHT], att_rates)
            else:
                attitude.ardupilot_error(qm[0], qm[1], qm[2], qm[3], qd[0], qd[1], qd[2],
                                         qd[3], ap_yaw_limit, att_err)
        for lp in range(4):
            demand[lp] = 0.0
            if not active[lp]:
                continue
            g0 = lp * N_GAIN
            if lp < 3:
                if inner_only:
                    sp = reference[k, lp]
                else:
                    e_angle = _wrap(reference[k, lp] - use[lp])
                    if structure == ARDUPILOT:
                        if quaternion_attitude:
                            e_angle = att_err[lp]
                        elif lp == 2 and ap_yaw_limit > 0.0:
                            e_angle = min(max(e_angle, -ap_yaw_limit), ap_yaw_limit)
                        sp = sqrt_controller(e_angle, gains[g0 + G_OUTER], acc_lim[lp], dt)
                    elif quaternion_attitude:
                        sp = att_rates[lp]
                    elif structure == PX4:  # the same law with one axis moving
                        w = yaw_w if lp == 2 else 1.0
                        sp = gains[g0 + G_OUTER] / w * 2.0 * np.sin(0.5 * w * e_angle)
                    else:
                        sp = gains[g0 + G_OUTER] * e_angle
                sp = min(max(sp, -rate_lim[lp]), rate_lim[lp])
                y = use[3 + lp]
            else:
                if inner_only:
                    sp = -reference[k, 3]  # climb rate up -> NED vertical speed
                else:
                    sp = -gains[g0 + G_OUTER] * (reference[k, 3] - use[6])
                sp = min(max(sp, -vz_up), vz_down)
                y = use[7]
                if structure == ARDUPILOT:  # velocity P -> acceleration target, both up
                    sp = gains[g0 + G_MID] * (y - sp)
                    y = acc_meas
            ilim = gains[g0 + G_ILIM]
            if first:
                prev_y[lp] = y
            if structure == ARDUPILOT:  # AC_PID: filtered target and error, D on the error
                if first:
                    target[lp] = sp
                    err_f[lp] = sp - y
                    dfilt[lp] = 0.0
                else:
                    last_err = err_f[lp]
                    target[lp] += alpha_t[lp] * (sp - target[lp])
                    err_f[lp] += alpha_e[lp] * ((target[lp] - y) - err_f[lp])
                    dfilt[lp] += alpha_d[lp] * ((err_f[lp] - last_err) / dt - dfilt[lp])
                e = err_f[lp]
                if gains[g0 + G_I] == 0.0:
                    integ[lp] = 0.0
                elif limited[lp] == 0.0 or integ[lp] * e < 0.0:
                    integ[lp] = min(max(integ[lp] + gains[g0 + G_I] * e * dt, -ilim), ilim)
                u = gains[g0 + G_P] * e + integ[lp] + gains[g0 + G_D] * dfilt[lp] \
                    + gains[g0 + G_FF] * target[lp]
            else:
                err = sp - y
                rate_dot = -(y - prev_y[lp]) / dt
                prev_y[lp] = y
                if structure == PX4:  # RateControl: output first, then the integrator
                    c = biquad[lp]
                    d0 = rate_dot - bq1[lp] * c[3] - bq2[lp] * c[4]
                    dterm = d0 * c[0] + bq1[lp] * c[1] + bq2[lp] * c[2]
                    bq2[lp] = bq1[lp]
                    bq1[lp] = d0
                    u = gains[g0 + G_P] * err + integ[lp] + gains[g0 + G_D] * dterm \
                        + gains[g0 + G_FF] * sp
                    factor = 1.0
                    if lp < 3:
                        if limited[lp] > 0.0:
                            err = min(err, 0.0)
                        elif limited[lp] < 0.0:
                            err = max(err, 0.0)
                        factor = max(0.0, 1.0 - (err / _I_FACTOR_RATE) ** 2)
                    elif limited[lp] * err > 0.0:  # NED: collective at a limit
                        err = 0.0
                    integ[lp] = min(max(integ[lp] + factor * gains[g0 + G_I] * err * dt,
                                        -ilim), ilim)
                else:
                    integ[lp] = min(max(integ[lp] + gains[g0 + G_I] * err * dt, -ilim), ilim)
                    dfilt[lp] += alpha_d[lp] * (rate_dot - dfilt[lp])
                    u = gains[g0 + G_P] * err + integ[lp] + gains[g0 + G_D] * dfilt[lp] \
                        + gains[g0 + G_FF] * sp
            olim = gains[g0 + G_OLIM]
            demand[lp] = min(max(u, -olim), olim)
        first = False
        tilt = 1.0
        if plant == FULL:
            tilt = np.cos(use[0]) * np.cos(use[1])
        # -------------------------------------------------------------------- mixer
        if open_loop:
            sat = 0
            for m in range(n_motors):
                d_cmd[m] = duty_in[k, m]
        elif structure == 0:
            if active[3]:
                demand[3] = (hover_thrust - demand[3]) / max(tilt, 0.5)
            else:
                demand[3] = hover_thrust
            sat = mix(pinv, act_unit, act_torque, umotors, ucoax, volts, tmax, single_tab,
                      coax_tab, qrange, coax_base, demand, voltage, tmax_now, act, thrust, d_cmd)
            if sat:
                integ[:] = saved_integ  # anti-windup: no integration while saturated
        elif structure == PX4:
            hover = fw[F_HOVER]
            # PositionControl: acceleration -> NED thrust, hover thrust giving 1 g, on the body
            collective = -hover
            if active[3]:
                collective = (demand[3] * hover / G0 - hover) / max(tilt, 0.1)
            collective = max(min(collective, -fw[F_THR_MIN]), -fw[F_THR_MAX])
            control[0], control[1], control[2], control[3] = demand[0], demand[1], demand[2], collective
            sat = px4.allocate(px4_mix, px4_alloc, control, out, unallocated)
            for a in range(3):
                limited[a] = 1.0 if unallocated[a] > 1e-6 else (-1.0 if unallocated[a] < -1e-6 else 0.0)
            # collective at its limit: block integration that pushes further (NED errors)
            limited[3] = 1.0 if collective >= -fw[F_THR_MIN] else (
                -1.0 if collective <= -fw[F_THR_MAX] else 0.0)
            for m in range(n_motors):
                d_cmd[m] = px4.command_for_thrust(out[m], fw[F_CURVE])
        else:
            hover = fw[F_HOVER]
            throttle = hover + demand[3] if active[3] else hover
            if plant == FULL:  # AC_AttitudeControl angle boost
                throttle *= min(max(10.0 * tilt, 0.0), 1.0) / min(max(tilt, 0.1), 1.0)
            batt = 1.0
            if fw[F_BAT_MAX] > 0.0:
                batt = min(max((voltage + rint * current) / fw[F_BAT_MAX],
                               fw[F_BAT_MIN] / fw[F_BAT_MAX]), 1.0)
            comp = 1.0 / ardupilot.lift_max(fw[F_CURVE], batt)
            avg_max = max(throttle, throttle * (1.0 - fw[F_THR_MIX]) + hover * fw[F_THR_MIX])
            sat = ardupilot.mix(ap_factors, demand[0], demand[1], demand[2], throttle, avg_max,
                                comp, fw[F_YAW_HEADROOM], out, limited)
            for m in range(n_motors):
                d_cmd[m] = ardupilot.actuator_for_thrust(out[m], fw[F_CURVE], batt,
                                                         fw[F_SPIN_MIN], fw[F_SPIN_MAX])
        if sat:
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
                    t = np.nan
                    if fixed_v:
                        t, q, i_a = unit_forces_reduced(reduced, j, du, dl)
                    if t != t:  # varying voltage, or the reduced form defers (NaN)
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
        # accelerometer (vertical, up) for the next step's ArduPilot acceleration loop
        if plant == FULL:
            acc_up = -(G0 + (2.0 * (s[1] * s[3] - s[0] * s[2]) * force[0]
                             + 2.0 * (s[2] * s[3] + s[0] * s[1]) * force[1]
                             + (1.0 - 2.0 * (s[1] * s[1] + s[2] * s[2])) * force[2]) / mass)
        elif plant == VERTICAL:
            acc_up = -(G0 + force[2] / mass)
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
