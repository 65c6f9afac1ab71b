"""The mixer: roll, pitch, yaw torque and collective thrust demands to the duty of every motor.

Demands go through the weighted pseudo-inverse of the real geometry's effectiveness matrix to
unit thrusts (and coaxial net torques); when a unit would leave its range (from its thrust
with every motor at idle to its full thrust), the collective gives way first and only then
the attitude demand is scaled down (attitude authority before collective). Each unit's thrust
(and torque) becomes duty through its inverted model, read from tables built once per
vehicle over the battery range; no motor is ever given less than its idle duty (spin-min).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from rotortune.propulsion.compiled import (
    coaxial_splits,
    duty_for_thrust_line,
    duty_for_thrust_path,
    pack,
    unit_forces,
)
from rotortune.propulsion.model import path_direction

N_VOLT = 7      # voltage levels of the inverse tables
N_THRUST = 65   # thrust nodes, uniform in sqrt of the share of the thrust range: duty ~ sqrt
N_TORQUE = 33   # coaxial net-torque nodes across the range available at a thrust
N_SPLIT = 91    # duty-split directions swept to find that range


@dataclass(frozen=True)
class InverseTables:
    """Inverse unit models on grids, for every unit of a vehicle.

    Attributes
    ----------
    voltage_v : ndarray (N_VOLT,)
        Uniform voltage grid.
    thrust_max : ndarray (units, N_VOLT)
        Thrust at full duty.
    thrust_min : ndarray (units, N_VOLT)
        Thrust with every motor of the unit at its idle duty (at least 0): the least the
        unit gives in flight. The thrust nodes are ``thrust_min + u² (thrust_max -
        thrust_min)``, u uniform in [0, 1].
    single_duty : ndarray (units, N_VOLT, N_THRUST)
        Duty at each thrust node, at or above idle (single units; zero rows for coaxial
        ones).
    coax_duty : ndarray (units, N_VOLT, N_THRUST, N_TORQUE, 2)
        (upper, lower) duty at each thrust node and net torque at fraction of the range,
        both at or above their idle duties.
    coax_range : ndarray (units, N_VOLT, N_THRUST, 2)
        Net torque (min, max) available at each thrust node.
    coax_base : ndarray (units, N_VOLT, N_THRUST)
        Net torque of a coaxial unit's own split at each thrust node: 0 for units that split
        by torque, the torque of the fixed duty ratio for units that split by ratio (yaw then
        adds differential duty around it).
    """

    voltage_v: np.ndarray
    thrust_max: np.ndarray
    thrust_min: np.ndarray
    single_duty: np.ndarray
    coax_duty: np.ndarray
    coax_range: np.ndarray
    coax_base: np.ndarray


@njit(cache=True, error_model="numpy")
def _fill_unit(p, coaxial, volts, tmax, tmin, single, coax, qrange, base, au, al, iu, il):
    n_v = volts.shape[0]
    du, dl, qs = np.empty(N_SPLIT), np.empty(N_SPLIT), np.empty(N_SPLIT)
    if not coaxial:
        il = 0.0
    for i in range(n_v):
        v = volts[i]
        tmax[i] = unit_forces(p, 1.0, 1.0 if coaxial else 0.0, v)[0]
        tmin[i] = max(unit_forces(p, iu, il, v)[0], 0.0)
        for k in range(N_THRUST):
            u = k / (N_THRUST - 1)
            thrust = tmin[i] + u * u * (tmax[i] - tmin[i])
            if not coaxial:  # along the duty from idle up
                single[i, k] = iu + duty_for_thrust_line(p, thrust, v, iu, 0.0, 1.0 - iu,
                                                         0.0) * (1.0 - iu)
                continue
            if au > 0.0 or al > 0.0:  # the fixed ratio's torque, its duties held at idle
                s_ratio = duty_for_thrust_path(p, thrust, v, au, al)
                base[i, k] = unit_forces(p, max(s_ratio * au, iu), max(s_ratio * al, il), v)[1]
            n_ok = coaxial_splits(p, thrust, v, du, dl, qs, iu, il)
            if n_ok == 0:  # only full duty on both comes this close
                du[0], dl[0] = 1.0, 1.0
                qs[0] = unit_forces(p, 1.0, 1.0, v)[1]
                n_ok = 1
            q_ok, du_ok, dl_ok = qs[:n_ok], du[:n_ok], dl[:n_ok]
            qrange[i, k, 0], qrange[i, k, 1] = q_ok[0], q_ok[-1]
            for n in range(N_TORQUE):
                q = q_ok[0] + (q_ok[-1] - q_ok[0]) * n / (N_TORQUE - 1)
                coax[i, k, n, 0] = np.interp(q, q_ok, du_ok)
                coax[i, k, n, 1] = np.interp(q, q_ok, dl_ok)


def build_inverse_tables(models, voltage_range_v: tuple[float, float],
                         lower_ratios=None, idle=None) -> InverseTables:
    """Tables of every unit's inverse model over `voltage_range_v` (min, max).

    `lower_ratios`: per unit, None (split by torque) or the lower/upper duty ratio of a
    unit that splits by ratio. `idle`: per unit, the idle duty of each of its motors
    (default none: the whole duty range).
    """

    volts = np.linspace(voltage_range_v[0], voltage_range_v[1], N_VOLT)
    n = len(models)
    tmax = np.zeros((n, N_VOLT))
    tmin = np.zeros((n, N_VOLT))
    single = np.zeros((n, N_VOLT, N_THRUST))
    coax = np.zeros((n, N_VOLT, N_THRUST, N_TORQUE, 2))
    qrange = np.zeros((n, N_VOLT, N_THRUST, 2))
    base = np.zeros((n, N_VOLT, N_THRUST))
    ratios = lower_ratios or [None] * n
    idles = idle or [(0.0, 0.0)] * n
    for j, model in enumerate(models):
        au, al = (0.0, 0.0) if ratios[j] is None else path_direction(ratios[j])
        iu, il = (tuple(idles[j]) + (0.0,))[:2]
        _fill_unit(pack(model), model.kind == "coaxial", volts, tmax[j], tmin[j], single[j],
                   coax[j], qrange[j], base[j], au, al, float(iu), float(il))
    return InverseTables(volts, tmax, tmin, single, coax, qrange, base)


@njit(cache=True, error_model="numpy", inline="always")
def _volt_index(volts, v):
    n = volts.shape[0]
    x = (v - volts[0]) / (volts[n - 1] - volts[0]) * (n - 1)
    x = min(max(x, 0.0), n - 1.0)
    i = min(int(x), n - 2)
    return i, x - i


@njit(cache=True, error_model="numpy")
def unit_thrust_max(volts, tmax, j, v):
    """Full-duty thrust of unit j at voltage v (interpolated)."""
    i, f = _volt_index(volts, v)
    return tmax[j, i] * (1 - f) + tmax[j, i + 1] * f


@njit(cache=True, error_model="numpy", inline="always")
def _thrust_node(t, t_min, tm):
    span = tm - t_min
    u = np.sqrt(min(max((t - t_min) / span, 0.0), 1.0)) if span > 0 else 0.0
    x = u * (N_THRUST - 1)
    k = min(int(x), N_THRUST - 2)
    return k, x - k


@njit(cache=True, error_model="numpy", inline="always")
def _single_at(table, j, i, f, k, g):
    lo = table[j, i, k] * (1 - g) + table[j, i, k + 1] * g
    hi = table[j, i + 1, k] * (1 - g) + table[j, i + 1, k + 1] * g
    return lo * (1 - f) + hi * f


@njit(cache=True, error_model="numpy", inline="always")
def _range_at(qrange, j, i, f, k, g, side):
    lo = qrange[j, i, k, side] * (1 - g) + qrange[j, i, k + 1, side] * g
    hi = qrange[j, i + 1, k, side] * (1 - g) + qrange[j, i + 1, k + 1, side] * g
    return lo * (1 - f) + hi * f


@njit(cache=True, error_model="numpy", inline="always")
def _coax_pair(table, j, i, f, k, g, n, h):
    """(upper, lower) duty read at once: both sides share every interpolation weight."""
    w00, w01, w10, w11 = (1 - g) * (1 - h), (1 - g) * h, g * (1 - h), g * h
    up = lo = 0.0
    for s in range(2):  # scalar reads: no array views (each would be reference-counted)
        ii = i + s
        wv = 1.0 - f if s == 0 else f
        up += wv * (w00 * table[j, ii, k, n, 0] + w01 * table[j, ii, k, n + 1, 0]
                    + w10 * table[j, ii, k + 1, n, 0] + w11 * table[j, ii, k + 1, n + 1, 0])
        lo += wv * (w00 * table[j, ii, k, n, 1] + w01 * table[j, ii, k, n + 1, 1]
                    + w10 * table[j, ii, k + 1, n, 1] + w11 * table[j, ii, k + 1, n + 1, 1])
    return up, lo


@njit(cache=True, error_model="numpy")
def _coax_at(table, j, i, f, k, g, n, h, side):
    a = (table[j, i, k, n, side] * (1 - h) + table[j, i, k, n + 1, side] * h) * (1 - g) + (
        table[j, i, k + 1, n, side] * (1 - h) + table[j, i, k + 1, n + 1, side] * h) * g
    b = (table[j, i + 1, k, n, side] * (1 - h) + table[j, i + 1, k, n + 1, side] * h) * (1 - g) + (
        table[j, i + 1, k + 1, n, side] * (1 - h) + table[j, i + 1, k + 1, n + 1, side] * h) * g
    return a * (1 - f) + b * f


@njit(cache=True, error_model="numpy", inline="always")
def _node_at(volts, tmin, tmax, j, thrust, v):
    """(voltage index, weight, thrust node, weight) of unit j's `thrust` at voltage v."""
    i, f = _volt_index(volts, v)
    k, g = _thrust_node(thrust, tmin[j, i] * (1 - f) + tmin[j, i + 1] * f,
                        tmax[j, i] * (1 - f) + tmax[j, i + 1] * f)
    return i, f, k, g


