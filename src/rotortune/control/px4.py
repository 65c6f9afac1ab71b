"""PX4's multicopter output path in the compiled loop: allocation, desaturation, thrust curve.

Normalised roll, pitch, yaw torque and collective thrust go through the normalised
pseudo-inverse of the rotor effectiveness (PX4's ``ControlAllocationPseudoInverse``) and
PX4's sequential desaturation with airmode off (``ControlAllocationSequentialDesaturation``:
collective only reduced, then roll, pitch, then yaw against a 15 % inflated upper bound);
each rotor's normalised thrust becomes its motor command through ``THR_MDL_FAC``
(``FunctionMotors``), and the command a duty on an output whose range starts at the motor's
idle (``PWM_MAIN_MINn``, `output_duty`). The parameter side (the matrices from
``CA_ROTORn_*``) is in `rotortune.firmware.px4`; its Python thrust curve and output range are
the test oracles of `command_for_thrust` and `output_duty`.

`allocate` is inlined into the kernel (``inline="always"``), so no call that takes arrays is
left there; its arithmetic is in scalar helpers. They set no fastmath option of their own, so
numba compiles each with the flags of the first function that calls it (its flag inheritance)
and keeps that version: compiled through the kernel they carry its ``contract`` flag and LLVM
fuses ``y + a x`` into one multiply-add, compiled from Python they do not. The kernel's
allocation and `allocate` called on its own therefore agree to about 1 ulp, not always to
the bit (tests/dynamics/test_firmware_paths.py).
"""
from __future__ import annotations

import numpy as np
from numba import njit

MINIMUM_YAW_MARGIN = 0.15  # ControlAllocationSequentialDesaturation.hpp
_WEAK = 0.2                # actuators with |column| below this do not desaturate
# the columns of the normalised mix
ROLL, PITCH, YAW, THRUST = 0, 1, 2, 3


@njit(cache=True, error_model="numpy")
def _axpy(y, a, x):
    """y + a x: one fused multiply-add when compiled with a fastmath caller's ``contract``
    flag (through the kernel), two roundings otherwise."""
    return y + a * x


@njit(cache=True, error_model="numpy")
def _minus(a, b):
    """a - b, as a scalar helper of `allocate` (flags as the module says)."""
    return a - b


@njit(cache=True, error_model="numpy")
def _tilt_thrust(m_roll, m_pitch, m_thrust, roll, pitch, thrust):
    """One rotor's share of roll, pitch and collective (yaw comes after desaturation)."""
    return m_roll * roll + m_pitch * pitch + m_thrust * thrust


@njit(cache=True, error_model="numpy")
def _widen(k_min, k_max, column_i, u_i, hi):
    """(k_min, k_max) widened by the gain along the column that brings one output back into
    [0, hi]; actuators with a weak column do not count."""
    if abs(column_i) < _WEAK:
        return k_min, k_max
    if u_i < 0.0:
        k = -u_i / column_i
        k_min = min(k_min, k)
        k_max = max(k_max, k)
    if u_i > hi:
        k = (hi - u_i) / column_i
        k_min = min(k_min, k)
        k_max = max(k_max, k)
    return k_min, k_max


@njit(cache=True, error_model="numpy")
def _net_gain(k_min, k_max, share):
    return share * (k_min + k_max)


# the sequential desaturation: the column moved along, whether it may raise the outputs, the
# upper bound; yaw joins the outputs just before its own pass
_COLUMNS = (THRUST, ROLL, PITCH, YAW, THRUST)
_INCREASE = (False, True, True, True, False)
_UPPER = (1.0, 1.0, 1.0, 1.0 + MINIMUM_YAW_MARGIN, 1.0)
_SHARES = (1.0, 0.5)  # each pass twice, the second by half


