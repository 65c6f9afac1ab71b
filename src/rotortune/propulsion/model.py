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
array([42.16, 10.13])
>>> x = [0.6, 0.4]
>>> round(float(coax.torque(x, 23.1)[0]), 4), round(float(coax.current(x, 23.1)[0]), 2)
(0.0829, 5.11)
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


#: What a model does beyond the bench's voltages (`voltage_scale`), as reports state it.
VOLTAGE_RULE = ("beyond the bench's voltages: evaluated at the nearest measured voltage, "
                "thrust, torque and current scaled by (V / V_edge)^2 (the loss-free motor's "
                "scaling: with winding and battery resistance real thrust rises a little "
                "slower, so above the bench's voltages it is a few percent optimistic)")
#: How far (in duty) from the measured duty pairs of a coaxial unit still counts as measured.
SUPPORT_BAND = 0.05


@dataclass(frozen=True)
class ValidityBox:
    """Where the bench measured: outside it the model extrapolates.

    Attributes
    ----------
    lower, upper : tuple of float
        Range of every input seen on the bench (duty[, duty_lower], voltage).
    support : tuple of (float, float), optional
        Coaxial units: the measured (duty_upper, duty_lower) pairs' convex hull, vertices
        counter-clockwise; two vertices when every pair lies on one line (a rig that drove
        both motors from one command: the diagonal), one when all are the same. None: the
        box alone (single units; models written before the support was kept).
    band : float
        Distance in duty from the support that still counts as measured (`SUPPORT_BAND`).
    fitted_v : (float, float), optional
        The voltages between which the family is evaluated as fitted; beyond them the voltage
        rule (`voltage_scale`). None: the measured voltages. A fit at one battery voltage
        (voltage order 0) has its reference voltage only: its data were normalised to it by
        the rule, which then gives every other voltage, the sag within the run included.

    Examples
    --------
    A coaxial unit measured only with both motors at the same duty, at 48 V:

    >>> d = np.linspace(0.0, 1.0, 11)
    >>> box = ValidityBox.of(np.column_stack([d, d, np.full(11, 48.0)]))
    >>> box.support, box.measures_split
    (((0.0, 0.0), (1.0, 1.0)), False)
    >>> box.outside(np.array([[0.5, 0.5, 48.0], [0.52, 0.48, 48.0], [0.6, 0.4, 48.0]]))
    array([False, False,  True])
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    support: tuple[tuple[float, float], ...] | None = None
    band: float = SUPPORT_BAND
    fitted_v: tuple[float, float] | None = None

    @property
    def rule_v(self) -> tuple[float, float]:
        """(lowest, highest) voltage evaluated as fitted: `fitted_v`, else the measured."""
        return self.fitted_v if self.fitted_v is not None else (self.lower[-1], self.upper[-1])

    @classmethod
    def of(cls, x: np.ndarray) -> ValidityBox:
        """The box spanned by the rows of `x` (n, n_inputs), with the duty pairs' support
        for a coaxial unit (three inputs)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        support = duty_support(x[:, :2]) if x.shape[1] == 3 else None
        return cls(tuple(map(float, x.min(axis=0))), tuple(map(float, x.max(axis=0))),
                   support)

    @property
    def measures_split(self) -> bool:
        """False where the bench never split a coaxial unit's duties (its support is a line
        or a point): a yaw torque by duty split is then extrapolated."""
        return self.support is None or len(self.support) >= 3

    def outside(self, x: np.ndarray) -> np.ndarray:
        """True for each row of `x` that lies outside the box or, for a coaxial unit,
        farther than `band` from the measured duty pairs (extrapolation)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        tol = 1e-9 * np.maximum(1.0, np.abs(hi))
        out = np.any((x < lo - tol) | (x > hi + tol), axis=1)
        if self.support is not None and x.shape[1] == 3:
            out |= support_distance(x[:, :2], np.asarray(self.support)) > self.band + 1e-9
        return out


def duty_support(z: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Vertices of the convex hull of duty pairs `z` (n, 2), counter-clockwise; the two
    ends of the line when the pairs are collinear, the one pair when all are equal."""
    from scipy.spatial import ConvexHull

    pts = np.unique(np.round(np.asarray(z, dtype=float), 9), axis=0)

    def pair(p) -> tuple[float, float]:
        return float(p[0]), float(p[1])

    if len(pts) == 1:
        return (pair(pts[0]),)
    centred = pts - pts.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if len(pts) == 2 or sv[1] <= 1e-9 * max(sv[0], 1e-12):
        direction = np.linalg.svd(centred)[2][0]
        s = centred @ direction
        ends = pts[[int(np.argmin(s)), int(np.argmax(s))]]
        ends = ends[np.lexsort(ends.T[::-1])]
        return tuple(pair(p) for p in ends)
    hull = ConvexHull(pts)
    return tuple(pair(pts[i]) for i in hull.vertices)


