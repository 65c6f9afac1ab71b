"""Unit models packed into flat float arrays and evaluated by numba-compiled scalar code.

This is the form the simulation kernels use: `pack` turns any `UnitModel` into one float64
array, `unit_output` evaluates one output at one point without allocating, and
`duty_for_thrust_path` inverts the thrust. The numpy ``evaluate`` of each model family is the
reference these are tested against.

Packed layout (indices into the array)::

    0      family: 0 polynomial, 1 Takagi-Sugeno
    1      motors: 1 single, 2 coaxial
    2..4   1.0 where thrust, torque, current are present
    5..7   validity lower (duty_upper, duty_lower, voltage); duty_lower 0 for single units;
           the voltage is the lowest evaluated as fitted (`ValidityBox.rule_v`)
    8..10  validity upper (the voltage: the highest evaluated as fitted)
    polynomial:  11..13 orders (o_upper, o_lower, o_voltage), then three coefficient blocks
                 of (o_upper+1)(o_lower+1)(o_voltage+1) values in C order
    Takagi-Sugeno: 11 rules R, 12 v_ref, then centres (R*2), inverse widths 1/s (R*2),
                 then three consequent blocks of R*4 values

Examples
--------
>>> from rotortune.pipeline.reference import reference_folder
>>> from rotortune.propulsion.model_file import load_model
>>> models = reference_folder("kruk") / "models"
>>> single, coax = load_model(models / "single.json"), load_model(models / "coaxial.json")
>>> p = pack(single)  # polynomial, one motor, orders (3, 0, 1)
>>> p.shape, p[:2], int(p[HEADER]), int(p[HEADER + 2])
((38,), array([0., 1.]), 3, 1)
>>> t, q, c = unit_forces(p, 0.6, 0.0, 23.1)
>>> round(t, 4), round(float(single.thrust(0.6, 23.1)[0]), 4)  # compiled, numpy reference
(7.0366, 7.0366)
>>> round(duty_for_thrust_path(p, t, 23.1, 1.0, 0.0), 6)
0.6
>>> pc = pack(coax)
>>> x = np.array([[0.6, 0.4, 23.1], [1.0, 1.0, 25.2]])
>>> evaluate_many(pc, x, THRUST).round(4), coax.evaluate(x).round(4)
(array([ 9.3045, 42.155 ]), array([ 9.3045, 42.155 ]))
>>> duty_for_thrust_many(pc, np.array([10.0, 20.0]), np.array([23.1, 23.1])).round(4)
array([0.5354, 0.7456])
"""
from __future__ import annotations

import numpy as np
from numba import njit

from rotortune.propulsion.model import OUTPUTS, UnitModel, path_direction
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

HEADER = 11
THRUST, TORQUE, CURRENT = 0, 1, 2


def pack(model: UnitModel) -> np.ndarray:
    """The flat float64 array of `model` for the compiled functions."""
    head = np.zeros(HEADER)
    head[1] = model.n_motors
    lo, hi = list(model.validity.lower), list(model.validity.upper)
    lo[-1], hi[-1] = model.validity.rule_v
    if model.n_motors == 1:
        lo.insert(1, 0.0)
        hi.insert(1, 0.0)
    head[5:8], head[8:11] = lo, hi
    for i, name in enumerate(OUTPUTS):
        head[2 + i] = float(name in model.outputs)
    if isinstance(model, PolynomialModel):
        orders = list(model.orders)
        if model.n_motors == 1:
            orders.insert(1, 0)
        shape = tuple(o + 1 for o in orders)
        blocks = [model.coefficients[k].reshape(shape).ravel() if k in model.outputs
                  else np.zeros(int(np.prod(shape))) for k in OUTPUTS]
        return np.concatenate([head, np.asarray(orders, float), *blocks])
    if isinstance(model, TakagiSugenoModel):
        head[0] = 1.0
        r = model.rules
        blocks = [model.consequents[k].ravel() if k in model.outputs else np.zeros(r * 4)
                  for k in OUTPUTS]
        return np.concatenate([head, [r, model.voltage_ref_v], model.centres.ravel(),
                               1.0 / model.widths.ravel(), *blocks])
    raise TypeError(f"cannot pack a {type(model).__name__}")


