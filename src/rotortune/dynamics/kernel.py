"""The compiled closed loop: sensors, controllers, mixers, propulsion and plant, all in numba.

`run` steps one candidate through a reference; `run_batch` and `run_variations` many in parallel.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from rotortune.control import ardupilot, attitude, px4
from rotortune.control.layout import (
    F0,
    F_ACC_LIM,
    F_BAT_MAX,
    F_BAT_MIN,
    F_CURVE,
    F_DNF,
    F_FLTE,
    F_FLTT,
    F_GYRO_HZ,
    F_HNOTCH,
    F_HOVER,
    F_NOTCH,
    F_RATE_MAX,
    F_SPIN_MAX,
    F_SPIN_MIN,
    F_STRUCTURE,
    F_THR_MAX,
    F_THR_MIN,
    F_THR_MIX,
    F_VZ_DOWN,
    F_VZ_UP,
    F_YAW_HEADROOM,
    F_YAW_WEIGHT,
    G_CUTOFF,
    G_D,
    G_FF,
    G_I,
    G_ILIM,
    G_MID,
    G_OLIM,
    G_OUTER,
    G_P,
    N_GAIN,
    STRUCTURE_ARDUPILOT,
    STRUCTURE_CASCADE,
    STRUCTURE_PX4,
)
from rotortune.control.mixer import mix
from rotortune.core.units import G0
from rotortune.dynamics.layout import (
    O_ANGLE_LIM,
    O_COULOMB,
    O_DELAY,
    O_DIST_FZ,
    O_DIST_L,
    O_DIST_M,
    O_DIST_N,
    O_DIST_T0,
    O_DT,
    O_DURATION,
    O_FAIL_MOTOR,
    O_FAIL_T0,
    O_FALL,
    O_GYRO_HZ,
    O_INERTIA_SCALE,
    O_INNER_ONLY,
    O_LAG,
    O_MASS_SCALE,
    O_PIVOT_X,
    O_PLANT,
    O_RATE_LIM,
    O_RATE_SP_LIM,
    O_RINT,
    O_RISE,
    O_ROTOR,
    O_STAND_I,
    O_SUBSTEPS,
    O_V0,
    O_V1,
    O_VISCOUS,
    O_VMODE,
    O_VZ_SP_LIM,
    PLANT_FULL,
    PLANT_ROLL,
    PLANT_STAND_PITCH,
    PLANT_STAND_ROLL,
    PLANT_VERTICAL,
    PLANT_YAW,
    VOLTAGE_MODES,
)
from rotortune.propulsion.compiled import reduce_at_voltage, unit_forces_at, unit_forces_reduced

_FAST = {"contract", "arcp", "reassoc", "afn"}  # never nnan/ninf: divergence checks need NaN
# the loop's scalar helpers: inlined at numba IR level, so no call and the loop's fastmath
_INLINE = dict(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
N_CHANNELS = 8  # roll, pitch, yaw [rad], p, q, r [rad/s], altitude [m, up], vz [m/s, NED]
N_NOISE = 9     # the channels and the vertical acceleration [m/s², up] (ArduPilot's accel loop)
# channels (and reference columns 0-2): the angles, then the rates of the same axes
C_ROLL, C_PITCH, C_YAW, C_RATE, C_ALT, C_VZ, C_ACC = 0, 1, 2, 3, 6, 7, 8
R_ALT = 3       # the reference's altitude column [m, up]
# full-plant state [qw, qx, qy, qz, p, q, r, z, vz] (NED z and vz)
S_QW, S_QX, S_QY, S_QZ, S_P, S_Z, S_VZ = 0, 1, 2, 3, 4, 7, 8
N_STATE = 9
# the stand vector: on (1) or not, axis (0 roll, 1 pitch), weight m g [N], the centre of mass
# from the pivot (x, y, z) [m], bearing friction: viscous [N m s/rad], Coulomb [N m]
ST_ON, ST_AXIS, ST_MG, ST_CX, ST_CY, ST_CZ, ST_VISCOUS, ST_COULOMB = range(8)
N_STAND = 8
L_YAW, L_VERTICAL = 2, 3  # loops: roll, pitch, yaw (angle + rate), vertical
VOLTAGE_CONSTANT = VOLTAGE_MODES["constant"]
VOLTAGE_SAG = VOLTAGE_MODES["sag"]
VOLTAGE_LINEAR = VOLTAGE_MODES["linear"]
_VZ_DIVERGED = 100.0  # m/s: a vertical speed no run that converges reaches
_I_FACTOR_RATE = np.deg2rad(400.0)  # PX4 RateControl: the integrator fades at large errors
_AP_YAW_RATE = np.deg2rad(120.0)    # ArduPilot: the heading error the yaw P turns at this rate


class PlantArrays(NamedTuple):
    """The vehicle's arrays the kernels take (from `rotortune.sim.run.plant_arrays`).

    The fields are `CompiledVehicle`'s (and its inverse tables') of the same names; numba
    types the tuple by its fields, so callers pass it as one argument.

    Examples
    --------
    >>> PlantArrays._fields[:3], len(PlantArrays._fields)
    (('mass_kg', 'inertia', 'inertia_inv'), 29)
    """

    mass_kg: float
    inertia: np.ndarray         # (3, 3)
    inertia_inv: np.ndarray     # (3, 3)
    unit_params: np.ndarray     # packed unit models, concatenated
    unit_offset: np.ndarray     # (units + 1,)
    unit_motors: np.ndarray     # (units, 2)
    unit_coaxial: np.ndarray    # (units,)
    unit_arm: np.ndarray        # (units, 3) from the centre of mass, FRD
    unit_axis: np.ndarray       # (units, 3)
    unit_spin: np.ndarray       # (units,)
    pinv: np.ndarray            # (actuators, 4)
    act_unit: np.ndarray        # (actuators,)
    act_torque: np.ndarray      # (actuators,)
    voltage_v: np.ndarray       # inverse tables: voltage levels
    thrust_max: np.ndarray      # (units, levels)
    thrust_min: np.ndarray      # (units, levels) with the unit's motors at idle
    single_duty: np.ndarray
    coax_duty: np.ndarray
    coax_range: np.ndarray
    coax_base: np.ndarray
    hover_thrust_n: float
    n_motors: int
    px4_mix: np.ndarray         # (motors, 4)
    px4_alloc: np.ndarray       # (4, motors)
    ap_factors: np.ndarray      # (motors, 4)
    idle_duty: np.ndarray       # (motors,) the idle duty (spin-min) of every motor
    rotor_inertia: np.ndarray   # (motors,) rotor inertia about the spin axis, kg·m²
    rotor_speed: np.ndarray     # (motors, 6) speed curve (rotortune.bench.speed.BASIS)
    rotor_axis: np.ndarray      # (motors, 3) unit vector of each rotor's angular velocity


# ------------------------------------------------------------------------ rigid body
@njit(cache=True, fastmath=_FAST, error_model="numpy")
def quat_to_euler(qw, qx, qy, qz):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion (body to world)."""
    roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = np.arcsin(min(max(s, -1.0), 1.0))
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@njit(**_INLINE)
def rotor_omega(speed, m, d, voltage):
    """Rotor m's speed (rad/s, never below 0) at duty `d`: its curve
    (`rotortune.bench.speed.BASIS`) in `speed` (motors, 6)."""
    w = (speed[m, 0] + speed[m, 1] * d + speed[m, 2] * d * d
         + voltage * (speed[m, 3] + speed[m, 4] * d + speed[m, 5] * d * d))
    return max(w, 0.0)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def ap_notch_base_shape(fw, dt):
    """(A, Q) of ArduPilot's harmonic notch from the firmware block `fw`: its shape fixed at
    the base frequency, held to [0.52 BW, 0.48 of the rate] as HarmonicNotchFilter::init
    holds it."""
    return ap_notch_shape(min(max(fw[F_HNOTCH], 0.52 * fw[F_HNOTCH + 1]), 0.48 / dt),
                          fw[F_HNOTCH + 1], fw[F_HNOTCH + 2])


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def rotor_momentum(inertia, speed, axis, duty, voltage, out):
    """The rotors' total angular momentum (body FRD, N·m·s) at the motors' duties: each
    rotor's inertia times its speed curve (`rotortune.bench.speed.BASIS`, never below 0)
    along its angular velocity's direction."""
    out[0] = out[1] = out[2] = 0.0
    for m in range(inertia.shape[0]):
        if inertia[m] > 0.0:
            hm = inertia[m] * rotor_omega(speed, m, duty[m], voltage)
            out[0] += hm * axis[m, 0]
            out[1] += hm * axis[m, 1]
            out[2] += hm * axis[m, 2]


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def full_derivative(s, force, moment, inertia, inertia_inv, mass, rotor_h, ds):
    """d/dt of [qw, qx, qy, qz, p, q, r, z, vz] under a body force and moment (FRD), with
    the rotors' angular momentum `rotor_h` (body FRD, N·m·s) in the gyroscopic term."""
    qw, qx, qy, qz, p, q, r = s[0], s[1], s[2], s[3], s[4], s[5], s[6]
    ds[0] = 0.5 * (-qx * p - qy * q - qz * r)
    ds[1] = 0.5 * (qw * p + qy * r - qz * q)
    ds[2] = 0.5 * (qw * q - qx * r + qz * p)
    ds[3] = 0.5 * (qw * r + qx * q - qy * p)
    hx = inertia[0, 0] * p + inertia[0, 1] * q + inertia[0, 2] * r + rotor_h[0]
    hy = inertia[1, 0] * p + inertia[1, 1] * q + inertia[1, 2] * r + rotor_h[1]
    hz = inertia[2, 0] * p + inertia[2, 1] * q + inertia[2, 2] * r + rotor_h[2]
    # Euler with the rotors: I w' = M - w x (I w + h)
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


