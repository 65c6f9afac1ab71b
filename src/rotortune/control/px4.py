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

