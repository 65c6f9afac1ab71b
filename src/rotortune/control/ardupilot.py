"""ArduCopter's output path in the compiled loop: the matrix mixer and thrust linearisation.

``AP_MotorsMatrix::output_armed_stabilizing``: roll and pitch first, yaw within the room the
motors have left (at least ``MOT_YAW_HEADROOM``), everything scaled down when the range is
exceeded, throttle adjusted last; then ``MOT_THST_EXPO`` linearisation with battery
compensation and ``MOT_SPIN_MIN/MAX`` (``AP_Motors_Thrust_Linearization``). The motor
factors come from `rotortune.firmware.ardupilot`; its Python thrust curve is the test oracle
of `actuator_for_thrust`.
"""
from __future__ import annotations

import numpy as np
from numba import njit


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
def mix(factors, roll, pitch, yaw, throttle, throttle_avg_max, compensation, yaw_headroom,
        out, limits):
    """Motor thrusts `out` (n,) from roll, pitch, yaw (normalised) and throttle (0..1).

    factors : (n, 4) roll, pitch, yaw, throttle factors (normalised as ArduPilot does)
    compensation : battery compensation gain 1 / lift_max
    limits : (4,) out, 1 where roll, pitch, yaw, throttle (upper) hit a limit; throttle lower
        is limits[3] = -1
    Returns True when any limit was hit.
    """
    n = factors.shape[0]
    limits[:] = 0.0
    roll *= compensation
    pitch *= compensation
    yaw *= compensation
    thr = throttle * compensation
    avg_max = throttle_avg_max * compensation
    thr_max = 1.0  # no current limit or thrust boost
    if thr <= 0.0:
        thr = 0.0
        limits[3] = -1.0
    if thr >= thr_max:
        thr = thr_max
        limits[3] = 1.0
    avg_max = min(max(avg_max, thr), thr_max)
    best = min(0.5, avg_max)
    yaw_allowed = 1.0
    for i in range(n):
        out[i] = roll * factors[i, 0] + pitch * factors[i, 1]
        if factors[i, 2] != 0.0:
            rp = best + out[i]
            room = 1.0 - rp if yaw * factors[i, 2] > 0.0 else rp
            yaw_allowed = min(yaw_allowed, max(room, 0.0) / abs(factors[i, 2]))
    yaw_allowed = max(yaw_allowed, yaw_headroom)
    if abs(yaw) > yaw_allowed:
        yaw = min(max(yaw, -yaw_allowed), yaw_allowed)
        limits[2] = 1.0
    low = 1.0
    high = -1.0
    for i in range(n):
        out[i] += yaw * factors[i, 2]
        low = min(low, out[i])
        high = max(high, out[i])
    scale = 1.0
    if high - low > 1.0:
        scale = 1.0 / (high - low)
    if avg_max + low < 0.0:
        scale = min(scale, -avg_max / low)
    high *= scale
    low *= scale
    best = -low
    adj = thr - best
    if scale < 1.0:
        limits[0] = limits[1] = limits[2] = 1.0
        if adj > 0.0:
            limits[3] = 1.0
        adj = 0.0
    elif adj < 0.0:
        adj = 0.0
    elif adj > 1.0 - (best + high):
        adj = 1.0 - (best + high)
        limits[3] = 1.0
    level = best + adj
    for i in range(n):
        out[i] = level * factors[i, 3] + scale * out[i]
    return limits[0] + limits[1] + limits[2] + abs(limits[3]) > 0.0
