"""The robust set: the plant variations every candidate is scored on.

A cautious tuning does not rely on an exact model: each candidate runs on the nominal
vehicle and on perturbed ones (mass +-10 %, inertia +-20 %, battery full to empty, motor lag
+-50 %), each with its own noise seed, and is scored by its worst case. Only the plant is
perturbed: the controller keeps the nominal hover thrust and mixer, as the real one would.

Examples
--------
>>> [p.name for p in robust_set()][:4], len(robust_set()), len(robust_set("nominal"))
(['nominal', 'mass +', 'mass -', 'inertia +'], 10, 1)
>>> worst = robust_set()[-2]
>>> worst
Perturbation(name='heavy, sluggish, empty', mass_scale=1.1, inertia_scale=1.2, battery='empty',
lag_scale=1.5, seed=8)

Its options vector for Kruk's roll axis: mass x 1.1, the empty battery, motor rise x 1.5:

>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.dynamics.compile import SimOptions, compile_vehicle, options_vector
>>> from rotortune.dynamics.layout import O_MASS_SCALE, O_RISE, O_V0
>>> cv = compile_vehicle(load_vehicle("kruk"))
>>> o = options_vector(cv, "roll", 400.0, 4.0, SimOptions(), None)
>>> p = perturb(cv, o, worst)
>>> [[round(float(a[i]), 4) for i in (O_MASS_SCALE, O_V0, O_RISE)] for a in (o, p)]
[[1.0, 25.2, 0.06], [1.1, 21.0, 0.09]]
>>> robust_set("wild")
Traceback (most recent call last):
    ...
ValueError: unknown robust set 'wild' (nominal, cautious)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.dynamics.compile import CompiledVehicle
from rotortune.dynamics.layout import O_FALL, O_INERTIA_SCALE, O_LAG, O_MASS_SCALE, O_RISE, O_V0


@dataclass(frozen=True)
class Perturbation:
    """One variation of the plant.

    Attributes
    ----------
    name : str
    mass_scale, inertia_scale, lag_scale : float
        Factors on the vehicle's mass, inertia tensor and motor time constants.
    battery : {"full", "empty"}
    seed : int
        Offset of the noise seed for this variation.
    """

    name: str
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    battery: str = "full"
    lag_scale: float = 1.0
    seed: int = 0


def robust_set(kind: str = "cautious", *, mass=0.10, inertia=0.20, lag=0.50) -> list[Perturbation]:
    """The variations a candidate is scored on.

    ``nominal``: the vehicle as described. ``cautious`` (default): nominal, each factor at
    both ends (mass, inertia, lag) and the empty battery, and the two corners where they
    all act together (heavy, sluggish, flat battery; light and quick).
    """
    nominal = [Perturbation("nominal")]
    if kind == "nominal":
        return nominal
    if kind != "cautious":
        raise ValueError(f"unknown robust set '{kind}' (nominal, cautious)")
    return nominal + [
        Perturbation("mass +", mass_scale=1 + mass, seed=1),
        Perturbation("mass -", mass_scale=1 - mass, seed=2),
        Perturbation("inertia +", inertia_scale=1 + inertia, seed=3),
        Perturbation("inertia -", inertia_scale=1 - inertia, seed=4),
        Perturbation("battery empty", battery="empty", seed=5),
        Perturbation("lag +", lag_scale=1 + lag, seed=6),
        Perturbation("lag -", lag_scale=1 - lag, seed=7),
        Perturbation("heavy, sluggish, empty", mass_scale=1 + mass, inertia_scale=1 + inertia,
                     battery="empty", lag_scale=1 + lag, seed=8),
        Perturbation("light, quick", mass_scale=1 - mass, inertia_scale=1 - inertia,
                     lag_scale=1 - lag, seed=9),
    ]


def perturb(cv: CompiledVehicle, options: np.ndarray, p: Perturbation) -> np.ndarray:
    """The options vector of a variation (the kernel scales the true mass and inertia; the
    controller's hover thrust and mixer stay nominal)."""
    o = options.copy()
    o[O_MASS_SCALE] *= p.mass_scale
    o[O_INERTIA_SCALE] *= p.inertia_scale
    if p.battery == "empty":
        o[O_V0] = cv.voltage_empty_v
    if o[O_LAG] > 0:
        o[O_RISE] *= p.lag_scale
        o[O_FALL] *= p.lag_scale
    return o
