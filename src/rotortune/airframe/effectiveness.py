"""What the real geometry can do: effectiveness matrix, hover allocation, control authority.

The effectiveness (allocation) matrix maps unit thrusts (and coaxial units' net reaction
torques) to the body wrench. The summary of a vehicle (maximum thrust, hover duty of every
unit, thrust-to-weight ratio, torque authority per axis at hover) is computed from it and
the unit models, at full and at empty battery.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> kruk = load_vehicle("kruk")
>>> b = control_effectiveness(effectiveness_matrix(kruk))  # rows [L, M, N, T]
>>> b.shape, effectiveness_columns(kruk)[0], b[:, 0].round(3)
((4, 8), 'front.thrust_n', array([0.   , 0.485, 0.   , 1.   ]))
>>> s = summarize(kruk)
>>> round(s.full.thrust_to_weight, 2), round(s.empty.thrust_to_weight, 2), s.full.can_hover
(2.3, 1.63, True)
>>> {k: tuple(round(x, 2) for x in v) for k, v in s.full.authority_nm.items()}
{'roll': (-20.64, 20.64), 'pitch': (-29.74, 26.98), 'yaw': (-1.65, 1.65)}
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.airframe.vehicle import Unit, Vehicle
from rotortune.core.errors import InputError
from rotortune.core.units import G0
from rotortune.propulsion.compiled import coaxial_splits, pack
from rotortune.propulsion.inverse import duty_for_thrust

WRENCH = ("roll_nm", "pitch_nm", "yaw_nm", "thrust_n")
_SPLITS = 91  # coaxial duty splits swept, upper-only .. lower-only


def torque_ratio(unit: Unit, thrust_n: float, voltage_v: float) -> float:
    """Reaction torque per thrust (m) of a single unit at the duty giving `thrust_n`."""
    d = duty_for_thrust(unit.model, thrust_n, voltage_v)
    if "torque_nm" not in unit.model.outputs:
        return 0.0
    t = float(unit.model.thrust(d, voltage_v)[0])
    return float(unit.model.torque(d, voltage_v)[0]) / max(t, 1e-9)


def effectiveness_columns(vehicle: Vehicle) -> list[str]:
    """Names of the effectiveness matrix columns: each unit's thrust, then each coaxial
    unit's net reaction torque."""
    cols = [f"{u.name}.thrust_n" for u in vehicle.units]
    cols += [f"{u.name}.torque_nm" for u in vehicle.units if u.kind == "coaxial"]
    return cols


def effectiveness_matrix(vehicle: Vehicle, torque_ratios: dict[str, float] | None = None,
                         ) -> np.ndarray:
    """The 6 x m matrix from actuator values to body wrench [Fx, Fy, Fz, L, M, N].

    A unit of thrust T along axis a at arm r gives force T a and moment T (r x a); a single
    unit's reaction torque k T acts along spin_sign * a (k from `torque_ratios`, reaction
    torque per thrust); a coaxial unit's net torque Q acts along spin_sign[upper] * a.
    Body frame FRD, so an upward thrust has Fz = -T.
    """
    ratios = torque_ratios or {}
    cols = []
    for u in vehicle.units:
        moment = np.cross(u.arm_m, u.axis)
        if u.kind == "single":
            moment = moment + u.spin_sign[0] * ratios.get(u.name, 0.0) * u.axis
        cols.append(np.concatenate([u.axis, moment]))
    for u in vehicle.units:
        if u.kind == "coaxial":
            cols.append(np.concatenate([np.zeros(3), u.spin_sign[0] * u.axis]))
    return np.array(cols).T


def control_effectiveness(b6: np.ndarray) -> np.ndarray:
    """The 4 x m rows the attitude and vertical loops use: [L, M, N, T] with T = -Fz."""
    return np.vstack([b6[3:6], -b6[2:3]])


@dataclass(frozen=True)
class UnitAtHover:
    name: str
    kind: str
    thrust_n: float
    max_thrust_n: float
    duty: tuple[float, ...]
    net_torque_nm: float | None
    torque_range_nm: tuple[float, float] | None
    extrapolated: bool