@njit(**_INLINE)
def vertical_accel_up(qw, qx, qy, qz, fx, fy, fz, mass):
    """The vertical acceleration (up, m/s²) under a body force (FRD): what ArduPilot's
    acceleration loop measures (the accelerometer in the world frame, gravity removed)."""
    return -(G0 + (2.0 * (qx * qz - qw * qy) * fx + 2.0 * (qy * qz + qw * qx) * fy
                   + (1.0 - 2.0 * (qx * qx + qy * qy)) * fz) / mass)


@njit(**_INLINE)
def vertical_step(z, vz, acc, h):
    """(z, vz) after a sub-step `h` at constant acceleration (NED), exact."""
    return z + (h * vz + 0.5 * h * h * acc), vz + h * acc


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def axis_derivative(s, moment_axis, inertia_axis, stand, ds):
    """d/dt of [angle, rate] of a one-degree-of-freedom plant into `ds`.

    `stand` (N_STAND,): the rotary stand's pivot gravity torque and bearing friction, by the
    `ST_*` offsets (ST_ON 0: no stand).
    """
    th, w = s[0], s[1]
    tau = moment_axis
    if stand[ST_ON] > 0.0:
        mg, cx, cy, cz = stand[ST_MG], stand[ST_CX], stand[ST_CY], stand[ST_CZ]
        if stand[ST_AXIS] == 0.0:   # roll: gravity in body (0, g sin, g cos)
            tau += cy * mg * np.cos(th) - cz * mg * np.sin(th)
        else:                       # pitch: gravity in body (-g sin, 0, g cos)
            tau += cz * (-mg * np.sin(th)) - cx * mg * np.cos(th)
        tau -= stand[ST_VISCOUS] * w + stand[ST_COULOMB] * np.tanh(w / 0.01)
    ds[0] = w
    ds[1] = tau / inertia_axis


# ------------------------------------------------------------------ filters and laws
@njit(**_INLINE)
def clamp(x, lo, hi):
    """x limited to [lo, hi]."""
    return min(max(x, lo), hi)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _wrap(a):
    """An angle difference into [-pi, pi]; loops only for differences beyond one turn."""
    while a > np.pi:
        a -= 2.0 * np.pi
    while a < -np.pi:
        a += 2.0 * np.pi
    return a


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _alpha(dt, cutoff_hz):
    """First-order low-pass coefficient; 1 (no filter) for a cutoff of 0."""
    return dt / (dt + 1.0 / (2.0 * np.pi * cutoff_hz)) if cutoff_hz > 0.0 else 1.0


