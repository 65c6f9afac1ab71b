"""ArduCopter's output path in the compiled loop: the matrix mixer and thrust linearisation.

``AP_MotorsMatrix::output_armed_stabilizing``: roll and pitch first, yaw within the room the
motors have left (at least ``MOT_YAW_HEADROOM``), everything scaled down when the range is
exceeded, throttle adjusted last; then ``MOT_THST_EXPO`` linearisation with battery
compensation and ``MOT_SPIN_MIN/MAX`` (``AP_Motors_Thrust_Linearization``). The motor
factors come from `rotortune.firmware.ardupilot`; its Python thrust curve is the test oracle
of `actuator_for_thrust`.

`mix` is inlined into the kernel (``inline="always"``), so no call that takes arrays is left
there; its arithmetic is in scalar helpers. They set no fastmath option of their own, so numba
compiles each with the flags of the first function that calls it (its flag inheritance) and
keeps that version: compiled through the kernel they carry its ``contract`` flag and LLVM
fuses a product and a sum (``_roll_pitch``, ``_with_yaw``, ``_output``) into one multiply-add,
compiled from Python they do not. The kernel's mixer and `mix` called on its own therefore
agree to about 1 ulp, not always to the bit (tests/dynamics/test_firmware_paths.py).
"""
from __future__ import annotations

import numpy as np
from numba import njit

# the columns of the motor factors and the entries of the limit flags
ROLL, PITCH, YAW, THROTTLE = 0, 1, 2, 3


@njit(cache=True, error_model="numpy")
def lift_max(expo, batt):
    """Thrust at full throttle at battery ratio `batt` = V / MOT_BAT_VOLT_MAX."""
    return batt * (1.0 - expo) + expo * batt * batt


@njit(cache=True, error_model="numpy")
def actuator_for_thrust(thrust, expo, batt, spin_min, spin_max):
    """Actuator output (0..1 of the PWM range) for a normalised motor thrust (0..1)."""
    thrust = min(max(thrust, 0.0), 1.0)
    scale = 1.0 / batt
    lm = lift_max(expo, batt)
    expo = min(max(expo, -1.0), 1.0)
    if expo == 0.0:
        ratio = lm * thrust * scale
    else:
        ratio = ((expo - 1.0) + np.sqrt((1.0 - expo) ** 2 + 4.0 * expo * lm * thrust)) \
            / (2.0 * expo) * scale
    ratio = min(max(ratio, 0.0), 1.0)
    return spin_min + (spin_max - spin_min) * ratio


@njit(cache=True, error_model="numpy")
def _compensated(roll, pitch, yaw, throttle, throttle_avg_max, compensation):
    """The demands times the battery compensation."""
    return (roll * compensation, pitch * compensation, yaw * compensation,
            throttle * compensation, throttle_avg_max * compensation)


@njit(cache=True, error_model="numpy")
def _roll_pitch(roll, f_roll, pitch, f_pitch):
    return roll * f_roll + pitch * f_pitch


@njit(cache=True, error_model="numpy")
def _yaw_allowed(allowed, best, rp_out, yaw, f_yaw):
    """The yaw one motor leaves room for at the best throttle, if it yaws at all."""
    if f_yaw != 0.0:
        rp = best + rp_out
        room = 1.0 - rp if yaw * f_yaw > 0.0 else rp
        allowed = min(allowed, max(room, 0.0) / abs(f_yaw))
    return allowed


@njit(cache=True, error_model="numpy")
def _with_yaw(rp_out, yaw, f_yaw):
    return rp_out + yaw * f_yaw


@njit(cache=True, error_model="numpy")
def _scale_and_level(low, high, avg_max, thr):
    """(scale of the roll, pitch, yaw outputs, throttle level, roll/pitch/yaw limited,
    throttle at its upper limit) from the outputs' range [low, high]."""
    scale = 1.0
    if high - low > 1.0:
        scale = 1.0 / (high - low)
    if avg_max + low < 0.0:
        scale = min(scale, -avg_max / low)
    high *= scale
    low *= scale
    best = -low
    adj = thr - best
    attitude_limited = False
    throttle_upper = False
    if scale < 1.0:
        attitude_limited = True
        throttle_upper = adj > 0.0
        adj = 0.0
    elif adj < 0.0:
        adj = 0.0
    elif adj > 1.0 - (best + high):
        adj = 1.0 - (best + high)
        throttle_upper = True
    return scale, best + adj, attitude_limited, throttle_upper


