"""The firmwares' attitude laws on quaternions: angle error to body-rate setpoints.

PX4's ``AttitudeControl::update`` (the reduced attitude first, the yaw share weighted,
2 Im(q^-1 q_sp) times the gains) and ArduPilot's ``thrust_heading_rotation_angles`` (the thrust
vector's rotation, then the heading's, as axis angles, the heading error limited), both with
body-to-world quaternions (w, x, y, z). Compiled: the kernel calls the scalar forms
(`px4_rate_setpoints`, `ardupilot_attitude_error`) each control step in the full plant; the
forms writing into an array are for callers from Python.
"""
from __future__ import annotations

import numpy as np
from numba import njit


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
def px4_rate_setpoints(q0, q1, q2, q3, d0, d1, d2, d3, p_roll, p_pitch, p_yaw, yaw_weight):
    """Body-rate setpoints (roll, pitch, yaw; rad/s) of PX4's AttitudeControl::update.

    The reduced attitude (the shortest rotation of the thrust axis onto the desired one)
    first, the yaw error weighted by MC_YAW_WEIGHT, the error 2 Im(q^-1 qd) (canonical) times
    the angle gains, the yaw gain divided by the weight (setProportionalGain).

    Parameters
    ----------
    q0, q1, q2, q3 : the attitude, body to world (w, x, y, z)
    d0, d1, d2, d3 : the desired attitude
    p_roll, p_pitch, p_yaw : the angle gains (1/s)
    yaw_weight : MC_YAW_WEIGHT, in [0, 1]

    Returns
    -------
    (float, float, float)

    Examples
    --------
    >>> level, rolled = euler_quaternion(0.0, 0.0, 0.0), euler_quaternion(0.01, 0.0, 0.0)
    >>> [round(x, 6) for x in px4_rate_setpoints(*level, *rolled, 6.5, 6.5, 2.8, 0.4)]
    [0.065, 0.0, 0.0]
    """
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
    return 2.0 * e1 * p_roll, 2.0 * e2 * p_pitch, 2.0 * e3 * (p_yaw / w if w > 1e-4 else p_yaw)


@njit(cache=True, error_model="numpy")
def px4_rates(q0, q1, q2, q3, d0, d1, d2, d3, p_roll, p_pitch, p_yaw, yaw_weight, out):
    """`px4_rate_setpoints` into `out` (3,)."""
    out[0], out[1], out[2] = px4_rate_setpoints(q0, q1, q2, q3, d0, d1, d2, d3, p_roll,
                                                p_pitch, p_yaw, yaw_weight)


@njit(cache=True, error_model="numpy", inline="always")
def _rotate(q0, q1, q2, q3, vx, vy, vz):
    """The vector v rotated by the quaternion q (q v q^-1)."""
    t0, t1, t2, t3 = _qmul(q0, q1, q2, q3, 0.0, vx, vy, vz)
    _, x, y, z = _qmul(t0, t1, t2, t3, q0, -q1, -q2, -q3)
    return x, y, z


@njit(cache=True, error_model="numpy", inline="always")
def _axis_angle(q0, q1, q2, q3):
    """Rotation vector (axis times angle, angle in [0, pi]) of a unit quaternion."""
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    s = np.sqrt(q1 * q1 + q2 * q2 + q3 * q3)
    if s < 1e-12:
        return 2.0 * q1, 2.0 * q2, 2.0 * q3
    angle = 2.0 * np.arctan2(s, q0)
    return q1 / s * angle, q2 / s * angle, q3 / s * angle


@njit(cache=True, error_model="numpy")
def ardupilot_attitude_error(q0, q1, q2, q3, d0, d1, d2, d3, yaw_limit):
    """ArduPilot's attitude error (x, y, z; rad, body axes).

    ``thrust_vector_rotation_angles`` (the rotation of the thrust vector onto the target's,
    as an axis angle in the body frame, gives x and y; what then remains of the heading gives
    z), the heading error limited to `yaw_limit` (``thrust_heading_rotation_angles``).

    Parameters
    ----------
    q0, q1, q2, q3 : the attitude, body to world (w, x, y, z)
    d0, d1, d2, d3 : the target attitude
    yaw_limit : the largest heading error (rad); 0 for none

    Returns
    -------
    (float, float, float)

    Examples
    --------
    >>> level, turned = euler_quaternion(0.0, 0.0, 0.0), euler_quaternion(0.0, 0.0, 0.5)
    >>> [round(x, 6) for x in ardupilot_attitude_error(*level, *turned, 0.3)]  # heading limited
    [0.0, 0.0, 0.3]
    """
    bx, by, bz = _rotate(q0, q1, q2, q3, 0.0, 0.0, -1.0)   # thrust vectors, world frame
    tx, ty, tz = _rotate(d0, d1, d2, d3, 0.0, 0.0, -1.0)
    angle = np.arccos(min(max(bx * tx + by * ty + bz * tz, -1.0), 1.0))
    cx, cy, cz = by * tz - bz * ty, bz * tx - bx * tz, bx * ty - by * tx
    length = np.sqrt(cx * cx + cy * cy + cz * cz)
    if length == 0.0 or angle == 0.0:
        cx, cy, cz = 0.0, 0.0, -1.0
    else:
        cx, cy, cz = cx / length, cy / length, cz / length
    ax, ay, az = _rotate(q0, -q1, -q2, -q3, cx, cy, cz)  # the axis in the body frame
    s, c = np.sin(0.5 * angle), np.cos(0.5 * angle)
    v0, v1, v2, v3 = c, ax * s, ay * s, az * s         # thrust vector correction
    ex, ey, _ = _axis_angle(v0, v1, v2, v3)
    r0, r1, r2, r3 = _qmul(q0, -q1, -q2, -q3, d0, d1, d2, d3)
    h0, h1, h2, h3 = _qmul(v0, -v1, -v2, -v3, r0, r1, r2, r3)  # the heading still to turn
    _, _, ez = _axis_angle(h0, h1, h2, h3)
    return ex, ey, (min(max(ez, -yaw_limit), yaw_limit) if yaw_limit > 0.0 else ez)


@njit(cache=True, error_model="numpy")
def ardupilot_error(q0, q1, q2, q3, d0, d1, d2, d3, yaw_limit, out):
    """`ardupilot_attitude_error` into `out` (3,)."""
    out[0], out[1], out[2] = ardupilot_attitude_error(q0, q1, q2, q3, d0, d1, d2, d3,
                                                      yaw_limit)