@njit(cache=True, error_model="numpy", inline="always")
def allocate(mix, alloc, control, u, unallocated):
    """Normalised rotor thrusts for a normalised control demand, PX4's sequence.

    Parameters
    ----------
    mix : (n, 4) normalised pseudo-inverse columns roll, pitch, yaw, thrust z (negative up)
    alloc : (4, n) its left inverse: the control a thrust vector delivers
    control : (4,) roll, pitch, yaw, thrust z demand
    u : (n,) out, the normalised rotor thrusts in [0, 1]
    unallocated : (4,) out, demanded minus delivered control after clipping to [0, 1]

    Returns
    -------
    bool
        True when some output was clipped or the demand not met.

    Examples
    --------
    A quad X, half thrust and a small roll demand: met; then more thrust than there is.

    >>> mix = np.array([[-0.5, 0.5, 0.5, -1.0], [0.5, -0.5, 0.5, -1.0],
    ...                 [0.5, 0.5, -0.5, -1.0], [-0.5, -0.5, -0.5, -1.0]])
    >>> u, unallocated = np.zeros(4), np.zeros(4)
    >>> allocate(mix, np.linalg.pinv(mix), np.array([0.1, 0.0, 0.0, -0.5]), u, unallocated)
    False
    >>> u.round(3).tolist()
    [0.45, 0.55, 0.55, 0.45]
    >>> allocate(mix, np.linalg.pinv(mix), np.array([0.0, 0.0, 0.0, -1.2]), u, unallocated)
    True
    >>> u.tolist(), round(float(unallocated[3]), 6)
    ([1.0, 1.0, 1.0, 1.0], -0.2)
    """
    # one function, no array-taking helpers: inlined into the kernel, each array argument of
    # an inlined function costs a reference count per step
    n = u.shape[0]
    for i in range(n):
        u[i] = _tilt_thrust(mix[i, ROLL], mix[i, PITCH], mix[i, THRUST], control[ROLL],
                            control[PITCH], control[THRUST])
    for step in range(len(_COLUMNS)):
        col = _COLUMNS[step]
        if col == YAW:
            for i in range(n):
                u[i] = _axpy(u[i], control[YAW], mix[i, YAW])
        hi = _UPPER[step]
        for share in _SHARES:  # slide u along the column to reduce saturation
            k_min = 0.0
            k_max = 0.0
            for i in range(n):
                k_min, k_max = _widen(k_min, k_max, mix[i, col], u[i], hi)
            g = _net_gain(k_min, k_max, share)
            if share == 1.0 and g < 0.0 and not _INCREASE[step]:
                break  # the collective is only ever reduced
            for i in range(n):
                u[i] = _axpy(u[i], g, mix[i, col])
    for i in range(n):
        u[i] = min(max(u[i], 0.0), 1.0)
    short = False
    for a in range(4):
        got = 0.0
        for i in range(n):
            got = _axpy(got, u[i], alloc[a, i])
        unallocated[a] = _minus(control[a], got)
        short = short or abs(unallocated[a]) > 1e-4
    return short


@njit(cache=True, error_model="numpy", inline="always")
def output_duty(command, idle):
    """The duty of a motor command u on an output whose range starts at the motor's idle
    (``PWM_MAIN_MINn`` at idle, ``PWM_MAIN_MAXn`` at full duty): idle + (1 - idle) u, the
    command held to [0, 1] as the output driver holds it (never below idle).

    Examples
    --------
    >>> output_duty(0.0, 0.13), output_duty(1.0, 0.13), round(output_duty(0.5, 0.13), 6)
    (0.13, 1.0, 0.565)
    """
    # inlined into the kernel; its arithmetic in `_axpy` and `_minus`, which take the flags
    # of their first caller (the module's docstring): the kernel's duties are this
    # function's to about 1 ulp
    return _axpy(idle, _minus(1.0, idle), min(max(command, 0.0), 1.0))


@njit(cache=True, error_model="numpy")
def command_for_thrust(thrust, factor):
    """Motor command for normalised thrust under ``THR_MDL_FAC`` = `factor`:
    thrust = factor u² + (1 - factor) u (PX4's FunctionMotors).

    Examples
    --------
    >>> command_for_thrust(0.25, 1.0), command_for_thrust(0.25, 0.0)
    (0.5, 0.25)
    """
    if thrust <= 0.0:
        return 0.0
    if factor <= 0.0:
        return thrust
    b = 1.0 - factor
    return -b / (2.0 * factor) + np.sqrt(b * b / (4.0 * factor * factor) + thrust / factor)