def support_distance(z: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance of each duty pair in `z` (n, 2) from the support polygon, segment or point
    `vertices` (k, 2; a polygon counter-clockwise); 0 inside."""
    z = np.atleast_2d(np.asarray(z, dtype=float))
    v = np.atleast_2d(np.asarray(vertices, dtype=float))
    if len(v) == 1:
        return np.linalg.norm(z - v[0], axis=1)
    a = v if len(v) > 2 else v[:1]
    b = np.roll(v, -1, axis=0) if len(v) > 2 else v[1:]
    ab = b - a                                             # (edges, 2)
    az = z[:, None, :] - a[None, :, :]                     # (n, edges, 2)
    t = np.clip(np.einsum("nek,ek->ne", az, ab) / np.einsum("ek,ek->e", ab, ab), 0.0, 1.0)
    d = np.linalg.norm(az - t[:, :, None] * ab[None], axis=2).min(axis=1)
    if len(v) > 2:
        cross = ab[None, :, 0] * az[:, :, 1] - ab[None, :, 1] * az[:, :, 0]
        d[np.all(cross >= -1e-12, axis=1)] = 0.0
    return d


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

    def evaluate(self, x: np.ndarray, output: str = "thrust_n") -> np.ndarray:
        """Evaluate one output at the rows of `x`, shape (n, n_motors + 1).

        Beyond the bench's voltages the family is not evaluated there: it is evaluated at
        the nearest measured voltage and scaled by the voltage rule (`voltage_scale`).
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        v = x[:, -1]
        vc, scale = voltage_scale(v, *self.validity.rule_v)
        if np.array_equal(vc, v):
            return self._evaluate(x, output)
        xc = x.copy()
        xc[:, -1] = vc
        return self._evaluate(xc, output) * scale

    @abstractmethod
    def _evaluate(self, x: np.ndarray, output: str) -> np.ndarray:
        """The family's own evaluation at rows of `x` inside the bench's voltages."""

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


def voltage_scale(voltage_v, lowest_v: float, highest_v: float):
    """The voltage rule: (voltage evaluated, factor on every output) at `voltage_v`.

    Inside the bench's voltages [`lowest_v`, `highest_v`] the model is evaluated as fitted
    (factor 1). Beyond them it is evaluated at the nearest measured voltage and thrust,
    torque and current are scaled by (V / V_edge)²: at a fixed duty the motor sees the mean
    voltage duty·V, its rotor speed goes with it, thrust and torque with the speed squared,
    and the current (shaft power ~ speed³ over V) with V² as well. A polynomial's or a fuzzy
    consequent's own voltage slope is never extrapolated (a one-battery rig's slope, learnt
    from the sag during each run, gave 97 N at 42 V for a 30 N point at 48 V).

    >>> vc, s = voltage_scale(np.array([20.0, 24.0, 27.0]), 21.0, 25.2)
    >>> vc.tolist(), s.round(4).tolist()
    ([21.0, 24.0, 25.2], [0.907, 1.0, 1.148])
    """
    v = np.asarray(voltage_v, dtype=float)
    vc = np.clip(v, lowest_v, highest_v)
    return vc, (v / vc) ** 2


def path_direction(lower_ratio: float) -> tuple[float, float]:
    """(upper, lower) duty per unit path parameter, the larger being 1."""
    if lower_ratio < 0:
        raise ValueError("lower_ratio must be >= 0")
    return (1.0, lower_ratio) if lower_ratio <= 1.0 else (1.0 / lower_ratio, 1.0)