@njit(cache=True, error_model="numpy")
def _output(level, f_throttle, scale, rpy_out):
    return level * f_throttle + scale * rpy_out


@njit(cache=True, error_model="numpy", inline="always")
def mix(factors, roll, pitch, yaw, throttle, throttle_avg_max, compensation, yaw_headroom,
        out, limits):
    """Motor thrusts from roll, pitch, yaw (normalised) and throttle (0..1).

    Parameters
    ----------
    factors : (n, 4) roll, pitch, yaw, throttle factors (normalised as ArduPilot does)
    roll, pitch, yaw : normalised demands
    throttle, throttle_avg_max : throttle and the highest average throttle allowed (0..1)
    compensation : battery compensation gain 1 / lift_max
    yaw_headroom : the yaw always allowed (MOT_YAW_HEADROOM / 1000)
    out : (n,) out, the motor thrusts
    limits : (4,) out, 1 where roll, pitch, yaw, throttle (upper) hit a limit; throttle lower
        is limits[3] = -1

    Returns
    -------
    bool
        True when any limit was hit.

    Examples
    --------
    AP_MotorsMatrix's quad X (factors normalised to 0.5): a small roll demand, then roll and
    pitch wider than the range (scaled to fit, all three axes flagged).

    >>> f = np.array([[-0.5, 0.5, 0.5, 1.0], [0.5, -0.5, 0.5, 1.0],
    ...               [0.5, 0.5, -0.5, 1.0], [-0.5, -0.5, -0.5, 1.0]])
    >>> out, limits = np.zeros(4), np.zeros(4)
    >>> mix(f, 0.1, 0.0, 0.0, 0.4, 0.45, 1.0, 0.2, out, limits), out.round(3).tolist()
    (False, [0.35, 0.45, 0.45, 0.35])
    >>> mix(f, 1.5, 1.5, 0.0, 0.5, 0.5, 1.0, 0.2, out, limits), limits.tolist()
    (True, [1.0, 1.0, 1.0, 0.0])
    """
    n = factors.shape[0]
    limits[:] = 0.0
    roll, pitch, yaw, thr, avg_max = _compensated(roll, pitch, yaw, throttle,
                                                  throttle_avg_max, compensation)
    thr_max = 1.0  # no current limit or thrust boost
    if thr <= 0.0:
        thr = 0.0
        limits[THROTTLE] = -1.0
    if thr >= thr_max:
        thr = thr_max
        limits[THROTTLE] = 1.0
    avg_max = min(max(avg_max, thr), thr_max)
    best = min(0.5, avg_max)
    yaw_allowed = 1.0
    for i in range(n):
        out[i] = _roll_pitch(roll, factors[i, ROLL], pitch, factors[i, PITCH])
        yaw_allowed = _yaw_allowed(yaw_allowed, best, out[i], yaw, factors[i, YAW])
    yaw_allowed = max(yaw_allowed, yaw_headroom)
    if abs(yaw) > yaw_allowed:
        yaw = min(max(yaw, -yaw_allowed), yaw_allowed)
        limits[YAW] = 1.0
    low = 1.0
    high = -1.0
    for i in range(n):
        out[i] = _with_yaw(out[i], yaw, factors[i, YAW])
        low = min(low, out[i])
        high = max(high, out[i])
    scale, level, attitude_limited, throttle_upper = _scale_and_level(low, high, avg_max, thr)
    if attitude_limited:
        limits[ROLL] = limits[PITCH] = limits[YAW] = 1.0
    if throttle_upper:
        limits[THROTTLE] = 1.0
    for i in range(n):
        out[i] = _output(level, factors[i, THROTTLE], scale, out[i])
    return limits[ROLL] + limits[PITCH] + limits[YAW] + abs(limits[THROTTLE]) > 0.0