@njit(**_INLINE)
def low_pass(y, alpha, x):
    """The first-order low-pass' output `y` moved a fraction `alpha` towards input `x`."""
    return y + alpha * (x - y)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def butterworth2_coefficients(dt, cutoff_hz):
    """Coefficients (b0, b1, b2, a1, a2) of PX4's LowPassFilter2p; pass-through for a cutoff
    of 0 or above the Nyquist frequency.

    Examples
    --------
    >>> butterworth2_coefficients(1 / 400, 0.0)
    (1.0, 0.0, 0.0, 0.0, 0.0)
    >>> b0, b1, b2, a1, a2 = butterworth2_coefficients(1 / 400, 30.0)
    >>> round((b0 + b1 + b2) / (1.0 + a1 + a2), 12)  # unit gain at DC
    1.0
    """
    if cutoff_hz <= 0.0 or cutoff_hz >= 0.5 / dt:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    ohm = np.tan(np.pi * cutoff_hz * dt)
    k = 1.0 + 2.0 * np.cos(np.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / k
    return (b0, 2.0 * b0, b0, 2.0 * (ohm * ohm - 1.0) / k,
            (1.0 - 2.0 * np.cos(np.pi / 4.0) * ohm + ohm * ohm) / k)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def butterworth2(dt, cutoff_hz, c):
    """`butterworth2_coefficients` into `c` (5,)."""
    c[0], c[1], c[2], c[3], c[4] = butterworth2_coefficients(dt, cutoff_hz)


@njit(**_INLINE)
def butterworth2_step(x, z1, a1, z2, a2, b0, b1, b2):
    """(output, z1, z2) of LowPassFilter2p (direct form II) after input `x`; the delay
    elements z1, z2 with their feedback coefficients a1, a2, then the feed-forward ones."""
    d0 = x - z1 * a1 - z2 * a2
    return d0 * b0 + z1 * b1 + z2 * b2, d0, z1


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def notch_coefficients(dt, centre_hz, bandwidth_hz):
    """Coefficients (b0, b1, b2, a1, a2) of PX4's second-order notch (NotchFilter: the
    bilinear design with its bandwidth prewarped, unit gain away from the centre); a
    pass-through for a centre of 0, a bandwidth of 0, or a centre at or above Nyquist.

    Examples
    --------
    >>> notch_coefficients(1 / 400, 0.0, 20.0)
    (1.0, 0.0, 0.0, 0.0, 0.0)
    >>> b0, b1, b2, a1, a2 = notch_coefficients(1 / 400, 100.0, 20.0)  # at a quarter rate
    >>> abs(round(b1, 12)), round((b0 + b1 + b2) / (1.0 + a1 + a2), 12)  # cos(pi/2) = 0; DC 1
    (0.0, 1.0)
    """
    if centre_hz <= 0.0 or bandwidth_hz <= 0.0 or centre_hz >= 0.5 / dt:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    alpha = np.tan(np.pi * bandwidth_hz * dt)
    beta = -np.cos(2.0 * np.pi * centre_hz * dt)
    a0_inv = 1.0 / (alpha + 1.0)
    b1 = 2.0 * beta * a0_inv
    return a0_inv, b1, a0_inv, b1, (1.0 - alpha) * a0_inv


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def ap_notch_shape(centre_hz, bandwidth_hz, attenuation_db):
    """(A, Q) of ArduPilot's notch (NotchFilter::calculate_A_and_Q): depth 10^(-att/40),
    Q from the bandwidth as octaves about the centre; Q 0 (off) when the centre is not above
    half the bandwidth."""
    a = 10.0 ** (-attenuation_db / 40.0)
    if centre_hz <= 0.5 * bandwidth_hz:
        return a, 0.0
    octaves = 2.0 * np.log2(centre_hz / (centre_hz - 0.5 * bandwidth_hz))
    return a, np.sqrt(2.0 ** octaves) / (2.0 ** octaves - 1.0)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def ap_notch_coefficients(dt, centre_hz, a, q):
    """Coefficients (b0, b1, b2, a1, a2), normalised by a0, of ArduPilot's notch at
    `centre_hz` with depth `a` and quality `q` (NotchFilter::init_with_A_and_Q); a
    pass-through where it is off (q 0, a centre of 0 or at or above Nyquist).

    Examples
    --------
    >>> a, q = ap_notch_shape(80.0, 40.0, 40.0)
    >>> round(a, 4), round(q, 4)
    (0.1, 1.7143)
    >>> b0, b1, b2, a1, a2 = ap_notch_coefficients(1 / 400, 80.0, a, q)
    >>> round((b0 + b1 + b2) / (1.0 + a1 + a2), 12)  # unit gain at DC
    1.0
    """
    if q <= 0.0 or centre_hz <= 0.0 or centre_hz >= 0.5 / dt:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    omega = 2.0 * np.pi * centre_hz * dt
    alpha = np.sin(omega) / (2.0 * q)
    a0_inv = 1.0 / (1.0 + alpha)
    b1 = -2.0 * np.cos(omega) * a0_inv
    return ((1.0 + alpha * a * a) * a0_inv, b1, (1.0 - alpha * a * a) * a0_inv, b1,
            (1.0 - alpha) * a0_inv)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def ap_notch_centre(fw, throttle):
    """The base centre of ArduPilot's harmonic notch (Copter's update_dynamic_notch):
    INS_HNTCH_FREQ, in throttle mode times sqrt(throttle / REF) and not below FM_RAT times
    FREQ; each harmonic at or above 0.48 of the sample rate is off."""
    freq = fw[F_HNOTCH]
    ref = fw[F_HNOTCH + 3]
    if fw[F_HNOTCH + 5] > 0.0 and ref > 0.0:
        return freq * max(fw[F_HNOTCH + 6], np.sqrt(max(throttle, 0.0) / ref))
    return freq


@njit(**_INLINE)
def biquad_reset(x, b0, b1, b2, a1, a2):
    """The delay elements (both) that make a unit-DC-gain biquad's output `x` at once."""
    return x / (1.0 + a1 + a2)


@njit(**_INLINE)
def butterworth2_reset(x, b0, b1, b2):
    """The delay elements (both) that make LowPassFilter2p's output `x` at once."""
    return x / (b0 + b1 + b2)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def sqrt_controller(error, p, limit, dt):
    """ArduPilot's angle-to-rate law: P near zero error, sqrt(2 a e) beyond, never more
    than the whole error in one period (AP_Math control.cpp).

    Examples
    --------
    >>> sqrt_controller(0.01, 4.5, 0.0, 1 / 400)  # no acceleration limit: P
    0.045
    >>> round(sqrt_controller(0.5, 4.5, 9.6, 1 / 400), 6)  # sqrt(2 a (e - a / 2 p²))
    2.246973
    """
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


@njit(**_INLINE)
def px4_angle_law(p, weight, error):
    """PX4's attitude law with one axis moving: 2 sin(w e / 2) p / w (w the yaw weight on
    the yaw axis, else 1)."""
    return p / weight * 2.0 * np.sin(0.5 * weight * error)


@njit(**_INLINE)
def integrate(integ, i, err, dt, limit):
    """The forward-Euler integrator after one period, within +-limit."""
    return clamp(integ + i * err * dt, -limit, limit)


@njit(**_INLINE)
def pid_output(p, err, integ, d, dterm, ff, sp):
    """The PID's output: P on the error, the integral, D times its (filtered) derivative
    term, feed-forward of the setpoint."""
    return p * err + integ + d * dterm + ff * sp


@njit(**_INLINE)
def px4_integrator_input(err, limited, attitude_loop):
    """(error, factor) PX4 RateControl integrates: nothing further into an output at its
    limit (`limited` +1 / -1; the collective's in NED), on the attitude loops fading at large
    errors."""
    if attitude_loop:
        if limited > 0.0:
            err = min(err, 0.0)
        elif limited < 0.0:
            err = max(err, 0.0)
        return err, max(0.0, 1.0 - (err / _I_FACTOR_RATE) ** 2)
    if limited * err > 0.0:
        err = 0.0
    return err, 1.0


@njit(**_INLINE)
def ac_pid_integrator(i, limited, integ, err, i_limit, dt):
    """AC_PID's integral: off without an I gain, held while the output is limited unless it
    unwinds."""
    if i == 0.0:
        return 0.0
    if limited == 0.0 or integ * err < 0.0:
        return integrate(integ, i, err, dt, i_limit)
    return integ


# ------------------------------------------------------------------ output paths
@njit(**_INLINE)
def cascade_collective(hover_thrust, demand, tilt, vertical):
    """The cascade's collective thrust [N]: the hover thrust less the vertical loop's demand
    (NED) over the tilt, or the hover thrust without a vertical loop."""
    if vertical:
        return (hover_thrust - demand) / max(tilt, 0.5)
    return hover_thrust


@njit(**_INLINE)
def px4_collective(demand, hover, tilt, vertical, thr_min, thr_max):
    """PositionControl's normalised thrust (NED, negative up): the vertical acceleration
    demand with the hover thrust giving 1 g, on the body axis, within MPC_THR_MIN/MAX."""
    collective = -hover
    if vertical:
        collective = (demand * hover / G0 - hover) / max(tilt, 0.1)
    return max(min(collective, -thr_min), -thr_max)


@njit(**_INLINE)
def limit_sign(unallocated, tol):
    """+1 / -1 where an axis got less / more than demanded beyond `tol`, else 0."""
    return 1.0 if unallocated > tol else (-1.0 if unallocated < -tol else 0.0)


@njit(**_INLINE)
def collective_limit(collective, thr_min, thr_max):
    """+1 at the least thrust, -1 at the most (NED), else 0."""
    return 1.0 if collective >= -thr_min else (-1.0 if collective <= -thr_max else 0.0)


@njit(**_INLINE)
def ardupilot_throttle(hover, demand, vertical, boost, tilt):
    """The throttle (0..1): hover plus the vertical loop's demand, with AC_AttitudeControl's
    angle boost when `boost`."""
    throttle = hover + demand if vertical else hover
    if boost:
        throttle *= min(max(10.0 * tilt, 0.0), 1.0) / min(max(tilt, 0.1), 1.0)
    return throttle


@njit(**_INLINE)
def ardupilot_battery_ratio(voltage, rint, current, volt_max, volt_min):
    """The resting voltage over MOT_BAT_VOLT_MAX (1 without battery compensation)."""
    if volt_max > 0.0:
        return min(max((voltage + rint * current) / volt_max, volt_min / volt_max), 1.0)
    return 1.0


@njit(**_INLINE)
def ardupilot_avg_max(throttle, hover, thr_mix):
    """The highest average throttle the mixer may use for attitude (MOT_THR_MIX_MAX)."""
    return max(throttle, throttle * (1.0 - thr_mix) + hover * thr_mix)


# -------------------------------------------------------------- motors, battery, checks
@njit(**_INLINE)
def motor_lag(actual, command, k_rise, k_fall):
    """The motor's duty after one sub-step of its first-order lag, rising and falling at
    their own rates."""
    return actual + (command - actual) * (k_rise if command > actual else k_fall)


@njit(**_INLINE)
def battery_voltage(mode, v0, v1, r_int, current, t, duration):
    """The battery's voltage at time `t`: constant, sagging with the current through its
    internal resistance, or falling linearly from v0 to v1 over the run."""
    if mode == VOLTAGE_SAG:
        return v0 - r_int * current
    if mode == VOLTAGE_LINEAR:
        return v0 + (v1 - v0) * min(t / duration, 1.0)
    return v0


@njit(**_INLINE)
def axis_diverged(angle, rate, yaw, angle_limit, rate_limit):
    """A one-axis plant beyond its limits (NaN counts as beyond; yaw has no angle limit)."""
    return not (abs(rate) < rate_limit) or (not yaw and not (abs(angle) < angle_limit))


@njit(**_INLINE)
def attitude_diverged(roll, pitch, p, q, r, angle_limit, rate_limit):
    """The full plant's attitude or rates beyond their limits (NaN counts as beyond)."""
    bad = not (abs(roll) < angle_limit and abs(pitch) < angle_limit)
    bad = bad or not (abs(p) < rate_limit)
    bad = bad or not (abs(q) < rate_limit)
    return bad or not (abs(r) < rate_limit)


# ------------------------------------------------------- set-up (once per run: arrays)
@njit(cache=True, fastmath=_FAST, error_model="numpy")
def mount_on_stand(options, axis, mass, inertia, arm, stand):
    """The rotary stand about `axis` (0 roll, 1 pitch) from the options: the unit arms moved
    to the pivot (`arm`, in place), the stand vector filled (`stand`, `ST_*`); returns the
    inertia about the pivot axis (the vehicle's, the stand's and the pivot offset's)."""
    piv = options[O_PIVOT_X:O_PIVOT_X + 3]
    for j in range(arm.shape[0]):
        arm[j, 0] -= piv[0]
        arm[j, 1] -= piv[1]
        arm[j, 2] -= piv[2]
    stand[ST_ON] = 1.0
    stand[ST_AXIS] = float(axis)
    stand[ST_MG] = mass * G0
    stand[ST_CX], stand[ST_CY], stand[ST_CZ] = -piv[0], -piv[1], -piv[2]  # CoM from the pivot
    stand[ST_VISCOUS], stand[ST_COULOMB] = options[O_VISCOUS], options[O_COULOMB]
    perp = piv[1] ** 2 + piv[2] ** 2 if axis == 0 else piv[0] ** 2 + piv[2] ** 2
    return inertia[axis, axis] + options[O_STAND_I] + mass * perp


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def loop_filters(gains, dt):
    """Per loop: the D-term first-order low-pass coefficient, ArduPilot's target and error
    filter coefficients (1: none, for the other structures), PX4's D-term Butterworth
    coefficients (4, 5)."""
    fw = gains[F0:]
    alpha_d = np.ones(4)
    alpha_t = np.ones(4)
    alpha_e = np.ones(4)
    biquad = np.zeros((4, 5))
    for lp in range(4):
        alpha_d[lp] = _alpha(dt, gains[lp * N_GAIN + G_CUTOFF])
        (biquad[lp, 0], biquad[lp, 1], biquad[lp, 2], biquad[lp, 3],
         biquad[lp, 4]) = butterworth2_coefficients(dt, gains[lp * N_GAIN + G_CUTOFF])
        if int(fw[F_STRUCTURE]) == STRUCTURE_ARDUPILOT:
            alpha_t[lp] = _alpha(dt, fw[F_FLTT + lp])
            alpha_e[lp] = _alpha(dt, fw[F_FLTE + lp])
    return alpha_d, alpha_t, alpha_e, biquad


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def angle_loop_limits(gains, options):
    """Per angle loop: the rate setpoint limit (the firmware's where it sets one, else the
    options') and ArduPilot's angular acceleration limit (0: none)."""
    fw = gains[F0:]
    rate_lim = np.full(3, options[O_RATE_SP_LIM])
    acc_lim = np.zeros(3)
    if int(fw[F_STRUCTURE]) != STRUCTURE_CASCADE:
        for a in range(3):
            if fw[F_RATE_MAX + a] > 0.0:
                rate_lim[a] = fw[F_RATE_MAX + a]
            acc_lim[a] = fw[F_ACC_LIM + a]
    return rate_lim, acc_lim


# ---------------------------------------------------------------------- the loop
@njit(cache=True, fastmath=_FAST, error_model="numpy")
def run(plant_arrays, gains, options, reference, noise, noise_sd, state0, duty_in,
        rec_meas, rec_true, rec_duty, rec_thrust, rec_volt, rec_sat):
    """Step one candidate through the whole reference.

    The control law runs at the loop rate; the physics in `O_SUBSTEPS` sub-steps per
    control period with the duties held, RK4 on the rigid body with the sub-step's unit
    forces. Plants (option `O_PLANT`, `rotortune.dynamics.layout`): single axis roll, pitch,
    yaw (alpha = tau / I_axis, the collective holding the weight); vertical (m z'' = m g - T,
    attitude level); the rotary stand about roll or pitch (stand inertia, the pivot's
    gravity torque, viscous and Coulomb friction); full (Euler's equation with the full
    inertia tensor, quaternion attitude, vertical translation).

    Parameters
    ----------
    plant_arrays : PlantArrays
        The vehicle's arrays (`rotortune.sim.run.plant_arrays`).
    gains : (N_GAINS,) float
        The loops' gains and the structure's block (`rotortune.control.layout`).
    options : (N_OPTIONS,) float
        How the run goes (`rotortune.dynamics.layout`).
    reference : (n, 4) float
        Roll, pitch, yaw [rad], altitude [m up] (with `O_INNER_ONLY`: body rates [rad/s]
        and climb rate [m/s up]).
    noise : (n, N_NOISE) float
        Standard normal draws.
    noise_sd : (N_NOISE,) float
        Their standard deviations.
    state0 : (9,) float
        Full-plant state [qw, qx, qy, qz, p, q, r, z, vz]; one-axis plants use the axis'
        Euler angle (from the quaternion) and rate.
    duty_in : (n, motors) float
        Duties for an open-loop run (controller and mixer bypassed), or 0 rows for the
        closed loop.
    rec_meas, rec_true, rec_duty, rec_thrust, rec_volt, rec_sat : arrays with n rows
        Written with what the controller used, the true outputs (n, N_CHANNELS), the
        duties, the unit thrusts, the voltage and the saturation flags; 0 rows not to
        record them (rec_meas's rows decide for all but rec_true).

    Returns
    -------
    steps : int
        Control steps run (fewer than n when the run diverged).
    stable : int
        1 unless the run diverged.
    effort, command_noise : float
        Sum of squared duties; sum of squared duty changes between steps.
    saturated_steps : int
        Steps on which the mixer changed the demand.
    state : (9,) float
        The plant's state after the last step, in `state0`'s form (one-axis plants: the
        axis' angle in the quaternion with the other angles as in `state0`, its rate).
    """
    pa = plant_arrays
    # plant variations: the true mass and inertia, not what the controller assumes
    mass = pa.mass_kg * options[O_MASS_SCALE]
    inertia = pa.inertia * options[O_INERTIA_SCALE]
    inertia_inv = pa.inertia_inv / options[O_INERTIA_SCALE]
    # the arrays the loop reads, bound once: a field read in the loop is a reference count
    umotors, ucoax, uaxis, uspin = pa.unit_motors, pa.unit_coaxial, pa.unit_axis, pa.unit_spin
    uparams, uoff = pa.unit_params, pa.unit_offset
    pinv, act_unit, act_torque = pa.pinv, pa.act_unit, pa.act_torque
    volts, tmax, tmin, single_tab = pa.voltage_v, pa.thrust_max, pa.thrust_min, pa.single_duty
    idle = pa.idle_duty
    rotor_c, rotor_w = pa.rotor_speed, pa.rotor_axis
    coax_tab, qrange, coax_base = pa.coax_duty, pa.coax_range, pa.coax_base
    px4_mix, px4_alloc, ap_factors = pa.px4_mix, pa.px4_alloc, pa.ap_factors
    hover_thrust = pa.hover_thrust_n
    n_motors = pa.n_motors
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
    on_stand = plant == PLANT_STAND_ROLL or plant == PLANT_STAND_PITCH
    one_axis = plant <= PLANT_YAW or on_stand
    full = plant == PLANT_FULL
    # the loop (and channel) an axis plant moves: roll, pitch or yaw
    axis = plant - PLANT_ROLL if plant <= PLANT_YAW else (
        plant - PLANT_STAND_ROLL if on_stand else -1)
    active = np.zeros(4, dtype=np.bool_)
    if full:
        active[:] = True
    elif plant == PLANT_VERTICAL:
        active[L_VERTICAL] = True
    else:
        active[axis] = True
    arm = pa.unit_arm.copy()
    # the rotors' angular momentum now and a sub-step before, the reaction torque of its
    # change over the sub-step, and the moment the body integrates
    rotor_on = options[O_ROTOR] > 0.0
    # the run's factor on every rotor's momentum, taken once into the inertia it scales
    rotor_j = pa.rotor_inertia * options[O_ROTOR]
    h_rot = np.zeros(3)
    h_prev = np.zeros(3)
    m_rot = np.zeros(3)
    m_tot = np.zeros(3)
    stand = np.zeros(N_STAND)
    inertia_axis = 1.0
    if on_stand:
        inertia_axis = mount_on_stand(options, axis, mass, inertia, arm, stand)
    elif one_axis:
        inertia_axis = inertia[axis, axis]
    # state
    s = state0.copy()
    euler0 = quat_to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])
    a1 = np.zeros(2)  # a one-axis plant's angle and rate
    if one_axis:
        a1[0] = euler0[axis]
        a1[1] = s[S_P + axis]
    # controller state, per loop
    integ = np.zeros(4)
    saved_integ = np.zeros(4)
    dfilt = np.zeros(4)
    prev_y = np.zeros(4)
    target = np.zeros(4)     # ArduPilot AC_PID's filtered target and error
    err_f = np.zeros(4)
    bq1 = np.zeros(4)        # PX4's D-term low-pass (IMU_DGYRO_CUTOFF) delay elements
    bq2 = np.zeros(4)
    first = True
    fw = gains[F0:]
    structure = int(fw[F_STRUCTURE])
    firmware = structure != STRUCTURE_CASCADE
    gyro_hz = fw[F_GYRO_HZ] if firmware and fw[F_GYRO_HZ] > 0.0 else options[O_GYRO_HZ]
    alpha_g = _alpha(dt, gyro_hz)
    # the firmwares low-pass the gyro with a second-order Butterworth (LowPassFilter2p)
    gyro_biquad = firmware and gyro_hz > 0.0
    gc = np.zeros(5)  # read in the loop from an array, as always: scalars round differently
    butterworth2(dt, gyro_hz, gc)
    # PX4's static gyro notches (IMU_GYRO_NF0/NF1), ahead of the low-pass
    nc = np.zeros((2, 5))
    notch_on = np.zeros(2, dtype=np.bool_)
    for j in range(2):
        nc[j, 0], nc[j, 1], nc[j, 2], nc[j, 3], nc[j, 4] = notch_coefficients(
            dt, fw[F_NOTCH + 2 * j], fw[F_NOTCH + 2 * j + 1])
        centre, width = fw[F_NOTCH + 2 * j], fw[F_NOTCH + 2 * j + 1]
        notch_on[j] = firmware and centre > 0.0 and width > 0.0 and centre < 0.5 / dt
    n1 = np.zeros((2, 3))
    n2 = np.zeros((2, 3))
    # ArduPilot's harmonic notch (INS_HNTCH_*): its shape fixed at the base frequency, its
    # centre following the throttle (up to 4 harmonics), ahead of the low-pass
    hn_on = structure == STRUCTURE_ARDUPILOT and fw[F_HNOTCH] > 0.0
    hn_a, hn_q = ap_notch_base_shape(fw, dt)
    hn_bits = int(fw[F_HNOTCH + 4]) if hn_on else 0
    hnc = np.zeros((4, 5))
    h1 = np.zeros((4, 3))
    h2 = np.zeros((4, 3))
    hn_throttle = fw[F_HOVER]
    # PX4's ESC-RPM notches (IMU_GYRO_DNF_*): per motor and harmonic, at its rotor's speed
    # (the speed curve at its duty: what the ESC reports), after the static ones
    dnf_h = min(int(fw[F_DNF]), 7) if structure == STRUCTURE_PX4 else 0
    dnc = np.zeros((n_motors, 7, 5))
    dn_on = np.zeros((n_motors, 7), dtype=np.bool_)
    dn1 = np.zeros((n_motors, 7, 3))
    dn2 = np.zeros((n_motors, 7, 3))
    dn_restart = np.zeros((n_motors, 7), dtype=np.bool_)
    gyro = np.zeros(3)
    g1 = np.zeros(3)
    g2 = np.zeros(3)
    alpha_d, alpha_t, alpha_e, biquad = loop_filters(gains, dt)
    rate_lim, acc_lim = angle_loop_limits(gains, options)
    quaternion_attitude = firmware and full and not inner_only
    att = np.zeros(3)  # the quaternion attitude law's: PX4 rate setpoints, ArduPilot errors
    p_yaw = gains[L_YAW * N_GAIN + G_OUTER]
    ap_yaw_limit = _AP_YAW_RATE / p_yaw if structure == STRUCTURE_ARDUPILOT and p_yaw > 0.0 \
        else 0.0
    yaw_w = min(max(fw[F_YAW_WEIGHT], 1e-4), 1.0)
    vz_up = fw[F_VZ_UP] if firmware and fw[F_VZ_UP] > 0.0 else options[O_VZ_SP_LIM]
    vz_down = fw[F_VZ_DOWN] if firmware and fw[F_VZ_DOWN] > 0.0 else options[O_VZ_SP_LIM]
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
    fixed_v = vmode == VOLTAGE_CONSTANT
    reduced = reduce_at_voltage(uparams, uoff, v0 if fixed_v else 0.0)
    tmax_now = np.zeros(n_units)
    tmin_now = np.zeros(n_units)
    act = np.zeros(n_act)
    demand = np.zeros(4)
    force = np.zeros(3)
    moment = np.zeros(3)
    thrust = np.zeros(n_units)
    meas = np.zeros(N_CHANNELS)
    last = np.zeros(N_CHANNELS)
    use = np.zeros(N_CHANNELS)
    true = np.zeros(N_CHANNELS)
    k1 = np.zeros(N_STATE)
    k2 = np.zeros(N_STATE)
    k3 = np.zeros(N_STATE)
    k4 = np.zeros(N_STATE)
    tmp = np.zeros(N_STATE)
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
            true[C_RATE + axis] = a1[1]
        else:
            if k == 0:
                euler = quat_to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])
            true[C_ROLL], true[C_PITCH], true[C_YAW] = euler[0], euler[1], euler[2]
            true[C_RATE], true[C_RATE + 1], true[C_RATE + 2] = s[S_P], s[S_P + 1], s[S_P + 2]
        true[C_ALT] = -s[S_Z]
        true[C_VZ] = s[S_VZ]
        # ------------------------------------------------------------------- sensors
        for c in range(N_CHANNELS):
            last[c] = meas[c]
            meas[c] = true[c] + noise_sd[c] * noise[k, c]
        if hn_bits:
            centre = ap_notch_centre(fw, hn_throttle)
            for hm in range(4):
                f = centre * (hm + 1)
                if hn_bits & (1 << hm) and f < 0.48 / dt:
                    (hnc[hm, 0], hnc[hm, 1], hnc[hm, 2], hnc[hm, 3],
                     hnc[hm, 4]) = ap_notch_coefficients(dt, f, hn_a, hn_q)
                else:
                    hnc[hm, 0] = 1.0  # off: a pass-through
                    hnc[hm, 1] = hnc[hm, 2] = hnc[hm, 3] = hnc[hm, 4] = 0.0
        for m in range(n_motors if dnf_h else 0):
            w = rotor_omega(rotor_c, m, d_act[m], voltage)
            for hm in range(dnf_h):
                f = w / (2.0 * np.pi) * (hm + 1)
                on = f > fw[F_DNF + 1] and f < 0.5 / dt
                if on:
                    (dnc[m, hm, 0], dnc[m, hm, 1], dnc[m, hm, 2], dnc[m, hm, 3],
                     dnc[m, hm, 4]) = notch_coefficients(dt, f, fw[F_DNF + 2])
                dn_restart[m, hm] = on and not dn_on[m, hm]
                dn_on[m, hm] = on
        for c in range(3):
            x = meas[C_RATE + c]
            for hm in range(4):
                if hn_bits & (1 << hm):
                    if first:
                        h1[hm, c] = h2[hm, c] = biquad_reset(x, hnc[hm, 0], hnc[hm, 1], hnc[hm, 2],
                                                           hnc[hm, 3], hnc[hm, 4])
                    x, h1[hm, c], h2[hm, c] = butterworth2_step(
                        x, h1[hm, c], hnc[hm, 3], h2[hm, c], hnc[hm, 4], hnc[hm, 0], hnc[hm, 1],
                        hnc[hm, 2])
            for j in range(2):
                if notch_on[j]:
                    if first:
                        n1[j, c] = n2[j, c] = biquad_reset(x, nc[j, 0], nc[j, 1], nc[j, 2],
                                                           nc[j, 3], nc[j, 4])
                    x, n1[j, c], n2[j, c] = butterworth2_step(
                        x, n1[j, c], nc[j, 3], n2[j, c], nc[j, 4], nc[j, 0], nc[j, 1], nc[j, 2])
            for m in range(n_motors if dnf_h else 0):
                for hm in range(dnf_h):
                    if dn_on[m, hm]:
                        if dn_restart[m, hm]:  # a notch switched on starts at its input
                            dn1[m, hm, c] = dn2[m, hm, c] = biquad_reset(
                                x, dnc[m, hm, 0], dnc[m, hm, 1], dnc[m, hm, 2], dnc[m, hm, 3],
                                dnc[m, hm, 4])
                        x, dn1[m, hm, c], dn2[m, hm, c] = butterworth2_step(
                            x, dn1[m, hm, c], dnc[m, hm, 3], dn2[m, hm, c], dnc[m, hm, 4],
                            dnc[m, hm, 0], dnc[m, hm, 1], dnc[m, hm, 2])
            if gyro_biquad:  # PX4/ArduPilot LowPassFilter2p, reset to the first sample
                if first:
                    g1[c] = g2[c] = butterworth2_reset(x, gc[0], gc[1], gc[2])
                gyro[c], g1[c], g2[c] = butterworth2_step(x, g1[c], gc[3], g2[c], gc[4], gc[0],
                                                          gc[1], gc[2])
            else:
                gyro[c] = x if first else low_pass(gyro[c], alpha_g, x)
            meas[C_RATE + c] = gyro[c]
        acc_meas = acc_up + noise_sd[C_ACC] * noise[k, C_ACC]
        # the values the controller uses (copied: an aliased array is reference-counted)
        delayed = options[O_DELAY] > 0.0 and not first
        for c in range(N_CHANNELS):
            use[c] = last[c] if delayed else meas[c]
        # ---------------------------------------------------------------- controller
        saved_integ[:] = integ
        if quaternion_attitude:  # the firmware's attitude law on all three axes at once
            qm = attitude.euler_quaternion(use[C_ROLL], use[C_PITCH], use[C_YAW])
            qd = attitude.euler_quaternion(reference[k, 0], reference[k, 1], reference[k, 2])
            if structure == STRUCTURE_PX4:
                att[0], att[1], att[2] = attitude.px4_rate_setpoints(
                    qm[0], qm[1], qm[2], qm[3], qd[0], qd[1], qd[2], qd[3], gains[G_OUTER],
                    gains[N_GAIN + G_OUTER], gains[L_YAW * N_GAIN + G_OUTER], fw[F_YAW_WEIGHT])
            else:
                att[0], att[1], att[2] = attitude.ardupilot_attitude_error(
                    qm[0], qm[1], qm[2], qm[3], qd[0], qd[1], qd[2], qd[3], ap_yaw_limit)
        # under fastmath's reassoc the order of the loads decides the rounding: the helpers
        # take their arguments in the order the loop has always read them (bit-identical runs)
        for lp in range(4):
            demand[lp] = 0.0
            if not active[lp]:
                continue
            b = lp * N_GAIN
            if lp < L_VERTICAL:  # angle -> rate
                if inner_only:
                    sp = reference[k, lp]
                else:
                    e_angle = _wrap(reference[k, lp] - use[lp])
                    if structure == STRUCTURE_ARDUPILOT:
                        if quaternion_attitude:
                            e_angle = att[lp]
                        elif lp == L_YAW and ap_yaw_limit > 0.0:
                            e_angle = clamp(e_angle, -ap_yaw_limit, ap_yaw_limit)
                        sp = sqrt_controller(e_angle, gains[b + G_OUTER], acc_lim[lp], dt)
                    elif quaternion_attitude:
                        sp = att[lp]
                    elif structure == STRUCTURE_PX4:
                        sp = px4_angle_law(gains[b + G_OUTER], yaw_w if lp == L_YAW else 1.0,
                                           e_angle)
                    else:
                        sp = gains[b + G_OUTER] * e_angle
                sp = clamp(sp, -rate_lim[lp], rate_lim[lp])
                y = use[C_RATE + lp]
            else:                # altitude -> vertical speed (NED)
                if inner_only:
                    sp = -reference[k, R_ALT]  # climb rate up -> NED vertical speed
                else:
                    sp = -gains[b + G_OUTER] * (reference[k, R_ALT] - use[C_ALT])
                sp = clamp(sp, -vz_up, vz_down)
                y = use[C_VZ]
                if structure == STRUCTURE_ARDUPILOT:  # velocity P -> acceleration target, up
                    sp = gains[b + G_MID] * (y - sp)
                    y = acc_meas
            ilim = gains[b + G_ILIM]
            if first:
                prev_y[lp] = y
            if structure == STRUCTURE_ARDUPILOT:  # AC_PID: filtered target and error, D on it
                if first:
                    target[lp] = sp
                    err_f[lp] = sp - y
                    dfilt[lp] = 0.0
                else:
                    last_err = err_f[lp]
                    target[lp] = low_pass(target[lp], alpha_t[lp], sp)
                    err_f[lp] = low_pass(err_f[lp], alpha_e[lp], target[lp] - y)
                    dfilt[lp] = low_pass(dfilt[lp], alpha_d[lp], (err_f[lp] - last_err) / dt)
                e = err_f[lp]
                integ[lp] = ac_pid_integrator(gains[b + G_I], limited[lp], integ[lp], e, ilim, dt)
                u = pid_output(gains[b + G_P], e, integ[lp], gains[b + G_D], dfilt[lp],
                               gains[b + G_FF], target[lp])
            else:                # D on the measurement
                err = sp - y
                rate_dot = -(y - prev_y[lp]) / dt
                prev_y[lp] = y
                if structure == STRUCTURE_PX4:  # RateControl: output first, then the integrator
                    dterm, bq1[lp], bq2[lp] = butterworth2_step(
                        rate_dot, bq1[lp], biquad[lp, 3], bq2[lp], biquad[lp, 4], biquad[lp, 0],
                        biquad[lp, 1], biquad[lp, 2])
                    u = pid_output(gains[b + G_P], err, integ[lp], gains[b + G_D], dterm,
                                   gains[b + G_FF], sp)
                    err, factor = px4_integrator_input(err, limited[lp], lp < L_VERTICAL)
                    integ[lp] = integrate(integ[lp], factor * gains[b + G_I], err, dt, ilim)
                else:
                    integ[lp] = integrate(integ[lp], gains[b + G_I], err, dt, ilim)
                    dfilt[lp] = low_pass(dfilt[lp], alpha_d[lp], rate_dot)
                    u = pid_output(gains[b + G_P], err, integ[lp], gains[b + G_D], dfilt[lp],
                                   gains[b + G_FF], sp)
            demand[lp] = clamp(u, -gains[b + G_OLIM], gains[b + G_OLIM])
        first = False
        tilt = np.cos(use[C_ROLL]) * np.cos(use[C_PITCH]) if full else 1.0
        # -------------------------------------------------------------------- mixer
        if open_loop:
            sat = 0
            for m in range(n_motors):
                d_cmd[m] = duty_in[k, m]
        elif structure == STRUCTURE_CASCADE:
            demand[L_VERTICAL] = cascade_collective(hover_thrust, demand[L_VERTICAL], tilt,
                                                    active[L_VERTICAL])
            sat = mix(pinv, act_unit, act_torque, umotors, ucoax, idle, volts, tmin, tmax,
                      single_tab, coax_tab, qrange, coax_base, demand, voltage, tmin_now,
                      tmax_now, act, thrust, d_cmd)
            if sat:
                integ[:] = saved_integ  # anti-windup: no integration while saturated
        elif structure == STRUCTURE_PX4:
            collective = px4_collective(demand[L_VERTICAL], fw[F_HOVER], tilt,
                                        active[L_VERTICAL], fw[F_THR_MIN], fw[F_THR_MAX])
            control[0], control[1], control[2] = demand[0], demand[1], demand[2]
            control[3] = collective
            sat = px4.allocate(px4_mix, px4_alloc, control, out, unallocated)
            for a in range(3):
                limited[a] = limit_sign(unallocated[a], 1e-6)
            # collective at its limit: block integration that pushes further (NED errors)
            limited[L_VERTICAL] = collective_limit(collective, fw[F_THR_MIN], fw[F_THR_MAX])
            for m in range(n_motors):  # THR_MDL_FAC, then the output range from idle
                d_cmd[m] = px4.output_duty(px4.command_for_thrust(out[m], fw[F_CURVE]),
                                           idle[m])
        else:
            hover = fw[F_HOVER]
            throttle = ardupilot_throttle(hover, demand[L_VERTICAL], active[L_VERTICAL], full,
                                          tilt)
            hn_throttle = throttle  # the harmonic notch follows it from the next sample
            batt = ardupilot_battery_ratio(voltage, rint, current, fw[F_BAT_MAX], fw[F_BAT_MIN])
            comp = 1.0 / ardupilot.lift_max(fw[F_CURVE], batt)
            sat = ardupilot.mix(ap_factors, demand[0], demand[1], demand[2], throttle,
                                ardupilot_avg_max(throttle, hover, fw[F_THR_MIX]), comp,
                                fw[F_YAW_HEADROOM], out, limited)
            for m in range(n_motors):
                d_cmd[m] = ardupilot.actuator_for_thrust(out[m], fw[F_CURVE], batt,
                                                         fw[F_SPIN_MIN], fw[F_SPIN_MAX])
        if sat:
            sat_steps += 1
        if options[O_FAIL_MOTOR] > 0.0 and k * dt >= options[O_FAIL_T0]:  # a motor failed:
            d_cmd[int(options[O_FAIL_MOTOR]) - 1] = 0.0                   # its output is dead
        for m in range(n_motors):
            d_cmd[m] = clamp(d_cmd[m], 0.0, 1.0)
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
                d_act[m] = motor_lag(d_act[m], d_cmd[m], k_rise, k_fall) if lag else d_cmd[m]
            voltage = battery_voltage(vmode, v0, v1, rint, current, (k * nsub + sub) * h,
                                      options[O_DURATION])
            if sub == 0 or lag or vmode != VOLTAGE_CONSTANT:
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
                if k * dt >= options[O_DIST_T0]:  # the scenario's step disturbance
                    moment[0] += options[O_DIST_L]
                    moment[1] += options[O_DIST_M]
                    moment[2] += options[O_DIST_N]
                    force[2] += options[O_DIST_FZ]
            if rotor_on:  # -dh/dt of the rotors over the sub-step: their spin-up reaction
                rotor_momentum(rotor_j, rotor_c, rotor_w, d_act, voltage, h_rot)
                if k == 0 and sub == 0:
                    h_prev[:] = h_rot
                for i in range(3):
                    m_rot[i] = -(h_rot[i] - h_prev[i]) / h
                    h_prev[i] = h_rot[i]
            for i in range(3):
                m_tot[i] = moment[i] + m_rot[i]
            if full:
                full_derivative(s, force, m_tot, inertia, inertia_inv, mass, h_rot, k1)
                for i in range(N_STATE):
                    tmp[i] = s[i] + 0.5 * h * k1[i]
                full_derivative(tmp, force, m_tot, inertia, inertia_inv, mass, h_rot, k2)
                for i in range(N_STATE):
                    tmp[i] = s[i] + 0.5 * h * k2[i]
                full_derivative(tmp, force, m_tot, inertia, inertia_inv, mass, h_rot, k3)
                for i in range(N_STATE):
                    tmp[i] = s[i] + h * k3[i]
                full_derivative(tmp, force, m_tot, inertia, inertia_inv, mass, h_rot, k4)
                for i in range(N_STATE):
                    s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                if sub == nsub - 1:  # RK4 keeps |q| to ~1e-12 per sub-step: once a period
                    nq = 1.0 / np.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2 + s[3] ** 2)
                    for i in range(4):
                        s[i] *= nq
            elif plant == PLANT_VERTICAL:
                acc = G0 + force[2] / mass
                s[S_Z], s[S_VZ] = vertical_step(s[S_Z], s[S_VZ], acc, h)
            else:
                mom = m_tot[axis]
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
        if full:
            acc_up = vertical_accel_up(s[S_QW], s[S_QX], s[S_QY], s[S_QZ], force[0], force[1],
                                       force[2], mass)
        elif plant == PLANT_VERTICAL:
            acc_up = -(G0 + force[2] / mass)
        # -------------------------------------------------------------- divergence
        if one_axis:
            bad = axis_diverged(a1[0], a1[1], axis == L_YAW, options[O_ANGLE_LIM],
                                options[O_RATE_LIM])
        else:
            # also the next step's true attitude (the vertical plant stays level)
            euler = quat_to_euler(s[S_QW], s[S_QX], s[S_QY], s[S_QZ])
            bad = attitude_diverged(euler[0], euler[1], s[S_P], s[S_P + 1], s[S_P + 2],
                                    options[O_ANGLE_LIM], options[O_RATE_LIM])
        if bad or not (abs(s[S_VZ]) < _VZ_DIVERGED):
            stable = 0
            steps = k + 1
            break
    if one_axis:  # the axis' angle back into the quaternion, the other angles as they were
        e = (a1[0] if axis == 0 else euler0[0], a1[0] if axis == 1 else euler0[1],
             a1[0] if axis == 2 else euler0[2])
        s[S_QW], s[S_QX], s[S_QY], s[S_QZ] = attitude.euler_quaternion(e[0], e[1], e[2])
        s[S_P + axis] = a1[1]
    return steps, stable, effort, cmd_noise, sat_steps, s