@njit(cache=True, error_model="numpy")
def _ts_sums(p, o, du, dl, v, shift):
    """Membership total and membership-weighted consequents of every output, with the
    memberships scaled by exp(-shift) (shift 0: plain; the largest exponent: log domain)."""
    r = int(p[o + HEADER])
    c0 = o + HEADER + 2
    w0 = c0 + 2 * r
    q0 = w0 + 2 * r
    dv = v - p[o + HEADER + 1]
    total = t = q = c = 0.0
    for i in range(r):
        a = (du - p[c0 + 2 * i]) * p[w0 + 2 * i]
        b = (dl - p[c0 + 2 * i + 1]) * p[w0 + 2 * i + 1]
        mu = np.exp(-0.5 * (a * a + b * b) - shift)
        total += mu
        k = q0 + 4 * i
        t += mu * (p[k] * du + p[k + 1] * dl + p[k + 2] * dv + p[k + 3])
        k += 4 * r
        q += mu * (p[k] * du + p[k + 1] * dl + p[k + 2] * dv + p[k + 3])
        k += 4 * r
        c += mu * (p[k] * du + p[k + 1] * dl + p[k + 2] * dv + p[k + 3])
    return total, t, q, c


@njit(cache=True, error_model="numpy")
def _ts_largest_exponent(p, o, du, dl):
    r = int(p[o + HEADER])
    c0 = o + HEADER + 2
    w0 = c0 + 2 * r
    best = -1e300
    for i in range(r):
        a = (du - p[c0 + 2 * i]) * p[w0 + 2 * i]
        b = (dl - p[c0 + 2 * i + 1]) * p[w0 + 2 * i + 1]
        best = max(best, -0.5 * (a * a + b * b))
    return best


@njit(cache=True, error_model="numpy")
def unit_output(p, du, dl, v, out):
    """One output (0 thrust, 1 torque, 2 current) of a packed model at (du, dl, v).

    `dl` is ignored by single units. Allocation-free; for use inside compiled loops.
    """
    return unit_forces_at(p, 0, du, dl, v)[out]


@njit(cache=True, error_model="numpy", inline="always")
def _voltage_terms(p, base, nc, o2, v):
    """Thrust, torque and current coefficients of one duty power: Horner in voltage over the
    three outputs' blocks (each `nc` long) of a single unit's packed polynomial."""
    ct = cq = cc = 0.0
    for k in range(o2, -1, -1):
        ct = ct * v + p[base + k]
        cq = cq * v + p[base + nc + k]
        cc = cc * v + p[base + 2 * nc + k]
    return ct, cq, cc


@njit(cache=True, error_model="numpy")
def _polynomial_all(p, o, du, dl, v):
    o0, o1, o2 = int(p[o + HEADER]), int(p[o + HEADER + 1]), int(p[o + HEADER + 2])
    nc = (o0 + 1) * (o1 + 1) * (o2 + 1)
    if o1 == 0:
        # single unit: Horner in duty over coefficients that are polynomials in voltage
        t = q = c = 0.0
        for i in range(o0, -1, -1):
            ct, cq, cc = _voltage_terms(p, o + HEADER + 3 + i * (o2 + 1), nc, o2, v)
            t = t * du + ct
            q = q * du + cq
            c = c * du + cc
        return t, q, c
    idx = o + HEADER + 3
    t = q = c = 0.0
    p0 = 1.0
    for _i in range(o0 + 1):
        p1 = p0
        for _j in range(o1 + 1):
            p2 = p1
            for _k in range(o2 + 1):
                t += p[idx] * p2
                q += p[idx + nc] * p2
                c += p[idx + 2 * nc] * p2
                idx += 1
                p2 *= v
            p1 *= dl
        p0 *= du
    return t, q, c


