"""PX4's multicopter output path in the compiled loop: allocation, desaturation, thrust curve.

Normalised roll, pitch, yaw torque and collective thrust go through the normalised
pseudo-inverse of the rotor effectiveness (PX4's ``ControlAllocationPseudoInverse``) and
PX4's sequential desaturation with airmode off (``ControlAllocationSequentialDesaturation``:
collective only reduced, then roll, pitch, then yaw against a 15 % inflated upper bound);
each rotor's normalised thrust becomes its motor command through ``THR_MDL_FAC``
(``FunctionMotors``). The parameter side (the matrices from ``CA_ROTORn_*``) is in
`rotortune.firmware.px4`; its Python thrust curve is the test oracle of `command_for_thrust`.
"""
from __future__ import annotations

import numpy as np
from numba import njit

MINIMUM_YAW_MARGIN = 0.15  # ControlAllocationSequentialDesaturation.hpp
_WEAK = 0.2                # actuators with |column| below this do not desaturate


@njit(cache=True, error_model="numpy")
def _gain(column, u, hi):
    k_min = 0.0
    k_max = 0.0
    for i in range(u.shape[0]):
        if abs(column[i]) < _WEAK:
            continue
        if u[i] < 0.0:
            k = -u[i] / column[i]
            k_min = min(k_min, k)
            k_max = max(k_max, k)
        if u[i] > hi:
            k = (hi - u[i]) / column[i]
            k_min = min(k_min, k)
            k_max = max(k_max, k)
    return k_min + k_max


@njit(cache=True, error_model="numpy")
def _desaturate(u, column, increase, hi):
    """Slide `u` along `column` to reduce saturation, twice (the second pass by half);
    `increase` False forbids moving the way that raises outputs (a negative gain)."""
    g = _gain(column, u, hi)
    if g < 0.0 and not increase:
        return
    for i in range(u.shape[0]):
        u[i] += g * column[i]
    g = 0.5 * _gain(column, u, hi)
    for i in range(u.shape[0]):
        u[i] += g * column[i]


@njit(cache=True, error_model="numpy")
def allocate(mix, alloc, control, u, unallocated):
    """Normalised rotor thrusts `u` (n,) for `control` = (roll, pitch, yaw, thrust_z).

    mix : (n, 4) normalised pseudo-inverse columns roll, pitch, yaw, thrust z (negative up)
    alloc : (4, n) its left inverse: the control a thrust vector delivers
    unallocated : (4,) out, demanded minus delivered control after clipping to [0, 1]
    Returns True when some output was clipped or the demand not met.
    """
    n = u.shape[0]
    for i in range(n):
        u[i] = mix[i, 0] * control[0] + mix[i, 1] * control[1] + mix[i, 3] * control[3]
    _desaturate(u, mix[:, 3], False, 1.0)
    _desaturate(u, mix[:, 0], True, 1.0)
    _desaturate(u, mix[:, 1], True, 1.0)
    for i in range(n):
        u[i] += mix[i, 2] * control[2]
    _desaturate(u, mix[:, 2], True, 1.0 + MINIMUM_YAW_MARGIN)
    _desaturate(u, mix[:, 3], False, 1.0)
    for i in range(n):
        u[i] = min(max(u[i], 0.0), 1.0)
    short = False
    for a in range(4):
        got = 0.0
        for i in range(n):
            got += alloc[a, i] * u[i]
        unallocated[a] = control[a] - got
        short = short or abs(unallocated[a]) > 1e-4
    return short


@njit(cache=True, error_model="numpy")
def command_for_thrust(thrust, factor):
    """Motor command for normalised thrust under ``THR_MDL_FAC`` = `factor`:
    thrust = factor u² + (1 - factor) u (PX4's FunctionMotors)."""
    if thrust <= 0.0:
        return 0.0
    if factor <= 0.0:
        return thrust
    b = 1.0 - factor
    return -b / (2.0 * factor) + np.sqrt(b * b / (4.0 * factor * factor) + thrust / factor)


@njit(cache=True, error_model="numpy", inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    """Hamilton product a b of quaternions (w, x, y, z)."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, error_model="numpy", inline="always")
def euler_quaternion(roll, pitch, yaw):
    """Quaternion (w, x, y, z), body to world, of ZYX Euler angles."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@njit(cache=True, error_model="numpy")
def attitude_rates(q0, q1, q2, q3, d0, d1, d2, d3, p_roll, p_pitch, p_yaw, yaw_weight, out):
    """Body-rate setpoints (rad/s) into `out` (3,) of PX4's AttitudeControl::update: the
    reduced attitude (the shortest rotation of the thrust axis onto the desired one) first,
    the yaw error weighted by MC_YAW_WEIGHT, the error 2 Im(q^-1 qd) (canonical) times the
    angle gains, the yaw gain divided by the weight (setProportionalGain)."""
    # thrust axes (third columns of the rotation matrices)
    ex = 2.0 * (q1 * q3 + q0 * q2)
    ey = 2.0 * (q2 * q3 - q0 * q1)
    ez = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    fx = 2.0 * (d1 * d3 + d0 * d2)
    fy = 2.0 * (d2 * d3 - d0 * d1)
    fz = d0 * d0 - d1 * d1 - d2 * d2 + d3 * d3
    cx, cy, cz = ey * fz - ez * fy, ez * fx - ex * fz, ex * fy - ey * fx
    dot = ex * fx + ey * fy + ez * fz
    r0 = dot + np.sqrt((ex * ex + ey * ey + ez * ez) * (fx * fx + fy * fy + fz * fz))
    norm = np.sqrt(r0 * r0 + cx * cx + cy * cy + cz * cz)
    if norm < 1e-9 or abs(cx / norm) > 1.0 - 1e-5 or abs(cy / norm) > 1.0 - 1e-5:
        r0, r1, r2, r3 = d0, d1, d2, d3  # thrust axes opposite: full attitude control
    else:  # the reduced attitude in the world frame
        r0, r1, r2, r3 = _qmul(r0 / norm, cx / norm, cy / norm, cz / norm, q0, q1, q2, q3)
    m0, m1, m2, m3 = _qmul(r0, -r1, -r2, -r3, d0, d1, d2, d3)  # mix: qd_red^-1 qd
    if m0 < 0.0:
        m0, m1, m2, m3 = -m0, -m1, -m2, -m3
    m0 = min(max(m0, -1.0), 1.0)
    m3 = min(max(m3, -1.0), 1.0)
    w = min(max(yaw_weight, 0.0), 1.0)
    t0, t1, t2, t3 = _qmul(r0, r1, r2, r3, np.cos(w * np.arccos(m0)), 0.0, 0.0,
                           np.sin(w * np.arcsin(m3)))
    e0, e1, e2, e3 = _qmul(q0, -q1, -q2, -q3, t0, t1, t2, t3)  # q^-1 qd
    if e0 < 0.0:
        e1, e2, e3 = -e1, -e2, -e3
    out[0] = 2.0 * e1 * p_roll
    out[1] = 2.0 * e2 * p_pitch
    out[2] = 2.0 * e3 * (p_yaw / w if w > 1e-4 else p_yaw)