@dataclass(frozen=True)
class OperatingPoint:
    """The vehicle at one battery voltage."""

    voltage_v: float
    max_thrust_n: float
    thrust_to_weight: float
    can_hover: bool
    effectiveness: np.ndarray  # 4 x m: [L, M, N, T]
    units: tuple[UnitAtHover, ...]
    authority_nm: dict[str, tuple[float | None, float | None]]  # axis -> (max -, max +)


def coaxial_torque_range(unit: Unit, thrust_n: float, voltage_v: float):
    """Net torque (min, max) a coaxial unit can make while giving `thrust_n`, and the
    function from net torque to its (upper, lower) duties; (None, None) out of reach."""
    du, dl, q = np.empty(_SPLITS), np.empty(_SPLITS), np.empty(_SPLITS)
    n = coaxial_splits(pack(unit.model), float(thrust_n), float(voltage_v), du, dl, q, 0.0, 0.0)
    if n == 0:
        return None, None
    du, dl, q = du[:n], dl[:n], q[:n]

    def duty_at(q_want: float) -> tuple[float, float]:
        return float(np.interp(q_want, q, du)), float(np.interp(q_want, q, dl))

    return (float(q[0]), float(q[-1])), duty_at


def operating_point(vehicle: Vehicle, voltage_v: float) -> OperatingPoint:
    """Hover allocation, maximum thrust and torque authority at `voltage_v`."""
    weight = vehicle.mass_kg * G0
    units = vehicle.units
    t_max = np.array([float(u.model.thrust(np.ones(u.model.n_motors), voltage_v)[0])
                      for u in units])
    share = weight * t_max / t_max.sum()
    ratios = {u.name: torque_ratio(u, s, voltage_v) for u, s in zip(units, share)
              if u.kind == "single"}
    b = control_effectiveness(effectiveness_matrix(vehicle, ratios))
    coax = [i for i, u in enumerate(units) if u.kind == "coaxial"]
    q_cap = []
    for i in coax:
        rng, _ = coaxial_torque_range(units[i], share[i], voltage_v)
        q_cap.append(max(abs(rng[0]), abs(rng[1])) if rng else 1e-6)
    # min sum(u_i² / cap_i) subject to B u = wrench loads every unit to the same fraction of
    # its capacity when the geometry allows: u = W (B W)^+ wrench with W = sqrt(cap).
    w = np.sqrt(np.concatenate([t_max, np.maximum(q_cap, 1e-6)]))
    u_hover = w * (np.linalg.pinv(b * w) @ np.array([0, 0, 0, weight]))
    hover_t = u_hover[: len(units)]
    # it hovers when the allocation balances the weight with every unit within its range
    # (a least-squares allocation of a geometry that cannot, or thrust below the weight, not)
    balanced = bool(np.allclose(b @ u_hover, [0, 0, 0, weight], rtol=0, atol=1e-6 * weight))
    can_hover = bool(balanced and t_max.sum() >= weight and np.all(hover_t >= -1e-9)
                     and np.all(hover_t <= t_max + 1e-9))
    rows, bounds = [], []
    for i, u in enumerate(units):
        t = float(np.clip(hover_t[i], 0, t_max[i]))
        d: tuple[float, ...]
        if u.kind == "single":
            d = (float(duty_for_thrust(u.model, t, voltage_v)[0]),)
            rows.append(UnitAtHover(u.name, u.kind, float(hover_t[i]), float(t_max[i]), d, None,
                                    None, bool(u.model.extrapolated(d, voltage_v)[0])))
        else:
            q = float(u_hover[len(units) + coax.index(i)])
            rng, duty_at = coaxial_torque_range(u, t, voltage_v)
            d = duty_at(q) if duty_at else (1.0, 1.0)
            rows.append(UnitAtHover(u.name, u.kind, float(hover_t[i]), float(t_max[i]), d, q,
                                    rng, bool(u.model.extrapolated(d, voltage_v)[0])))
            bounds.append(rng if rng else (0.0, 0.0))
    authority: dict[str, tuple[float | None, float | None]] = {}
    for k, axis in enumerate(("roll", "pitch", "yaw")):
        authority[axis] = (_max_torque(b, k, weight, t_max, bounds, -1.0),
                           _max_torque(b, k, weight, t_max, bounds, 1.0))
    return OperatingPoint(voltage_v, float(t_max.sum()), float(t_max.sum() / weight),
                          can_hover, b, tuple(rows), authority)


