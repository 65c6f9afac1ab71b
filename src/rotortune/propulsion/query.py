"""One unit model at one operating point, with where it extrapolates and why.

`model_point` is what ``rotortune model eval`` prints: how a user checks a model by hand
before trusting it in a simulation.

Examples
--------
>>> from rotortune.pipeline.reference import reference_folder
>>> from rotortune.propulsion.model_file import load_model
>>> coax = load_model(reference_folder("kruk") / "models" / "coaxial.json")
>>> p = model_point(coax, (0.6, 0.6), 23.1)
>>> round(p["thrust_n"], 2), round(p["torque_nm"], 4), round(p["current_a"], 2), p["rpm"]
(12.74, -0.0011, 7.76, [5135.8, 5135.8])
>>> p["extrapolated"], p["reasons"]
(False, [])
>>> p = model_point(coax, (1.0, 1.0), 26.0)
>>> round(p["thrust_n"], 2), p["extrapolated"]
(44.87, True)
>>> print(p["reasons"][0])
voltage 26 V above the bench's 20.44-25.21 V: evaluated at 25.21 V and scaled by (V /
V_edge)^2 = 1.064
>>> model_point(coax, (0.5,), 23.1)
Traceback (most recent call last):
    ...
rotortune.core.errors.InputError: parameter 'duty': a coaxial unit takes 2 duties
(upper,lower), got 1
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from rotortune.bench.speed import speed_at
from rotortune.core.errors import InputError
from rotortune.propulsion.model import OUTPUTS, UnitModel, support_distance, voltage_scale

#: rad/s -> rpm
_RPM = 60.0 / (2.0 * math.pi)


def model_point(model: UnitModel, duty: Sequence[float], voltage_v: float) -> dict[str, Any]:
    """A unit model's outputs at (duty[, duty_lower], voltage), and whether it extrapolates.

    Parameters
    ----------
    model : UnitModel
    duty : sequence of float
        One duty (single unit) or the upper and lower duties (coaxial), in [0, 1].
    voltage_v : float
        Supply voltage, V.

    Returns
    -------
    dict
        ``kind``, ``family``, ``duty``, ``voltage_v``; ``thrust_n``, ``torque_nm``,
        ``current_a`` (None where the model has no such output), ``rpm`` (per motor, from
        the bench's speed fit; None where the bench had no speed sensor); ``extrapolated``
        and ``reasons`` (every way the point lies beyond the bench data).

    Raises
    ------
    InputError
        A duty count that is not the unit's, a duty outside [0, 1] or a voltage <= 0.
    """
    duty = tuple(float(d) for d in duty)
    if len(duty) != model.n_motors:
        raise InputError(f"a {model.kind} unit takes {model.n_motors} "
                         f"dut{'y' if model.n_motors == 1 else 'ies (upper,lower)'}, "
                         f"got {len(duty)}", parameter="duty")
    if not all(0.0 <= d <= 1.0 for d in duty):
        raise InputError(f"duties must lie in [0, 1], got {', '.join(f'{d:g}' for d in duty)}",
                         parameter="duty")
    if not (math.isfinite(voltage_v) and voltage_v > 0):
        raise InputError(f"the voltage must be a positive number of volts, got {voltage_v:g}",
                         parameter="voltage_v")
    x = np.array([[*duty, float(voltage_v)]])
    out: dict[str, Any] = {"kind": model.kind, "family": model.family, "duty": list(duty),
                           "voltage_v": float(voltage_v)}
    for name in OUTPUTS:
        out[name] = float(model.evaluate(x, name)[0]) if name in model.outputs else None
    speeds = model.rotor_speed
    out["rpm"] = None if speeds is None else [
        None if c is None else round(float(speed_at(c, d, voltage_v)) * _RPM, 1)
        for c, d in zip(speeds, duty)]
    out["reasons"] = _reasons(model, x[0])
    out["extrapolated"] = bool(out["reasons"])
    return out


def _reasons(model: UnitModel, x: np.ndarray) -> list[str]:
    box = model.validity
    names = model.inputs
    reasons = []
    for i, name in enumerate(names[:-1]):
        if x[i] < box.lower[i] - 1e-9 or x[i] > box.upper[i] + 1e-9:
            reasons.append(f"{name} {x[i]:g} beyond the bench's {box.lower[i]:g}-"
                           f"{box.upper[i]:g}")
    v, lo, hi = x[-1], box.lower[-1], box.upper[-1]
    if v < lo - 1e-9 * max(1.0, hi) or v > hi + 1e-9 * max(1.0, hi):
        vc, s = voltage_scale(v, *box.rule_v)
        reasons.append(f"voltage {v:g} V {'below' if v < lo else 'above'} the bench's "
                       f"{lo:.2f}-{hi:.2f} V: evaluated at {float(vc):.2f} V and scaled by "
                       f"(V / V_edge)^2 = {float(s):.3f}")
    if box.support is not None:
        gap = float(support_distance(x[None, :2], np.asarray(box.support))[0])
        if gap > box.band + 1e-9:
            line = ("" if box.measures_split else
                    "; the bench drove both motors along one line only, so a duty split "
                    "(yaw) is extrapolated")
            reasons.append(f"duty pair ({x[0]:g}, {x[1]:g}) is {gap:.3f} from the measured "
                           f"pairs (band {box.band:g}){line}")
    return reasons
