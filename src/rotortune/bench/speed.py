"""Rotor speed against duty and supply voltage, from the bench's speed sensor.

The rotor's angular momentum (`rotortune.airframe.rotor`) needs its speed in flight. Where a
unit's bench files recorded the rotor speed, each motor the sensor sees gets a small
polynomial fitted over its own sweep (the unit's other motor off), on the rows where the
rotor turns::

    omega [rad/s] = c0 + c1 d + c2 d^2 + c3 V + c4 d V + c5 d^2 V

(`BASIS`; d the duty, V the supply voltage). A coaxial bench's one sensor sees one rotor;
the other gets the same curve, an assumption the report says.

Examples
--------
>>> from rotortune.bench.data import load_bench
>>> from rotortune.pipeline.reference import reference_folder
>>> bench = reference_folder("kruk") / "bench"
>>> s = rotor_speed(load_bench(sorted(bench.glob("single_*.csv"))))
>>> s.evidence, round(float(speed_at(s.coefficients[0], 0.6, 25.2)), 1), round(s.rmse_rad_s, 2)
(('rpm',), 585.4, 0.19)
>>> c = rotor_speed(load_bench(sorted(bench.glob("coaxial_*.csv"))))
>>> c.evidence, c.coefficients[0] == c.coefficients[1]
(('rpm', 'same as the upper'), True)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rotortune.bench.data import BenchData
from rotortune.bench.start import RPM_SHARE, _sweep_rows

BASIS = ("1", "d", "d^2", "V", "d V", "d^2 V")
RULE = ("rotor speed (rad/s) fitted by least squares as c0 + c1 d + c2 d^2 + c3 V + c4 d V "
        f"+ c5 d^2 V over each seen motor's own sweep, rows turning above {RPM_SHARE:.0%} "
        "of the sweep's highest speed")


def basis(duty, voltage_v) -> np.ndarray:
    """The fit's columns (`BASIS`) at duties and voltages, (n, 6)."""
    d = np.asarray(duty, dtype=float).ravel()
    v = np.broadcast_to(np.asarray(voltage_v, dtype=float), d.shape).ravel()
    return np.column_stack([np.ones_like(d), d, d * d, v, d * v, d * d * v])


def speed_at(coefficients, duty, voltage_v) -> np.ndarray:
    """Rotor speed (rad/s, never below 0) of one motor's curve at a duty and voltage."""
    c = np.asarray(coefficients, dtype=float)
    w = basis(duty, voltage_v) @ c
    out = np.maximum(w, 0.0)
    return out.reshape(np.shape(duty)) if np.ndim(duty) else out[0]


@dataclass(frozen=True)
class RotorSpeed:
    """Each motor's speed curve (`BASIS` coefficients), or None where the bench saw none.

    Attributes
    ----------
    coefficients : tuple of (tuple of 6 float) or None
    evidence : tuple of str
        ``"rpm"`` (fitted to the motor's own speed readings), ``"same as the upper"``
        (a coaxial lower rotor the sensor does not see) or ``"none"``, per motor.
    rmse_rad_s : float or None
        The fit's RMS error over the rows it used.
    """

    coefficients: tuple[tuple[float, ...] | None, ...]
    evidence: tuple[str, ...]
    rmse_rad_s: float | None

    def to_dict(self) -> dict:
        """The fit report's ``rotor_speed`` entry."""
        return {"coefficients": [None if c is None else list(c) for c in self.coefficients],
                "evidence": list(self.evidence), "rmse_rad_s": self.rmse_rad_s,
                "basis": list(BASIS), "rule": RULE}


def rotor_speed(data: BenchData) -> RotorSpeed:
    """The speed curve of every motor of the unit `data` was recorded from."""
    n = data.n_motors
    coefs: list[tuple[float, ...] | None] = [None] * n
    evidence = ["none"] * n
    errors: list[np.ndarray] = []
    if data.rpm is not None:
        for m in range(n):
            rows = _sweep_rows(data, m) & (data.duty[:, m] > 1e-9)
            speed = data.rpm[rows] * (2 * math.pi / 60)
            if not len(speed) or speed.max() <= 0:
                continue
            turning = speed > RPM_SHARE * speed.max()
            if turning.sum() < 2 * len(BASIS):
                continue
            a = basis(data.duty[rows, m][turning], data.voltage_v[rows][turning])
            c, *_ = np.linalg.lstsq(a, speed[turning], rcond=None)
            coefs[m] = tuple(float(x) for x in c)
            evidence[m] = "rpm"
            errors.append(a @ c - speed[turning])
    if n == 2 and coefs[0] is not None and coefs[1] is None:
        coefs[1], evidence[1] = coefs[0], "same as the upper"
    rmse = float(np.sqrt(np.mean(np.concatenate(errors) ** 2))) if errors else None
    return RotorSpeed(tuple(coefs), tuple(evidence), rmse)


__all__ = ["BASIS", "RULE", "RotorSpeed", "basis", "rotor_speed", "speed_at"]
