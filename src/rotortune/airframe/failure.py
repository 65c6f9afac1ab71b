"""Unit out: what the vehicle can still do when one motor (or one rotor of a coaxial pair) fails.

For each single-motor failure, at full and at empty battery: whether the remaining units can
hold the weight with no torque on any axis (*hover*), whether they can without holding yaw
(*hover, yawing*: roll and pitch balanced, the vehicle spins), and the torque authority left
per axis at hover (the largest torque either way with the others zero and thrust = weight).

The actuators are those of `rotortune.airframe.effectiveness`: each unit's thrust in
[0, its most], each coaxial unit's net torque within the range it has at its nominal hover
thrust. A failed single unit is removed; a coaxial unit with one rotor out becomes a single
rotor: its thrust is the coaxial model with that rotor's duty at 0 (the survivor alone, out
of its partner's wake), its reaction torque tied to its thrust (the ratio at 60 % duty).
Assumed: the failed motor gives neither thrust nor torque, the coaxial torque ranges stay
those of nominal hover, and the analysis is static (no transient: the simulation of the
failure is separate).

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> cases = failure_cases(load_vehicle("kruk"))
>>> len(cases), cases[0].motor, cases[0].unit, cases[0].rotor
(8, 0, 'front', 'upper')
>>> c = next(c for c in cases if c.unit == "front-right")
>>> c.full.hover, c.full.hover_yawing, c.empty.hover
(True, True, True)
>>> [round(x, 2) for x in c.full.authority_nm["roll"]]  # N·m either way, nominal +-20.64
[-9.85, 20.64]
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from rotortune.airframe.effectiveness import (
    OperatingPoint,
    _max_torque,
    coaxial_torque_range,
    operating_point,
)
from rotortune.airframe.vehicle import Vehicle
from rotortune.core.errors import InputError
from rotortune.core.units import G0

ROTORS = ("upper", "lower")
_RATIO_DUTY = 0.6


@dataclass(frozen=True)
class AfterFailure:
    """The vehicle at one battery voltage with one motor out."""

    voltage_v: float
    max_thrust_n: float
    hover: bool
    hover_yawing: bool
    authority_nm: dict[str, tuple[float | None, float | None]]

    def to_dict(self) -> dict:
        return {"voltage_v": self.voltage_v, "max_thrust_n": self.max_thrust_n,
                "thrust_to_weight": None, "hover": self.hover,
                "hover_yawing": self.hover_yawing,
                "authority_nm": {k: {"negative": a[0], "positive": a[1]}
                                 for k, a in self.authority_nm.items()}}


@dataclass(frozen=True)
class FailureCase:
    """One motor out: which (output, unit, rotor of a coaxial pair) and the vehicle after it
    at full and at empty battery."""

    motor: int
    unit: str
    rotor: str | None
    full: AfterFailure
    empty: AfterFailure

    def to_dict(self, weight_n: float) -> dict:
        out = {"motor": self.motor, "unit": self.unit, "rotor": self.rotor}
        for label, p in (("battery_full", self.full), ("battery_empty", self.empty)):
            d = p.to_dict()
            d["thrust_to_weight"] = p.max_thrust_n / weight_n
            out[label] = d
        return out


def _after(vehicle: Vehicle, nominal: OperatingPoint, unit_index: int, rotor: int | None
           ) -> AfterFailure:
    voltage_v = nominal.voltage_v
    weight = vehicle.mass_kg * G0
    units = vehicle.units
    coax = [i for i, u in enumerate(units) if u.kind == "coaxial"]
    b = nominal.effectiveness.copy()
    t_max = np.array([h.max_thrust_n for h in nominal.units])
    q_bounds = []
    for i in coax:
        rng, _ = coaxial_torque_range(units[i], nominal.units[i].thrust_n, voltage_v)
        q_bounds.append(rng if rng else (0.0, 0.0))
    failed = units[unit_index]
    drop = [len(units) + coax.index(unit_index)] if failed.kind == "coaxial" else []
    if rotor is None:
        drop.append(unit_index)
    else:
        alone = np.zeros(2)
        alone[1 - rotor] = 1.0  # the survivor at full duty, the failed rotor at 0
        t_max[unit_index] = float(failed.model.thrust(alone[None], voltage_v)[0])
        part = alone * _RATIO_DUTY
        k = 0.0
        if "torque_nm" in failed.model.outputs:
            k = (float(failed.model.torque(part[None], voltage_v)[0])
                 / max(float(failed.model.thrust(part[None], voltage_v)[0]), 1e-9))
        b[:3, unit_index] += failed.spin_sign[0] * k * failed.axis
    keep_t = [i for i in range(len(units)) if i not in drop]
    keep_q = [j for j, i in enumerate(coax) if len(units) + j not in drop]
    b = b[:, keep_t + [len(units) + j for j in keep_q]]
    t_max, q_bounds = t_max[keep_t], [q_bounds[j] for j in keep_q]
    bounds = [(0.0, float(t)) for t in t_max] + [tuple(q) for q in q_bounds]

    def feasible(rows: list[int]) -> bool:
        want = np.array([0.0, 0.0, 0.0, weight])[rows]
        res = linprog(np.zeros(b.shape[1]), A_eq=b[rows], b_eq=want, bounds=bounds,
                      method="highs")
        return res.status == 0

    hover = feasible([0, 1, 2, 3])
    authority: dict[str, tuple[float | None, float | None]] = {
        axis: ((_max_torque(b, k, weight, t_max, q_bounds, -1.0),
                _max_torque(b, k, weight, t_max, q_bounds, 1.0)) if hover else (None, None))
        for k, axis in enumerate(("roll", "pitch", "yaw"))}
    return AfterFailure(voltage_v, float(t_max.sum()), hover, feasible([0, 1, 3]), authority)


def failure_cases(vehicle: Vehicle, unit: str | None = None, rotor: str | None = None
                  ) -> list[FailureCase]:
    """Every single-motor failure (or those of `unit`, and of its `rotor` of a coaxial pair),
    at full and at empty battery, in motor-output order."""
    names = [u.name for u in vehicle.units]
    if unit is not None and unit not in names:
        raise InputError(f"no unit '{unit}' (units: {', '.join(names)})", parameter="unit")
    if rotor is not None and rotor not in ROTORS:
        raise InputError("expected upper or lower", parameter="rotor")
    bat = vehicle.spec.battery
    full, empty = (operating_point(vehicle, bat.voltage_full_v),
                   operating_point(vehicle, bat.voltage_empty_v))
    cases = []
    for j, u in enumerate(vehicle.units):
        if unit is not None and u.name != unit:
            continue
        if rotor is not None and u.kind != "coaxial":
            raise InputError(f"unit '{u.name}' is single: it has no {rotor} rotor",
                             parameter="rotor")
        for i, motor in enumerate(u.spec.motors):
            which = ROTORS[i] if u.kind == "coaxial" else None
            if rotor is not None and which != rotor:
                continue
            r = i if u.kind == "coaxial" else None
            cases.append(FailureCase(motor, u.name, which, _after(vehicle, full, j, r),
                                     _after(vehicle, empty, j, r)))
    return sorted(cases, key=lambda c: c.motor)


def failure_summary(vehicle: Vehicle, unit: str | None = None, rotor: str | None = None
                    ) -> dict:
    """`failure_cases` as plain JSON-ready data, with the nominal vehicle's authority beside."""
    weight = vehicle.mass_kg * G0
    bat = vehicle.spec.battery
    nominal = operating_point(vehicle, bat.voltage_full_v)
    return {"vehicle": vehicle.name, "file": str(vehicle.path), "weight_n": weight,
            "nominal_authority_nm": {k: {"negative": a[0], "positive": a[1]}
                                     for k, a in nominal.authority_nm.items()},
            "cases": [c.to_dict(weight) for c in failure_cases(vehicle, unit, rotor)],
            "assumptions": [
                "the failed motor gives neither thrust nor torque",
                "a coaxial unit with one rotor out: the survivor alone (the coaxial model "
                "with the failed rotor's duty at 0), its reaction torque tied to its thrust "
                f"(the ratio at {_RATIO_DUTY:.0%} duty)",
                "coaxial net-torque ranges as at nominal hover; static analysis (no "
                "transient)"]}


__all__ = ["ROTORS", "AfterFailure", "FailureCase", "failure_cases", "failure_summary"]
