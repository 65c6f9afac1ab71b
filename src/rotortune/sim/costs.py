"""Costs of a simulated run, from its reference and response arrays.

Every function takes the reference `r` (n,) and responses `y` (candidates, n) (or one run,
(n,)), the control period `dt`, and the steps each candidate ran (`steps`, shorter when it
diverged); a diverging candidate costs infinity. Step-response measures (overshoot, rise and
settling time) are taken on the reference's first step, up to its next change.

Examples
--------
Two responses to a unit step at 0.5 s: a first-order lag (tau 0.1 s) and a second-order
response (20 rad/s, damping 0.3: 37 % overshoot):

>>> dt = 0.01
>>> t = np.arange(300) * dt
>>> s = np.maximum(t - 0.5, 0.0)  # time since the step
>>> r = np.where(t >= 0.5, 1.0, 0.0)
>>> lag = 1 - np.exp(-s / 0.1)
>>> wd = 20 * np.sqrt(1 - 0.3**2)
>>> ring = 1 - np.exp(-6 * s) * (np.cos(wd * s) + 6 / wd * np.sin(wd * s))
>>> y = np.vstack([lag, ring])
>>> overshoot(r, y, dt).round(3), rise_time(r, y, dt).round(3), settling_time(r, y, dt).round(3)
(array([0.   , 0.371]), array([0.22, 0.06]), array([0.3 , 0.51]))
>>> ise(r, y, dt).round(4), ise(r, y, dt, steps=[300, 120]).round(4)  # the second diverged
(array([0.0552, 0.0617]), array([0.0552,    inf]))
>>> {k: round(v, 4) for k, v in report(r, lag, dt).items()}
{'ise': 0.0552, 'iae': 0.1051, 'itae': 0.0625, 'overshoot': 0.0, 'rise_time_s': 0.22,
 'settling_time_s': 0.3}
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNSTABLE = np.inf


def _prep(r, y, steps):
    y = np.atleast_2d(np.asarray(y, dtype=float))
    n = y.shape[1]
    steps = np.full(len(y), n) if steps is None else np.asarray(steps)
    return np.asarray(r, dtype=float), y, steps, steps >= n


def ise(r, y, dt, steps=None) -> np.ndarray:
    """Integral of the squared error, sum (r - y)² dt (the method's squared error)."""
    r, y, steps, ok = _prep(r, y, steps)
    return np.where(ok, np.sum((r - y) ** 2, axis=1) * dt, UNSTABLE)


def iae(r, y, dt, steps=None) -> np.ndarray:
    """Integral of the absolute error."""
    r, y, steps, ok = _prep(r, y, steps)
    return np.where(ok, np.sum(np.abs(r - y), axis=1) * dt, UNSTABLE)


def itae(r, y, dt, steps=None) -> np.ndarray:
    """Integral of time times the absolute error."""
    r, y, steps, ok = _prep(r, y, steps)
    t = np.arange(y.shape[1]) * dt
    return np.where(ok, np.sum(t * np.abs(r - y), axis=1) * dt, UNSTABLE)


def first_step(r: np.ndarray) -> tuple[int, int, float, float] | None:
    """(start, end, initial, final) of the reference's first change, end exclusive at its
    next change; None for a constant reference."""
    change = np.flatnonzero(np.abs(np.diff(r)) > 1e-12)
    if len(change) == 0:
        return None
    k0 = change[0] + 1
    later = change[change >= k0]
    k1 = later[0] + 1 if len(later) else len(r)
    return k0, k1, float(r[k0 - 1]), float(r[k0])


def overshoot(r, y, dt, steps=None) -> np.ndarray:
    """Largest excursion beyond the first step's final value, as a fraction of the step."""
    r, y, steps, ok = _prep(r, y, steps)
    st = first_step(r)
    if st is None:
        return np.where(ok, 0.0, UNSTABLE)
    k0, k1, a, b = st
    sign = np.sign(b - a)
    peak = np.max(sign * (y[:, k0:k1] - b), axis=1) / abs(b - a)
    return np.where(ok, np.maximum(peak, 0.0), UNSTABLE)


def rise_time(r, y, dt, steps=None, lo: float = 0.1, hi: float = 0.9) -> np.ndarray:
    """Time from 10 % to 90 % of the first step (inf if never reached in its window)."""
    r, y, steps, ok = _prep(r, y, steps)
    st = first_step(r)
    if st is None:
        return np.where(ok, 0.0, UNSTABLE)
    k0, k1, a, b = st
    frac = (y[:, k0:k1] - a) / (b - a)
    t_lo = _first_true(frac >= lo)
    t_hi = _first_true(frac >= hi)
    return np.where(ok & (t_hi >= 0), (t_hi - t_lo) * dt, UNSTABLE)


def settling_time(r, y, dt, steps=None, band: float = 0.05) -> np.ndarray:
    """Time after the first step until the error stays within `band` of the step."""
    r, y, steps, ok = _prep(r, y, steps)
    st = first_step(r)
    if st is None:
        return np.where(ok, 0.0, UNSTABLE)
    k0, k1, a, b = st
    outside = np.abs(y[:, k0:k1] - b) > band * abs(b - a)
    last = np.where(outside.any(axis=1), outside.shape[1] - np.argmax(outside[:, ::-1], axis=1), 0)
    settled = last < outside.shape[1]
    return np.where(ok & settled, last * dt, UNSTABLE)


def _first_true(m: np.ndarray) -> np.ndarray:
    return np.where(m.any(axis=1), np.argmax(m, axis=1), -1)


@dataclass(frozen=True)
class CostWeights:
    """Weights of the composite cost.

    J = ISE / (reference energy) + overshoot * overshoot + command_noise * mean (delta duty)²
        + saturation * fraction of steps saturated + effort * mean duty².
    """

    overshoot: float = 0.05
    command_noise: float = 50.0
    saturation: float = 0.1
    effort: float = 0.0


def composite(r, y, dt, *, steps, n_motors: int, effort, command_noise, saturated_steps,
              weights: CostWeights = CostWeights()) -> np.ndarray:
    """The weighted composite cost of every candidate; infinity where it diverged."""
    r = np.asarray(r, dtype=float)
    y = np.atleast_2d(y)
    n = y.shape[1]
    energy = max(float(np.sum((r - r[0]) ** 2) * dt), 1e-12)
    j = ise(r, y, dt, steps) / energy + weights.overshoot * overshoot(r, y, dt, steps)
    j = j + run_terms(n, n_motors, effort=effort, command_noise=command_noise,
                      saturated_steps=saturated_steps, weights=weights)
    return np.where(np.isfinite(j), j, UNSTABLE)


def run_terms(n: int, n_motors: int, *, effort, command_noise, saturated_steps,
              weights: CostWeights = CostWeights()) -> np.ndarray:
    """The composite's terms that belong to the whole run rather than to one tracked axis:
    motor-command noise, time in saturation and effort, for a run of `n` steps. A run that
    scores several axes (the merged stage) counts them once."""
    return (weights.command_noise * np.asarray(command_noise, dtype=float) / (n * n_motors)
            + weights.saturation * np.asarray(saturated_steps, dtype=float) / n
            + weights.effort * np.asarray(effort, dtype=float) / (n * n_motors))


def report(r, y, dt) -> dict:
    """Every cost of one run, for reports and `--json` (floats; inf means unstable)."""
    return {"ise": float(ise(r, y, dt)[0]), "iae": float(iae(r, y, dt)[0]),
            "itae": float(itae(r, y, dt)[0]), "overshoot": float(overshoot(r, y, dt)[0]),
            "rise_time_s": float(rise_time(r, y, dt)[0]),
            "settling_time_s": float(settling_time(r, y, dt)[0])}