@njit(cache=True, error_model="numpy")
def single_duty(volts, tmin, tmax, table, j, thrust, v):
    """Duty of single unit j for `thrust` at voltage v, by bilinear table lookup.

    Both voltage levels are read at the same fraction of their own thrust range, so full
    thrust maps to full duty and the least thrust to idle at every voltage.
    """
    i, f, k, g = _node_at(volts, tmin, tmax, j, thrust, v)
    return _single_at(table, j, i, f, k, g)


@njit(cache=True, error_model="numpy")
def coax_torque_range(volts, tmin, tmax, qrange, j, thrust, v):
    """Net torque (min, max) coaxial unit j can make at `thrust` and voltage v."""
    i, f, k, g = _node_at(volts, tmin, tmax, j, thrust, v)
    return _range_at(qrange, j, i, f, k, g, 0), _range_at(qrange, j, i, f, k, g, 1)


def _torque_node(torque, lo, hi):
    x = 0.0 if hi - lo < 1e-12 else (torque - lo) / (hi - lo)
    x = min(max(x, 0.0), 1.0) * (N_TORQUE - 1)
    n = min(int(x), N_TORQUE - 2)
    return n, x - n


_torque_node = njit(cache=True, error_model="numpy", inline="always")(_torque_node)


@njit(cache=True, error_model="numpy")
def coax_duty(volts, tmin, tmax, qrange, table, j, thrust, torque, v):
    """(upper, lower) duty of coaxial unit j for `thrust` and net `torque` at voltage v.

    Read at the same fraction of the thrust range on both voltage levels, and at the same
    fraction of the torque range available at that thrust.
    """
    i, f, k, g = _node_at(volts, tmin, tmax, j, thrust, v)
    n, h = _torque_node(torque, _range_at(qrange, j, i, f, k, g, 0),
                        _range_at(qrange, j, i, f, k, g, 1))
    return _coax_at(table, j, i, f, k, g, n, h, 0), _coax_at(table, j, i, f, k, g, n, h, 1)


