"""The robust set: the plant variations every candidate is scored on.

A cautious tuning does not rely on an exact model: each candidate runs on the nominal
vehicle and on perturbed ones (mass +-10 %, inertia +-20 %, battery full to empty, motor lag
+-50 %, and the rotors' angular momentum over the range of what the vehicle file estimates of
their inertia and speed: `Vehicle.rotor_momentum_range`), each with its own noise seed, and
is scored by its worst case. Only the plant is perturbed: the controller keeps the nominal
hover thrust and mixer, as the real one would.

Examples
--------
>>> [p.name for p in robust_set()][:4], len(robust_set()), len(robust_set("nominal"))
(['nominal', 'mass +', 'mass -', 'inertia +'], 10, 1)
>>> worst = robust_set()[-2]
>>> worst
Perturbation(name='heavy, sluggish, empty', mass_scale=1.1, inertia_scale=1.2, battery='empty',
lag_scale=1.5, seed=8, rotor_scale=1.0, compute_delay=False)

Its options vector for Kruk's roll axis: mass x 1.1, the empty battery, motor rise x 1.5:

>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.dynamics.compile import SimOptions, compile_vehicle, options_vector
>>> from rotortune.dynamics.layout import O_MASS_SCALE, O_RISE, O_V0
>>> cv = compile_vehicle(load_vehicle("kruk"))
>>> o = options_vector(cv, "roll", 400.0, 4.0, SimOptions(), None)
>>> p = perturb(cv, o, worst)
>>> [[round(float(a[i]), 4) for i in (O_MASS_SCALE, O_V0, O_RISE)] for a in (o, p)]
[[1.0, 25.2, 0.06], [1.1, 21.0, 0.09]]

With the rotors' range of a vehicle whose rotor inertia is estimated, three more: each end,
and the corner that decides yaw (light rotors with slow motors on a heavy airframe):

>>> [p.name for p in robust_set(rotor=(0.342, 1.155))][10:]
['rotors light', 'rotors heavy', 'light rotors, sluggish']
>>> robust_set("wild")
Traceback (most recent call last):
    ...
ValueError: unknown robust set 'wild' (nominal, cautious)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rotortune.airframe.vehicle import Vehicle
from rotortune.dynamics.compile import CompiledVehicle
from rotortune.dynamics.layout import (
    O_DELAY,
    O_FALL,
    O_INERTIA_SCALE,
    O_LAG,
    O_MASS_SCALE,
    O_RISE,
    O_ROTOR,
    O_V0,
)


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
    rotor_scale : float
        Factor on every rotor's angular momentum (inertia times speed).
    compute_delay : bool
        The one-sample compute delay on (whatever the run's options say; no variation of
        the default sets has it yet: see docs/method.md).
    """

    name: str
    mass_scale: float = 1.0
    inertia_scale: float = 1.0
    battery: str = "full"
    lag_scale: float = 1.0
    seed: int = 0
    rotor_scale: float = 1.0
    compute_delay: bool = False


def robust_set(kind: str = "cautious", *, mass=0.10, inertia=0.20, lag=0.50,
               rotor: tuple[float, float] = (1.0, 1.0)) -> list[Perturbation]:
    """The variations a candidate is scored on.

    ``nominal``: the vehicle as described. ``cautious`` (default): nominal, each factor at
    both ends (mass, inertia, lag) and the empty battery, and the two corners where they
    all act together (heavy, sluggish, flat battery; light and quick); where `rotor` (the
    low and high factor on the rotors' angular momentum, `Vehicle.rotor_momentum_range`) is
    not (1, 1), each of its ends and light rotors with slow motors on a heavy airframe.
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
    ] + ([] if tuple(rotor) == (1.0, 1.0) else [
        Perturbation("rotors light", rotor_scale=rotor[0], seed=10),
        Perturbation("rotors heavy", rotor_scale=rotor[1], seed=11),
        Perturbation("light rotors, sluggish", inertia_scale=1 + inertia, lag_scale=1 + lag,
                     rotor_scale=rotor[0], seed=12),
    ])


def vehicle_robust_set(vehicle: Vehicle, kind: str = "cautious") -> list[Perturbation]:
    """`robust_set` of `kind` with the vehicle's range on its rotors' angular momentum
    (`Vehicle.rotor_momentum_range`: what it estimates of their inertia and speed)."""
    return robust_set(kind, rotor=vehicle.rotor_momentum_range)


def ranges(perturbations: list[Perturbation]) -> dict[str, list]:
    """The low and high factor of every quantity the perturbations vary (the tuning report
    lists them)."""
    out = {}
    for key in ("mass_scale", "inertia_scale", "lag_scale", "rotor_scale"):
        values = [getattr(p, key) for p in perturbations]
        out[key] = [min(values), max(values)]
    out["battery"] = sorted({p.battery for p in perturbations})
    out["compute_delay_samples"] = sorted({int(p.compute_delay) for p in perturbations})
    return out


def perturb(cv: CompiledVehicle, options: np.ndarray, p: Perturbation) -> np.ndarray:
    """The options vector of a variation (the kernel scales the true mass and inertia; the
    controller's hover thrust and mixer stay nominal)."""
    o = options.copy()
    o[O_MASS_SCALE] *= p.mass_scale
    o[O_INERTIA_SCALE] *= p.inertia_scale
    o[O_ROTOR] *= p.rotor_scale  # 0 (no rotors' momentum in this run) stays 0
    if p.compute_delay:
        o[O_DELAY] = 1.0
    if p.battery == "empty":
        o[O_V0] = cv.voltage_empty_v
    if o[O_LAG] > 0:
        o[O_RISE] *= p.lag_scale
        o[O_FALL] *= p.lag_scale
    return o