def _max_torque(b, axis, weight, t_max, q_bounds, sign) -> float | None:
    """Largest torque about `axis` (signed by `sign`) with the others zero and thrust = weight.

    A linear programme over unit thrusts in [0, max] and coaxial net torques within the range
    each coaxial unit has at its hover thrust.
    """
    m = b.shape[1]
    c = np.zeros(m + 1)
    c[-1] = -1.0  # maximise tau
    a_eq = np.hstack([b, np.zeros((4, 1))])
    a_eq[axis, -1] = -sign
    bounds = [(0.0, float(t)) for t in t_max] + [tuple(q) for q in q_bounds] + [(0, None)]
    from scipy.optimize import linprog  # deferred: scipy.optimize costs the CLI's start 0.35 s

    res = linprog(c, A_eq=a_eq, b_eq=np.array([0, 0, 0, weight], float), bounds=bounds,
                  method="highs")
    return float(sign * res.x[-1]) if res.status == 0 else None


@dataclass(frozen=True)
class VehicleSummary:
    """What `rotortune vehicle show` prints: the vehicle at full and at empty battery."""

    vehicle: Vehicle
    full: OperatingPoint
    empty: OperatingPoint
    columns: tuple[str, ...]
    warnings: tuple[str, ...]

    def to_dict(self) -> dict:
        """Plain JSON-ready form."""
        v = self.vehicle

        def point(p: OperatingPoint):
            return {
                "voltage_v": p.voltage_v, "max_thrust_n": p.max_thrust_n,
                "max_thrust_kgf": p.max_thrust_n / G0, "thrust_to_weight": p.thrust_to_weight,
                "can_hover": p.can_hover,
                "units": [{"name": u.name, "kind": u.kind, "hover_thrust_n": u.thrust_n,
                           "max_thrust_n": u.max_thrust_n, "hover_duty": list(u.duty),
                           "hover_net_torque_nm": u.net_torque_nm,
                           "torque_range_nm": None if u.torque_range_nm is None
                           else list(u.torque_range_nm),
                           **rotor_frequencies(vu, u.duty, p.voltage_v),
                           "extrapolated": u.extrapolated}
                          for u, vu in zip(p.units, v.units)],
                "effectiveness": {"rows": list(WRENCH), "columns": list(self.columns),
                                  "matrix": p.effectiveness.tolist()},
                "authority_nm": {k: {"negative": a[0], "positive": a[1]}
                                 for k, a in p.authority_nm.items()},
            }

        return {"name": v.name, "file": str(v.path), "mass_kg": v.mass_kg,
                "weight_n": v.mass_kg * G0, "motors": v.n_motors,
                "inertia_kgm2": v.inertia.tolist(),
                "units": [{"name": u.name, "kind": u.kind, "motors": list(u.spec.motors),
                           "spin": list(u.spec.spins), "arm_m": u.arm_m.tolist(),
                           "axis": u.axis.tolist(), "model": u.spec.model,
                           "model_family": u.model.family, "idle_duty": list(u.idle_duty)}
                          for u in v.units],
                "battery_full": point(self.full), "battery_empty": point(self.empty),
                "warnings": list(self.warnings)}


#: below this angular acceleration at hover (rad/s², about 29 deg/s²) an axis has no usable
#: authority: no controller can hold it against a disturbance
MIN_ANGULAR_ACCELERATION = 0.5