@njit(cache=True, error_model="numpy")
def _takagi_sugeno_all(p, o, du, dl, v):
    # One pass with plain exponentials; only far outside the data, where every membership
    # underflows, is it redone with the memberships normalised in the log domain.
    total, t, q, c = _ts_sums(p, o, du, dl, v, 0.0)
    if not total > 1e-200:
        total, t, q, c = _ts_sums(p, o, du, dl, v, _ts_largest_exponent(p, o, du, dl))
    return t / total, q / total, c / total


@njit(cache=True, error_model="numpy")
def unit_forces_at(params, offset, du, dl, v):
    """`unit_forces` of the model packed at `offset` in a concatenation of packed models
    (no array view is made: kernels call this in their inner loop). Beyond the bench's
    voltages: the voltage rule (`rotortune.propulsion.model.voltage_scale`)."""
    vc = min(max(v, params[offset + 7]), params[offset + 10])
    if params[offset] == 0.0:
        t, q, c = _polynomial_all(params, offset, du, dl, vc)
    else:
        t, q, c = _takagi_sugeno_all(params, offset, du, dl, vc)
    if vc != v:
        s = (v / vc) ** 2
        return t * s, q * s, c * s
    return t, q, c


@njit(cache=True, error_model="numpy")
def unit_forces(p, du, dl, v):
    """(thrust, torque, current) of a packed model at (du, dl, v) in one pass.

    Outputs the model does not have come out as 0. Allocation-free.
    """
    return unit_forces_at(p, 0, du, dl, v)


# ---- models reduced at a fixed voltage (kernels whose battery voltage is constant)
# One row per unit: [kind, count, values...]. kind 0: single polynomial unit, count = duty
# order + 1, then (thrust, torque, current) coefficients of every duty power, low to high, its
# voltage polynomial already evaluated; kind 1: Takagi-Sugeno, count = rules, then per rule
# (centre_u, centre_l, 1/width_u, 1/width_l) and per output (a_u, a_l, a_v * dv, a_0); kind 2:
# evaluated in full (`unit_forces_at`). The reduced evaluation gives the full one's values to
# rounding (same operations, the voltage products taken once).
RED_HEAD = 2
TS_RULE = 16


@njit(cache=True, error_model="numpy")
def _reduced_length(p, o):
    if p[o] == 0.0:
        if int(p[o + HEADER + 1]) != 0:
            return RED_HEAD
        return RED_HEAD + 3 * (int(p[o + HEADER]) + 1)
    return RED_HEAD + TS_RULE * int(p[o + HEADER])


@njit(cache=True, error_model="numpy")
def reduce_at_voltage(params, offsets, v):
    """(units, L) rows of the packed models (`offsets`: units + 1 starts) at voltage v, for
    `unit_forces_reduced`."""
    n = offsets.shape[0] - 1
    width = RED_HEAD
    for j in range(n):
        width = max(width, _reduced_length(params, offsets[j]))
    red = np.zeros((n, width))
    for j in range(n):
        p, o = params, offsets[j]
        # the voltage rule: evaluated at the nearest bench voltage, every output scaled
        vc = min(max(v, p[o + 7]), p[o + 10])
        s = (v / vc) ** 2 if vc != v else 1.0
        if p[o] == 0.0:
            o0, o1, o2 = int(p[o + HEADER]), int(p[o + HEADER + 1]), int(p[o + HEADER + 2])
            if o1 != 0:
                red[j, 0] = 2.0
                continue
            nc = (o0 + 1) * (o1 + 1) * (o2 + 1)
            red[j, 1] = o0 + 1
            for i in range(o0 + 1):
                ct, cq, cc = _voltage_terms(p, o + HEADER + 3 + i * (o2 + 1), nc, o2, vc)
                red[j, RED_HEAD + 3 * i] = ct * s
                red[j, RED_HEAD + 3 * i + 1] = cq * s
                red[j, RED_HEAD + 3 * i + 2] = cc * s
            continue
        r = int(p[o + HEADER])
        red[j, 0], red[j, 1] = 1.0, r
        c0 = o + HEADER + 2
        w0 = c0 + 2 * r
        q0 = w0 + 2 * r
        dv = vc - p[o + HEADER + 1]
        for i in range(r):
            b = RED_HEAD + TS_RULE * i
            red[j, b], red[j, b + 1] = p[c0 + 2 * i], p[c0 + 2 * i + 1]
            red[j, b + 2], red[j, b + 3] = p[w0 + 2 * i], p[w0 + 2 * i + 1]
            for out in range(3):
                k = q0 + 4 * i + 4 * r * out
                bo = b + 4 + 4 * out
                red[j, bo], red[j, bo + 1] = p[k] * s, p[k + 1] * s
                red[j, bo + 2], red[j, bo + 3] = p[k + 2] * dv * s, p[k + 3] * s
    return red