@njit(cache=True, error_model="numpy", inline="always")
def _collective_interval(pinv, act_unit, act_torque, tmin_now, tmax_now, demand, alpha):
    """Collective thrusts that keep every thrust actuator in [idle thrust, max] with the
    attitude demand scaled by alpha; empty (lo > hi) when there is none."""
    lo, hi = -1e300, 1e300
    for j in range(pinv.shape[0]):
        if act_torque[j]:
            continue
        a = alpha * (pinv[j, 0] * demand[0] + pinv[j, 1] * demand[1] + pinv[j, 2] * demand[2])
        b = pinv[j, 3]
        t0, tm = tmin_now[act_unit[j]], tmax_now[act_unit[j]]
        if b > 1e-12:
            lo = max(lo, (t0 - a) / b)
            hi = min(hi, (tm - a) / b)
        elif a < t0 - 1e-12 or a > tm + 1e-12:
            return 1.0, 0.0
    return lo, hi


@njit(cache=True, error_model="numpy", inline="always")
def allocate(pinv, act_unit, act_torque, tmin_now, tmax_now, demand, out):
    """Actuator values for a demand [L, M, N, T], attitude before collective.

    The collective is moved as little as possible to keep every unit in its thrust range
    (from its thrust at idle to its full thrust) with the full attitude demand; only if no
    collective does, the attitude demand is scaled down (bisection on the largest feasible
    scale). Coaxial net torques are limited by the caller, which knows each unit's range at
    its thrust.

    Parameters
    ----------
    pinv : (m, 4) weighted pseudo-inverse of the control effectiveness
    act_unit, act_torque : (m,) unit of each actuator; 1 where it is a coaxial net torque
    tmin_now : (units,) thrust of every unit with its motors at idle now
    tmax_now : (units,) full-duty thrust of every unit now
    demand : (4,) roll, pitch, yaw torque (N·m) and collective thrust (N)
    out : (m,) written with unit thrusts (N) and coaxial net torques (N·m)

    Returns
    -------
    int
        1 if the demand had to be changed (saturated), else 0.
    """
    alpha = 1.0
    lo, hi = _collective_interval(pinv, act_unit, act_torque, tmin_now, tmax_now, demand, 1.0)
    if lo > hi:
        a0, a1 = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (a0 + a1)
            l2, h2 = _collective_interval(pinv, act_unit, act_torque, tmin_now, tmax_now,
                                          demand, mid)
            if l2 <= h2:
                a0 = mid
            else:
                a1 = mid
        alpha = a0
        lo, hi = _collective_interval(pinv, act_unit, act_torque, tmin_now, tmax_now, demand,
                                      alpha)
    collective = min(max(demand[3], lo), hi)
    saturated = 1 if (alpha < 1.0 or collective != demand[3]) else 0
    for j in range(pinv.shape[0]):
        out[j] = alpha * (pinv[j, 0] * demand[0] + pinv[j, 1] * demand[1]
                          + pinv[j, 2] * demand[2]) + pinv[j, 3] * collective
        if not act_torque[j]:
            out[j] = min(max(out[j], tmin_now[act_unit[j]]), tmax_now[act_unit[j]])
    return saturated


