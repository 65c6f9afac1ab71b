"""Unit conversion at the edges: every unit a file may carry, to SI.

Inside rotortune everything is SI (N, N·m, V, A, s, rad, rad/s, m/s²); this module is the one
place where the units found in bench files, logs and column mappings are recognised and
turned into SI factors.

Examples
--------
>>> normalise_unit("µs"), normalise_unit("N-m"), normalise_unit("m/s^2")
('us', 'n·m', 'm/s²')
>>> round(factor_to_si("force", "kgf"), 5), factor_to_si("torque", "N.mm")
(9.80665, 0.001)
>>> round(factor_to_si("rate", "deg/s"), 6), factor_to_si("duty", "‰")
(0.017453, 0.001)
>>> factor_to_si("voltage", "kV")
Traceback (most recent call last):
    ...
KeyError: "unit 'kV' is not a known voltage unit (known: mv, v)"
"""
from __future__ import annotations

import math

G0 = 9.80665  # standard gravity, m/s², also the kgf -> N factor

#: quantity -> {normalised unit spelling: factor to SI}
_FACTORS: dict[str, dict[str, float]] = {
    "force": {
        "n": 1.0, "newton": 1.0, "kgf": G0, "kg": G0, "gf": G0 / 1000.0, "g": G0 / 1000.0,
        "lbf": 4.4482216152605, "lb": 4.4482216152605, "ozf": 0.27801385095378125,
        "oz": 0.27801385095378125,
    },
    "torque": {
        "n·m": 1.0, "kgf·m": G0, "kgf·cm": G0 / 100.0, "gf·cm": G0 / 1e5, "ozf·in": 0.00706155181,
        "lbf·in": 0.112984829, "lbf·ft": 1.35581795, "n·mm": 1e-3, "mn·m": 1e-3,
    },
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6},
    "pwm": {"us": 1.0, "ms": 1000.0},
    "voltage": {"v": 1.0, "mv": 1e-3},
    "current": {"a": 1.0, "ma": 1e-3},
    "speed": {"rpm": 1.0, "rad/s": 60.0 / (2 * math.pi), "hz": 60.0, "rps": 60.0},
    "acceleration": {"m/s²": 1.0, "g": G0, "mg": G0 / 1000.0},
    "rate": {"rad/s": 1.0, "deg/s": math.pi / 180.0, "dps": math.pi / 180.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "duty": {"": 1.0, "1": 1.0, "fraction": 1.0, "%": 0.01, "\u2030": 0.001},  # per mille
    "temperature": {"°c": 1.0, "c": 1.0},
    "airspeed": {"m/s": 1.0, "km/h": 1 / 3.6},
}

#: The SI unit each quantity is converted to (rpm stays rpm: it is how motors are spoken of).
SI_UNIT = {
    "force": "N", "torque": "N·m", "time": "s", "pwm": "us", "voltage": "V", "current": "A",
    "speed": "rpm", "acceleration": "m/s²", "rate": "rad/s", "angle": "rad", "duty": "1",
    "temperature": "°C", "airspeed": "m/s",
}


def normalise_unit(unit: str) -> str:
    """Canonical spelling of a unit string: lower case, one micro sign, one product dot.

    ``µs``/``μs``/``us`` -> ``us``; ``N·m``, ``N⋅m``, ``N-m``, ``N.m``, ``Nm``, ``N m`` -> ``n·m``;
    ``°`` -> ``deg``; ``m/s^2``/``m/s2`` -> ``m/s²``.
    """
    u = unit.strip().lower()
    u = u.replace("\u00b5", "u").replace("\u03bc", "u")
    for dot in ("\u22c5", "\u2219", "\u2022", "*", "-", ".", " "):
        u = u.replace(dot, "\u00b7")
    u = u.replace("m/s^2", "m/s²").replace("m/s2", "m/s²").replace("m·s-2", "m/s²")
    if u in ("nm", "n·m"):
        return "n·m"
    if u in ("°", "degree", "degrees"):
        return "deg"
    if u in ("°/s", "deg/s", "degree/s", "dps"):
        return "deg/s"
    if u in ("kgfm",):
        return "kgf·m"
    if u in ("kgfcm",):
        return "kgf·cm"
    if u in ("ozfin", "oz·in", "ozf·in"):
        return "ozf·in"
    if u in ("lbfin", "lbf·in", "lb·in"):
        return "lbf·in"
    if u in ("rad/sec",):
        return "rad/s"
    return u


def factor_to_si(quantity: str, unit: str) -> float:
    """Factor that turns a value of `quantity` in `unit` into SI.

    Raises
    ------
    KeyError
        If the unit is not known for that quantity; the message lists the known ones.
    """
    table = _FACTORS[quantity]
    key = normalise_unit(unit)
    if key not in table:
        known = ", ".join(sorted(k for k in table if k))
        raise KeyError(f"unit '{unit}' is not a known {quantity} unit (known: {known})")
    return table[key]


def known_units(quantity: str) -> list[str]:
    """Spellings accepted for `quantity`, for messages and docs."""
    return sorted(k for k in _FACTORS[quantity] if k)