@njit(cache=True, error_model="numpy", inline="always")
def unit_forces_reduced(red, j, du, dl):
    """`unit_forces_at` of unit j from its row of `reduce_at_voltage` (the same values to
    rounding), with the voltage terms evaluated once; (nan, nan, nan) where the full
    evaluation is needed instead (a unit kept whole, or every Takagi-Sugeno membership
    underflowing). Calls nothing and is inlined: kernels call it in their inner loop, and a
    call with array arguments costs more than the evaluation (reference counting)."""
    kind = red[j, 0]
    if kind == 0.0:
        t = q = c = 0.0
        for i in range(int(red[j, 1]) - 1, -1, -1):
            b = RED_HEAD + 3 * i
            t = t * du + red[j, b]
            q = q * du + red[j, b + 1]
            c = c * du + red[j, b + 2]
        return t, q, c
    if kind == 1.0:
        total = t = q = c = 0.0
        for i in range(int(red[j, 1])):
            b = RED_HEAD + TS_RULE * i
            a = (du - red[j, b]) * red[j, b + 2]
            bb = (dl - red[j, b + 1]) * red[j, b + 3]
            mu = np.exp(-0.5 * (a * a + bb * bb))
            total += mu
            t += mu * (red[j, b + 4] * du + red[j, b + 5] * dl + red[j, b + 6] + red[j, b + 7])
            q += mu * (red[j, b + 8] * du + red[j, b + 9] * dl + red[j, b + 10] + red[j, b + 11])
            c += mu * (red[j, b + 12] * du + red[j, b + 13] * dl + red[j, b + 14]
                       + red[j, b + 15])
        if total > 1e-200:
            return t / total, q / total, c / total
    return np.nan, np.nan, np.nan


@njit(cache=True, error_model="numpy")
def duty_for_thrust_path(p, thrust, v, au, al):
    """Path parameter s in [0, 1] with thrust(s*au, s*al, v) = thrust.

    Bracketed secant search (Illinois variant): always inside [0, 1], returns 0 below the
    path's least thrust and 1 above its greatest.
    """
    return duty_for_thrust_line(p, thrust, v, 0.0, 0.0, au, al)