@njit(cache=True, error_model="numpy", inline="always")
def mix(pinv, act_unit, act_torque, umotors, ucoax, idle, volts, tmin, tmax, single_tab,
        coax_tab, qrange, coax_base, demand, voltage, tmin_now, tmax_now, act, thrust, duty):
    """Demand [L, M, N, T] at `voltage` to the duty of every motor; returns 1 if saturated.

    Fills `act` (actuator values after desaturation and coaxial torque limits), `thrust`
    (per unit) and `duty` (per motor, in [idle, 1]: `idle` per motor). Work arrays are the
    caller's, so this allocates nothing inside the kernels.
    """
    n_units = ucoax.shape[0]
    i, f = _volt_index(volts, voltage)
    for j in range(n_units):
        tmin_now[j] = tmin[j, i] * (1 - f) + tmin[j, i + 1] * f
        tmax_now[j] = tmax[j, i] * (1 - f) + tmax[j, i + 1] * f
    sat = allocate(pinv, act_unit, act_torque, tmin_now, tmax_now, demand, act)
    for a in range(act.shape[0]):
        if act_torque[a] == 0:
            thrust[act_unit[a]] = act[a]
    for a in range(act.shape[0]):
        j = act_unit[a]
        k, g = _thrust_node(thrust[j], tmin_now[j], tmax_now[j])
        if act_torque[a] == 0:
            if ucoax[j] == 0:
                m = umotors[j, 0]
                duty[m] = min(max(_single_at(single_tab, j, i, f, k, g), idle[m]), 1.0)
            continue
        lo = _range_at(qrange, j, i, f, k, g, 0)
        hi = _range_at(qrange, j, i, f, k, g, 1)
        base = (coax_base[j, i, k] * (1 - g) + coax_base[j, i, k + 1] * g) * (1 - f) + (
            coax_base[j, i + 1, k] * (1 - g) + coax_base[j, i + 1, k + 1] * g) * f
        q = min(max(base + act[a], lo), hi)
        if q != base + act[a]:
            sat = 1
            act[a] = q - base
        n, h = _torque_node(q, lo, hi)
        up, low = _coax_pair(coax_tab, j, i, f, k, g, n, h)
        mu, ml = umotors[j, 0], umotors[j, 1]
        duty[mu] = min(max(up, idle[mu]), 1.0)
        duty[ml] = min(max(low, idle[ml]), 1.0)
    return sat


