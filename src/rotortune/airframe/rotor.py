"""The spinning rotors: each motor's rotating inertia about its spin axis and its speed.

A rotor of inertia J turning at omega about its spin axis carries the angular momentum
``h = J omega w`` (``w`` the unit vector of its angular velocity, body FRD: ``-spin_sign *
axis``, the direction opposite to its drag reaction). The body feels ``-dh/dt`` when the rotor
speeds up or slows down (the yaw reaction, which on many airframes gives more fast yaw
authority than the drag torque) and the gyroscopic torque ``-Omega x h`` when it rotates.

The vehicle file gives a unit's ``rotor:`` section (the same rotor for both motors of a
coaxial unit, or lists ``[upper, lower]``)::

    rotor: {inertia_kg_m2: 3.4e-4}                                  # given, or estimated:
    rotor: {propeller_mass_kg: 0.03, propeller_diameter_m: 0.381,
            bell_mass_kg: 0.05, bell_radius_m: 0.028}

The estimate (`estimate_inertia`) takes the propeller as a uniform slender rod of its
diameter (``m D^2 / 12``: real blades taper, so it overestimates) and the motor's bell as a
thin ring (``m r^2``: an overestimate too). An overestimate is *not* conservative: the
rotors' spin-up reaction gives fast yaw authority, and a yaw loop tuned on too much of it
loses its margins on the real, lighter rotors (Kruk's PX4 yaw tune: inner phase margin 58
deg at the estimate, 40 deg at half of it). So every estimated quantity is an uncertainty of
the robust set (`momentum_range`): the estimated inertia x0.4-1.0 (``inertia_kg_m2`` given:
taken as measured, +-15 %, unless ``inertia_measured: false``), the speed from kv +-15 % (from
the bench's speed sensor +-5 %), a coaxial lower rotor's speed assumed equal to the upper's
+-10 %. The kernel scales every rotor's angular momentum by one factor (option ``O_ROTOR``),
so the range is the widest any rotor's inertia times speed spans: the rotors move together.

The rotor speed comes from the unit model's fit to the bench's speed sensor
(`rotortune.bench.speed`), else from the motor's ``kv_rpm_per_v`` in the section:
``omega = KV_LOADED * kv * d * V`` (a loaded rotor turns at about 85 % of the no-load speed
of the voltage the ESC applies).

Examples
--------
>>> round(estimate_inertia(0.03, 0.381, 0.05, 0.028), 6)
0.000402
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from rotortune.bench.speed import speed_at
from rotortune.core.errors import InputError
from rotortune.propulsion.model import UnitModel

#: a loaded rotor's speed as a share of the no-load speed at the voltage the ESC applies
KV_LOADED = 0.85

#: factor ranges on what the vehicle file or the tool estimates rather than measures: the
#: inertia estimated from the propeller and bell (an overestimate: real blades taper, bells
#: are not thin rings), one given as measured, the speed from kv (the loaded share
#: `KV_LOADED` varies with the propeller), from the bench's speed sensor, and a coaxial lower
#: rotor's speed assumed equal to the upper's (it runs in the upper's wake)
INERTIA_ESTIMATED_RANGE = (0.4, 1.0)
INERTIA_MEASURED_RANGE = (0.85, 1.15)
SPEED_FROM_KV_RANGE = (0.85, 1.15)
SPEED_FITTED_RANGE = (0.95, 1.05)
LOWER_SPEED_ASSUMED_RANGE = (0.9, 1.1)


def estimate_inertia(propeller_mass_kg: float, propeller_diameter_m: float,
                     bell_mass_kg: float = 0.0, bell_radius_m: float = 0.0) -> float:
    """A rotor's inertia about its spin axis (kg·m²): the propeller as a uniform slender rod
    of its diameter, the motor's bell as a thin ring (both overestimates)."""
    return (propeller_mass_kg * propeller_diameter_m ** 2 / 12.0
            + bell_mass_kg * bell_radius_m ** 2)


@dataclass(frozen=True)
class Rotors:
    """The rotors of one unit, per motor (coaxial: upper, lower).

    Attributes
    ----------
    inertia_kg_m2 : tuple of float
        Rotating inertia about the spin axis (0: none given).
    speed : tuple of (6 coefficients) or None
        The speed curve of `rotortune.bench.speed` (``BASIS``) per motor; None without
        inertia.
    note : str or None
        How the inertia and the speed were found, when anything was assumed.
    inertia_source, speed_source : tuple of str
        Per motor: the inertia ``measured`` or ``estimated``; the speed ``fitted`` (the
        bench's speed sensor), ``kv`` or ``assumed as the upper's`` (empty without inertia).
    """

    inertia_kg_m2: tuple[float, ...]
    speed: tuple[tuple[float, ...], ...] | None
    note: str | None = None
    blades: int = 2
    inertia_source: tuple[str, ...] = ()
    speed_source: tuple[str, ...] = ()

    def momentum_range(self) -> tuple[float, float]:
        """(low, high) factor on this unit's rotors' angular momentum: the widest any of
        its rotors' inertia range times speed range spans ((1, 1) without inertia)."""
        lo, hi = 1.0, 1.0
        for j, (src, spd) in enumerate(zip(self.inertia_source, self.speed_source)):
            if self.inertia_kg_m2[j] <= 0:
                continue
            a = INERTIA_MEASURED_RANGE if src == "measured" else INERTIA_ESTIMATED_RANGE
            b = {"fitted": SPEED_FITTED_RANGE, "kv": SPEED_FROM_KV_RANGE}.get(spd)
            if b is None:  # the lower rotor's speed: the upper's fit, assumed for it
                b = (SPEED_FITTED_RANGE[0] * LOWER_SPEED_ASSUMED_RANGE[0],
                     SPEED_FITTED_RANGE[1] * LOWER_SPEED_ASSUMED_RANGE[1])
            lo, hi = min(lo, a[0] * b[0]), max(hi, a[1] * b[1])
        return lo, hi

    def hz(self, duty, voltage_v: float) -> list[float] | None:
        """Each rotor's turning frequency (Hz) at its duty (one per motor) and the supply
        voltage; None without a speed curve."""
        if self.speed is None:
            return None
        return [float(speed_at(c, d, voltage_v)) / (2 * math.pi)
                for c, d in zip(self.speed, duty)]