def flight_problems(summary: VehicleSummary) -> list[str]:
    """Why the vehicle cannot fly at all, with the numbers: it cannot hover at full battery,
    or an axis has no usable authority at hover at either battery level (the largest torque
    either way below `MIN_ANGULAR_ACCELERATION` times the axis' inertia). Empty when it can.

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> flight_problems(summarize(load_vehicle("kruk")))
    []
    """
    v, problems = summary.vehicle, []
    full = summary.full
    if not full.can_hover:
        weight = v.mass_kg * G0
        why = (f"its most thrust is {full.max_thrust_n:.1f} N against a weight of "
               f"{weight:.1f} N (thrust-to-weight {full.thrust_to_weight:.2f})"
               if full.thrust_to_weight < 1.0 else
               "the geometry needs a unit beyond its thrust range (the centre of mass is "
               "outside what the units can balance)")
        problems.append(f"cannot hover at full battery ({full.voltage_v:g} V): {why}")
        return problems
    inertia = v.inertia.diagonal()
    for k, axis in enumerate(("roll", "pitch", "yaw")):
        for p, label in ((full, "full"), (summary.empty, "empty")):
            neg, pos = p.authority_nm[axis]
            least = min(abs(neg or 0.0), abs(pos or 0.0))
            if least < MIN_ANGULAR_ACCELERATION * inertia[k]:
                problems.append(
                    f"no usable {axis} authority at {label} battery ({p.voltage_v:g} V): at "
                    f"most {least:.3g} N·m one way at hover, {least / inertia[k]:.3g} rad/s² "
                    f"with I = {inertia[k]:.3g} kg·m² (needs {MIN_ANGULAR_ACCELERATION:g} "
                    "rad/s²): check the units' positions, spins and the centre of mass")
                break
    return problems


def require_flyable(vehicle: Vehicle) -> None:
    """Raise `InputError` naming the vehicle file when `flight_problems` finds any: no
    simulation or tuning of a vehicle that cannot hover or has an axis without authority."""
    problems = flight_problems(summarize(vehicle))
    if problems:
        raise InputError(f"{vehicle.name} cannot fly: " + "; ".join(problems),
                         file=vehicle.path)


def rotor_frequencies(unit, duty, voltage_v: float) -> dict:
    """A unit's rotors at its duties (one per motor): ``hover_rotor_hz`` (each rotor's
    turning frequency, from the bench's rpm fit or the rotor section's kv) and
    ``blade_pass_hz`` (times its blade count), None where the speed is unknown; what the gyro
    filters must keep out of the loops."""
    hz = unit.rotors.hz(duty, voltage_v)
    return {"hover_rotor_hz": hz,
            "blade_pass_hz": None if hz is None else [unit.rotors.blades * f for f in hz]}


def summarize(vehicle: Vehicle) -> VehicleSummary:
    """The vehicle at full and at empty battery, with warnings (extrapolated models,
    cannot hover, low thrust-to-weight), the idle duties assumed (`Vehicle.idle_notes`) and
    what was assumed of the rotors (`Vehicle.rotor_notes`)."""
    bat = vehicle.spec.battery
    full, empty = operating_point(vehicle, bat.voltage_full_v), operating_point(
        vehicle, bat.voltage_empty_v)
    warnings = []
    for u in vehicle.units:
        lo, hi = u.model.validity.lower[-1], u.model.validity.upper[-1]
        if bat.voltage_empty_v < lo - 1e-6 or bat.voltage_full_v > hi + 1e-6:
            warnings.append(f"unit {u.name}: battery {bat.voltage_empty_v:g}-"
                            f"{bat.voltage_full_v:g} V reaches outside the model's bench "
                            f"voltages {lo:.2f}-{hi:.2f} V (extrapolated, by the voltage "
                            "rule: thrust ~ V² at a fixed duty)")
        if not u.model.validity.measures_split:
            warnings.append(f"unit {u.name}: its bench drove both motors along one duty line "
                            "only: the yaw torque it makes by splitting its duties is "
                            "extrapolated")
    for p, label in ((full, "full"), (empty, "empty")):
        if not p.can_hover:
            why = ("its thrust is below the weight" if p.thrust_to_weight < 1.0 else
                   "the geometry needs a unit beyond its thrust range")
            warnings.append(f"cannot hover at {label} battery ({p.voltage_v:g} V, "
                            f"thrust-to-weight {p.thrust_to_weight:.2f}): {why}")
        elif p.thrust_to_weight < 1.5:
            warnings.append(f"thrust-to-weight {p.thrust_to_weight:.2f} at {label} battery "
                            "is below 1.5: little margin for control")
    warnings += vehicle.idle_notes + vehicle.rotor_notes
    return VehicleSummary(vehicle, full, empty, tuple(effectiveness_columns(vehicle)),
                          tuple(warnings))