def mix_for(cv, demand, voltage_v: float):
    """`mix` for a `CompiledVehicle` from Python: (duty per motor, actuators, saturated).

    Parameters
    ----------
    cv : CompiledVehicle
    demand : (4,) roll, pitch, yaw torque (N·m) and collective thrust (N)
    voltage_v : battery voltage

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> from rotortune.dynamics.compile import compile_vehicle
    >>> cv = compile_vehicle(load_vehicle("kruk"))
    >>> duty, act, saturated = mix_for(cv, [0.0, 0.0, 0.0, cv.hover_thrust_n], 23.1)
    >>> duty.round(3), saturated
    (array([0.742, 0.742, 0.728, 0.703, 0.691, 0.69 , 0.703, 0.728]), False)
    >>> round(float(act[:cv.n_units].sum()), 3), round(cv.hover_thrust_n, 3)  # unit thrusts
    (77.473, 77.473)

    A roll torque beyond the authority: the collective gives way, then the roll demand; the
    motors on the low side stay at their idle (0.13 for the single units), never stop.

    >>> duty, act, saturated = mix_for(cv, [50.0, 0.0, 0.0, cv.hover_thrust_n], 23.1)
    >>> duty.round(3), saturated, round(float(act[:cv.n_units].sum()), 3)
    (array([0.712, 0.742, 0.13 , 0.158, 0.69 , 0.661, 0.961, 1.   ]), True, 74.319)
    >>> bool(np.all(duty >= cv.idle_duty))
    True
    """
    t = cv.tables
    act = np.zeros(cv.pinv.shape[0])
    duty = np.zeros(cv.n_motors)
    sat = mix(cv.pinv, cv.act_unit, cv.act_torque, cv.unit_motors, cv.unit_coaxial,
              cv.idle_duty, t.voltage_v, t.thrust_min, t.thrust_max, t.single_duty, t.coax_duty,
              t.coax_range, t.coax_base, np.asarray(demand, dtype=float), float(voltage_v),
              np.zeros(cv.n_units), np.zeros(cv.n_units), act, np.zeros(cv.n_units), duty)
    return duty, act, bool(sat)