@njit(cache=True, error_model="numpy")
def duty_for_thrust_line(p, thrust, v, ou, ol, au, al):
    """Line parameter s in [0, 1] with thrust(ou + s*au, ol + s*al, v) = thrust: the duty
    path from (ou, ol) (the idle duties, or zero) in the direction (au, al).

    Bracketed secant search (Illinois variant): always inside [0, 1], returns 0 below the
    line's least thrust and 1 above its greatest.
    """
    s0, s1 = 0.0, 1.0
    f0 = unit_output(p, ou, ol, v, 0) - thrust
    f1 = unit_output(p, ou + au, ol + al, v, 0) - thrust
    # relative, so small thrusts are met as closely as large ones; the floor (a 1e-13 share
    # of the path's thrust span) only matters for targets near zero thrust
    tol = 1e-10 * abs(thrust) + 1e-13 * abs(f1 - f0)
    if f0 >= -tol:
        return 0.0  # at or below the path's least thrust (to rounding)
    if f1 <= tol:
        return 1.0  # at or above its greatest
    side = 0
    s = 0.5
    for _ in range(100):
        s = (s0 * f1 - s1 * f0) / (f1 - f0)
        if not (s0 < s < s1):
            s = 0.5 * (s0 + s1)
        f = unit_output(p, ou + s * au, ol + s * al, v, 0) - thrust
        if abs(f) < tol or s1 - s0 < 1e-13:
            return s
        if f > 0.0:
            s1, f1 = s, f
            if side == 1:
                f0 *= 0.5
            side = 1
        else:
            s0, f0 = s, f
            if side == -1:
                f1 *= 0.5
            side = -1
    return s


@njit(cache=True, error_model="numpy")
def coaxial_splits(p, thrust, v, du, dl, q, idle_u, idle_l):
    """Every split of a coaxial unit's duties, both at or above their idle duties
    (`idle_u`, `idle_l`; 0 for the whole range), that gives `thrust` at voltage v.

    Sweeps len(du) directions from the idle corner, from "upper only" (the lower at idle) to
    "lower only", inverts the thrust along each and keeps the ones that reach it; fills (du,
    dl, net torque q) of those, sorted by net torque, and returns how many there are (0: the
    thrust is out of reach).
    """
    n_dir = du.shape[0]
    n = 0
    for j in range(n_dir):
        th = 0.5 * np.pi * j / (n_dir - 1)
        a, b = np.cos(th), np.sin(th)
        m = max(a, b)
        a, b = (1.0 - idle_u) * (a / m), (1.0 - idle_l) * (b / m)
        s = duty_for_thrust_line(p, thrust, v, idle_u, idle_l, a, b)
        got, torque, _ = unit_forces(p, idle_u + s * a, idle_l + s * b, v)
        if abs(got - thrust) <= 1e-6 * max(1.0, abs(thrust)):
            du[n], dl[n], q[n] = idle_u + s * a, idle_l + s * b, torque
            n += 1
    order = np.argsort(q[:n])
    du[:n], dl[:n], q[:n] = du[:n][order], dl[:n][order], q[:n][order]
    return n


@njit(cache=True, error_model="numpy")
def evaluate_many(p, x, out):
    """`unit_output` over the rows of x (n, 2 or 3): (duty[, duty_lower], voltage)."""
    n = x.shape[0]
    y = np.empty(n)
    coaxial = x.shape[1] == 3
    for i in range(n):
        if coaxial:
            y[i] = unit_output(p, x[i, 0], x[i, 1], x[i, 2], out)
        else:
            y[i] = unit_output(p, x[i, 0], 0.0, x[i, 1], out)
    return y


@njit(cache=True, error_model="numpy")
def _duty_for_thrust_many(p, thrust, v, au, al):
    s = np.empty(thrust.shape[0])
    for i in range(thrust.shape[0]):
        s[i] = duty_for_thrust_path(p, thrust[i], v[i], au, al)
    return s


def duty_for_thrust_many(p: np.ndarray, thrust: np.ndarray, voltage: np.ndarray,
                         lower_ratio: float = 1.0) -> np.ndarray:
    """Path parameter for every (thrust, voltage) pair; see `UnitModel.duty_for_thrust`."""
    au, al = path_direction(lower_ratio) if p[1] == 2 else (1.0, 0.0)
    return _duty_for_thrust_many(p, np.ascontiguousarray(thrust, dtype=float),
                                 np.ascontiguousarray(voltage, dtype=float), au, al)
