"""What every propulsion-unit model is: inputs, outputs, validity box, evaluation, inverse.

A unit model maps the duty of its motor(s) and the supply voltage to thrust (N), reaction
torque (N·m) and current (A). The concrete families are `PolynomialModel` and
`TakagiSugenoModel`; both are plain arrays underneath so they can be saved exactly and packed
for the compiled simulation kernels.

Examples
--------
>>> from rotortune.pipeline.reference import reference_folder
>>> from rotortune.propulsion.model_file import load_model
>>> coax = load_model(reference_folder("kruk") / "models" / "coaxial.json")
>>> coax.kind, coax.family, coax.n_motors, coax.inputs
('coaxial', 'takagi-sugeno', 2, ('duty_upper', 'duty_lower', 'voltage_v'))
>>> coax.outputs, coax.validity.upper
(('thrust_n', 'torque_nm', 'current_a'), (1.0, 1.0, 25.2067))
>>> coax.thrust([[1.0, 1.0], [0.5, 0.5]], 25.2).round(2)
array([42.  , 10.16])
>>> x = [0.6, 0.4]
>>> round(float(coax.torque(x, 23.1)[0]), 4), round(float(coax.current(x, 23.1)[0]), 2)
(0.0825, 5.09)
>>> coax.extrapolated([[0.5, 0.5], [0.5, 0.5]], [25.2, 30.0])  # 30 V: beyond the bench
array([False,  True])
>>> coax.start_duty  # the ESC start thresholds the fit found on the bench (upper, lower)
(0.125, 0.25)
>>> path_direction(0.5), path_direction(2.0)
((1.0, 0.5), (0.5, 1.0))
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

#: Outputs a unit model can have, in kernel order.
OUTPUTS = ("thrust_n", "torque_nm", "current_a")


@dataclass(frozen=True)
class ValidityBox:
    """Range of every model input seen on the bench; outside it the model extrapolates."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]

    @classmethod
    def of(cls, x: np.ndarray) -> ValidityBox:
        """The box spanned by the rows of `x` (n, n_inputs)."""
        return cls(tuple(map(float, x.min(axis=0))), tuple(map(float, x.max(axis=0))))

    def outside(self, x: np.ndarray) -> np.ndarray:
        """True for each row of `x` that lies outside the box (extrapolation)."""
        x = np.atleast_2d(x)
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        tol = 1e-9 * np.maximum(1.0, np.abs(hi))
        return np.any((x < lo - tol) | (x > hi + tol), axis=1)


@dataclass(frozen=True)
class UnitModel(ABC):
    """A fitted propulsion-unit model.

    Attributes
    ----------
    kind : {"single", "coaxial"}
        One motor, or an upper and a lower motor on one axis.
    validity : ValidityBox
        Inputs seen on the bench: (duty[, duty_lower], voltage_v).
    report : dict
        Fit quality and everything assumed while fitting; empty for hand-made models.
    """

    kind: str
    validity: ValidityBox
    report: dict[str, Any] = field(default_factory=dict, compare=False)

    family: ClassVar[str]

    @property
    def n_motors(self) -> int:
        """1 for a single unit, 2 for a coaxial one."""
        return 1 if self.kind == "single" else 2

    @property
    def inputs(self) -> tuple[str, ...]:
        """Names of the model inputs, in column order."""
        return ("duty", "voltage_v") if self.kind == "single" else (
            "duty_upper", "duty_lower", "voltage_v")

    @property
    @abstractmethod
    def outputs(self) -> tuple[str, ...]:
        """The outputs this model was fitted for (``thrust_n`` always first)."""

    @abstractmethod
    def evaluate(self, x: np.ndarray, output: str = "thrust_n") -> np.ndarray:
        """Evaluate one output at the rows of `x`, shape (n, n_motors + 1)."""

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """Family-specific parameters as plain lists (see `model_file`)."""

    def _x(self, duty, voltage_v) -> np.ndarray:
        duty = np.asarray(duty, dtype=float)
        if self.kind == "single":
            duty = duty.reshape(-1, 1)
        else:
            duty = duty.reshape(-1, 2)
        v = np.broadcast_to(np.asarray(voltage_v, dtype=float).reshape(-1), (len(duty),))
        return np.column_stack([duty, v])

    def thrust(self, duty, voltage_v) -> np.ndarray:
        """Thrust (N) at `duty` (single: (n,); coaxial: (n, 2) upper, lower) and voltage."""
        return self.evaluate(self._x(duty, voltage_v), "thrust_n")

    def torque(self, duty, voltage_v) -> np.ndarray:
        """Reaction torque (N·m); single: positive, coaxial: net, positive against the upper."""
        return self.evaluate(self._x(duty, voltage_v), "torque_nm")

    def current(self, duty, voltage_v) -> np.ndarray:
        """Supply current (A)."""
        return self.evaluate(self._x(duty, voltage_v), "current_a")

    @property
    def start_duty(self) -> tuple[float | None, ...] | None:
        """The ESC start threshold of each motor (upper, lower) the fit found on the bench
        (the report's ``esc_start``, `rotortune.bench.start`); None for a model whose report
        has none (fitted by an older rotortune, or made by hand)."""
        entry = self.report.get("esc_start") if isinstance(self.report, dict) else None
        duty = entry.get("duty") if isinstance(entry, dict) else None
        if not isinstance(duty, list) or len(duty) != self.n_motors:
            return None
        return tuple(float(d) if isinstance(d, (int, float)) and not isinstance(d, bool)
                     and 0.0 <= d <= 1.0 else None for d in duty)

    @property
    def rotor_speed(self) -> tuple[tuple[float, ...] | None, ...] | None:
        """Each motor's rotor-speed curve fitted to the bench's speed sensor (the report's
        ``rotor_speed``, `rotortune.bench.speed`: coefficients of its ``BASIS``, None for a
        motor the sensor did not see); None for a model whose report has none."""
        entry = self.report.get("rotor_speed") if isinstance(self.report, dict) else None
        coefs = entry.get("coefficients") if isinstance(entry, dict) else None
        if not isinstance(coefs, list) or len(coefs) != self.n_motors:
            return None
        out: list[tuple[float, ...] | None] = []
        for c in coefs:
            ok = isinstance(c, list) and len(c) == 6 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
                for x in c)
            out.append(tuple(float(x) for x in c) if ok else None)
        return tuple(out)

    def extrapolated(self, duty, voltage_v) -> np.ndarray:
        """True where (duty, voltage) lies outside the bench data's validity box."""
        return self.validity.outside(self._x(duty, voltage_v))


def path_direction(lower_ratio: float) -> tuple[float, float]:
    """(upper, lower) duty per unit path parameter, the larger being 1."""
    if lower_ratio < 0:
        raise ValueError("lower_ratio must be >= 0")
    return (1.0, lower_ratio) if lower_ratio <= 1.0 else (1.0 / lower_ratio, 1.0)