def _per_motor(value, n: int) -> list[float | None]:
    if value is None:
        return [None] * n
    return [float(x) for x in value] if isinstance(value, (list, tuple)) else [float(value)] * n


def unit_rotors(rotor, model: UnitModel, index: int, name: str) -> Rotors:
    """The `Rotors` of unit `index` from its vehicle-file ``rotor`` section (a `RotorSpec`
    or None) and its model.

    Raises
    ------
    InputError
        A list of the wrong length, or inertia with no way to know the rotor speed.
    """
    n = model.n_motors
    field = f"units[{index}].rotor"
    fitted = model.rotor_speed
    if rotor is None:  # no momentum; the speed (for the rotor frequencies) where fitted
        known = fitted is not None and all(c is not None for c in fitted)
        return Rotors((0.0,) * n, tuple(fitted) if known else None)  # type: ignore[arg-type]
    parts = {}
    for key in ("inertia_kg_m2", "propeller_mass_kg", "propeller_diameter_m", "bell_mass_kg",
                "bell_radius_m", "kv_rpm_per_v"):
        value = getattr(rotor, key)
        if isinstance(value, list) and len(value) != n:
            raise InputError(f"{key} of a {model.kind} unit is one value or a list of {n} "
                             f"({'[upper, lower]' if n == 2 else '[value]'}), got {len(value)}",
                             field=f"{field}.{key}")
        parts[key] = _per_motor(value, n)
    inertia, notes, inertia_source = [], [], []
    for m in range(n):
        given = parts["inertia_kg_m2"][m]
        if given is not None:
            inertia.append(given)
            inertia_source.append("estimated" if rotor.inertia_measured is False
                                  else "measured")
            continue
        inertia_source.append("estimated")
        pm, pd = parts["propeller_mass_kg"][m], parts["propeller_diameter_m"][m]
        if pm is None or pd is None:
            raise InputError("give inertia_kg_m2, or propeller_mass_kg and "
                             "propeller_diameter_m to estimate it", field=field)
        inertia.append(estimate_inertia(pm, pd, parts["bell_mass_kg"][m] or 0.0,
                                        parts["bell_radius_m"][m] or 0.0))
    if any(parts["inertia_kg_m2"][m] is None for m in range(n)):
        values = dict.fromkeys(f"{j:.3g}" for j in inertia)
        notes.append("rotor inertia " + ", ".join(values) + " kg·m² "
                     "estimated: the propeller as a uniform rod of its diameter, the bell as "
                     "a thin ring (both overestimates; x0.4-1.0 of it in the robust set)")
    fitted = fitted or (None,) * n
    evidence = list(((model.report or {}).get("rotor_speed") or {}).get("evidence") or [])
    speed, speed_source = [], []
    for m in range(n):
        kv = parts["kv_rpm_per_v"][m]
        if kv is not None:  # the file's motor constant wins over a fit
            speed.append((0.0, 0.0, 0.0, 0.0, KV_LOADED * kv * 2 * math.pi / 60, 0.0))
            speed_source.append("kv")
            notes.append(f"rotor speed {KV_LOADED:g} x kv x duty x voltage assumed "
                         f"(kv {kv:g} rpm/V)")
        elif fitted[m] is not None:
            speed.append(tuple(fitted[m]))  # type: ignore[arg-type]
            assumed = m < len(evidence) and evidence[m] == "same as the upper"
            speed_source.append("assumed as the upper's" if assumed else "fitted")
            if assumed:
                notes.append("the lower rotor's speed assumed equal to the upper's at the "
                             "same duty (the bench's speed sensor saw the upper; +-10 % in "
                             "the robust set)")
        else:
            raise InputError(f"unit {name}: rotor inertia needs the rotor speed: its model "
                             "has no fit to a bench speed sensor; give kv_rpm_per_v (the "
                             "motor's velocity constant)", field=f"{field}.kv_rpm_per_v")
    return Rotors(tuple(inertia), tuple(speed), "; ".join(dict.fromkeys(notes)) or None,
                  int(rotor.blades), tuple(inertia_source), tuple(speed_source))


__all__ = ["INERTIA_ESTIMATED_RANGE", "INERTIA_MEASURED_RANGE", "KV_LOADED",
           "LOWER_SPEED_ASSUMED_RANGE", "Rotors", "SPEED_FITTED_RANGE", "SPEED_FROM_KV_RANGE",
           "estimate_inertia", "unit_rotors"]