@njit(cache=True, parallel=True, error_model="numpy")
def run_batch(plant_arrays, gains, options, reference, noise, noise_sd, state0, rec_true,
              steps, stable, effort, cmd_noise, sat_steps):
    """`run` for every row of `gains` (candidates) in parallel, into the outputs
    (candidates,) and `rec_true` (candidates, n, N_CHANNELS); records true outputs only."""
    empty2 = np.zeros((0, 0))
    empty1 = np.zeros(0)
    empty_i = np.zeros(0, dtype=np.int8)
    for c in prange(gains.shape[0]):
        st, ok, ef, cn, sa, _ = run(plant_arrays, gains[c], options, reference, noise, noise_sd,
                                    state0, empty2, empty2, rec_true[c], empty2, empty2, empty1,
                                    empty_i)
        steps[c], stable[c], effort[c], cmd_noise[c], sat_steps[c] = st, ok, ef, cn, sa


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
        st, ok, ef, cn, sa, _ = run(plant_arrays, gains[c], options[v], reference, noise[v],
                                    noise_sd, state0, empty2, empty2, rec_true[c, v], empty2,
                                    empty2, empty1, empty_i)
        steps[c, v], stable[c, v], effort[c, v], cmd_noise[c, v], sat_steps[c, v] = (
            st, ok, ef, cn, sa)
