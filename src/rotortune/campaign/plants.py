"""Random plants for a Monte Carlo check: stated distributions, drawn per sample, and the
kernel arrays of each.

The tuning's robust set (`rotortune.tuning.robust`) is ten fixed corners (thirteen with the
rotors' momentum); a certificate asks what happens between and beyond them. Every sample is a
plant drawn from `Distributions` (the defaults reach past the robust set on every factor it
has, and add factors it has not):

========================  ==================================================================
mass                      x U(0.85, 1.15)                       (robust set: +-10 %)
inertia tensor            each principal moment x U(0.7, 1.3), capped by the triangle
                          inequality (no moment above the sum of the other two), the
                          principal axes turned by a random rotation of up to 5 deg about a
                          uniform random axis: products of inertia appear (robust: +-20 %,
                          all moments together)
centre of mass            offset from the nominal by U(-1, 1) x 2 % of the mean arm
                          (horizontal distance of the units from the centre of mass) in x
                          and y, and 5 % of it in z (every unit's arm changes; the mixer
                          does not know)
thrust, torque per unit   x U(0.95, 1.05) and x U(0.9, 1.1), each unit its own
one weak unit             one unit (uniform) loses another U(0, 15 %) of thrust and torque
motor lag                 rise and fall time constants x log-uniform(1/2, 2)  (robust: 0.5 to
                          1.5; no effect on a vehicle file without motor_lag)
compute delay             the one-sample delay on with probability 1/2 (the tuning flies
                          without it)
battery                   open-circuit voltage U(empty, full), constant over the run
sensor noise              every standard deviation x log-uniform(1/2, 2)
rotors' momentum          every rotor's inertia x speed x U(low, high) of the vehicle's
                          `rotor_momentum_range` (what is estimated of them: Kruk's
                          estimated inertia 0.342 to 1.155; robust set: both ends)
========================  ==================================================================

Only the plant is drawn: the controller keeps the nominal hover thrust, mixer and inverse
tables, as the real one would. A unit's current is not scaled (it only matters with battery
sag, which a check does not run). A coaxial unit is weakened as a whole (its two motors
share one model).

Sample `i` of seed `s` draws from ``SeedSequence(s, spawn_key=(i,))`` (numpy's `spawn` child
`i`), in a fixed order, so its plant is the same whatever else is drawn or however samples
are split among workers.

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> from rotortune.sim.run import compiled
>>> cv = compiled(load_vehicle("kruk"))
>>> s = draw(cv, seed=7, indices=range(1000))
>>> len(s), s.inertia.shape, s.thrust_scale.shape
(1000, (1000, 3, 3), (1000, 6))
>>> bool(s.mass_scale.min() >= 0.85 and s.mass_scale.max() <= 1.15)
True
>>> round(float(s.compute_delay.mean()), 2), bool(draw(cv, 7, [5]).sample(0) == s.sample(5))
(0.47, True)
"""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rotortune.dynamics.compile import CompiledVehicle, SimOptions
from rotortune.dynamics.kernel import PlantArrays
from rotortune.propulsion.compiled import HEADER


@dataclass(frozen=True)
class Distributions:
    """The distributions of a check's random plants (see the module's table).

    Attributes
    ----------
    mass : float
        Half-width of the uniform mass factor (0.15: x U(0.85, 1.15)).
    inertia : float
        Half-width of each principal moment's uniform factor.
    inertia_tilt_deg : float
        Largest rotation of the principal axes, degrees.
    com_xy, com_z : float
        Half-widths of the centre-of-mass offset, as fractions of the mean arm.
    thrust, torque : float
        Half-widths of every unit's thrust and torque factors.
    weak : float
        Largest extra loss of the one weakened unit (0.15: up to 15 %).
    lag : float
        The motors' time constants x log-uniform(1 / lag, lag).
    compute_delay : float
        Probability of the one-sample compute delay.
    noise : float
        Sensor noise x log-uniform(1 / noise, noise).
    rotor : (low, high) or None
        The rotors' momentum x U(low, high); None: the vehicle's `rotor_momentum_range`.
    """

    mass: float = 0.15
    inertia: float = 0.30
    inertia_tilt_deg: float = 5.0
    com_xy: float = 0.02
    com_z: float = 0.05
    thrust: float = 0.05
    torque: float = 0.10
    weak: float = 0.15
    lag: float = 2.0
    compute_delay: float = 0.5
    noise: float = 2.0
    rotor: tuple[float, float] | None = None

    def to_dict(self) -> dict:
        """The distributions as the certificate states them."""
        return {
            "mass_scale": f"U({1 - self.mass:g}, {1 + self.mass:g})",
            "principal_inertia_scale": f"U({1 - self.inertia:g}, {1 + self.inertia:g}) each, "
                                       "triangle inequality kept",
            "principal_axes_rotation_deg": f"U(0, {self.inertia_tilt_deg:g}) about a uniform "
                                           "random axis",
            "com_offset": f"U(-1, 1) x {self.com_xy:g} (x, y), {self.com_z:g} (z) of the mean "
                          "arm",
            "unit_thrust_scale": f"U({1 - self.thrust:g}, {1 + self.thrust:g}) each unit",
            "unit_torque_scale": f"U({1 - self.torque:g}, {1 + self.torque:g}) each unit",
            "weak_unit": f"one unit (uniform) x U({1 - self.weak:g}, 1) on thrust and torque",
            "motor_lag_scale": f"log-uniform({1 / self.lag:g}, {self.lag:g})",
            "compute_delay": f"one sample, probability {self.compute_delay:g}",
            "battery_voltage": "U(empty, full), constant",
            "noise_scale": f"log-uniform({1 / self.noise:g}, {self.noise:g})",
            "rotor_momentum_scale": ("U(the vehicle's rotor_momentum_range)"
                                     if self.rotor is None
                                     else f"U({self.rotor[0]:g}, {self.rotor[1]:g})"),
        }


@dataclass(frozen=True)
class PlantSamples:
    """Drawn plants, one row each (a chunk of them is what a worker gets).

    Attributes
    ----------
    index : (n,) int
        The sample numbers (the spawn keys).
    mass_scale, lag_scale, voltage_v, noise_scale, weak_factor : (n,) float
    inertia : (n, 3, 3) float
        The true inertia tensor, kg·m² (body FRD, about the true centre of mass).
    com_offset_m : (n, 3) float
        The true centre of mass from the nominal one, body FRD.
    thrust_scale, torque_scale : (n, units) float
        Every unit's factors, the weak unit's `weak_factor` included.
    weak_unit : (n,) int
    compute_delay : (n,) bool
    noise_seed : (n,) int
        Seed of the sample's sensor noise draws.
    rotor_scale : (n,) float
        Factor on every rotor's angular momentum.
    """

    index: np.ndarray
    mass_scale: np.ndarray
    inertia: np.ndarray
    com_offset_m: np.ndarray
    thrust_scale: np.ndarray
    torque_scale: np.ndarray
    weak_unit: np.ndarray
    weak_factor: np.ndarray
    lag_scale: np.ndarray
    compute_delay: np.ndarray
    voltage_v: np.ndarray
    noise_scale: np.ndarray
    noise_seed: np.ndarray
    rotor_scale: np.ndarray

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, rows) -> PlantSamples:
        """The samples of `rows` (a slice or index array), as arrays."""
        return PlantSamples(**{f.name: getattr(self, f.name)[rows]
                               for f in dataclasses.fields(self)})

    def sample(self, row: int) -> dict:
        """One sample as plain numbers (what `rotortune sim --sample` reads back exactly)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)[row]
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v.item()
        return out

    @classmethod
    def from_dicts(cls, rows: Iterable[dict]) -> PlantSamples:
        """Samples from `sample` dicts (a replay's)."""
        rows = list(rows)
        dtypes = {"index": np.int64, "weak_unit": np.int64, "noise_seed": np.int64,
                  "compute_delay": bool}
        defaults = {"rotor_scale": 1.0}  # a sample written before the rotors were drawn
        return cls(**{f.name: np.array([r.get(f.name, defaults[f.name]) if f.name in defaults
                                        else r[f.name] for r in rows],
                                       dtype=dtypes.get(f.name, float))
                      for f in dataclasses.fields(cls)})


def mean_arm_m(cv: CompiledVehicle) -> float:
    """The units' mean horizontal distance from the centre of mass."""
    return float(np.mean(np.hypot(cv.unit_arm[:, 0], cv.unit_arm[:, 1])))


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _one(cv: CompiledVehicle, rng: np.random.Generator, d: Distributions) -> tuple:
    """One sample's values, drawn in a fixed order."""
    n_units = cv.n_units
    mass = rng.uniform(1 - d.mass, 1 + d.mass)
    moments, axes = np.linalg.eigh(cv.inertia)
    moments = moments * rng.uniform(1 - d.inertia, 1 + d.inertia, 3)
    for k in range(3):  # a rigid body's principal moments: none above the other two's sum
        moments[k] = min(moments[k], moments.sum() - moments[k])
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    turn = _rotation(axis, np.deg2rad(rng.uniform(0.0, d.inertia_tilt_deg)))
    axes = turn @ axes
    inertia = axes @ np.diag(moments) @ axes.T
    arm = mean_arm_m(cv)
    com = rng.uniform(-1.0, 1.0, 3) * arm * np.array([d.com_xy, d.com_xy, d.com_z])
    thrust = rng.uniform(1 - d.thrust, 1 + d.thrust, n_units)
    torque = rng.uniform(1 - d.torque, 1 + d.torque, n_units)
    weak_unit = int(rng.integers(n_units))
    weak = rng.uniform(1 - d.weak, 1.0)
    thrust[weak_unit] *= weak
    torque[weak_unit] *= weak
    lag = float(np.exp(rng.uniform(-np.log(d.lag), np.log(d.lag))))
    delay = bool(rng.uniform() < d.compute_delay)
    voltage = rng.uniform(cv.voltage_empty_v, cv.voltage_full_v)
    noise = float(np.exp(rng.uniform(-np.log(d.noise), np.log(d.noise))))
    seed = int(rng.integers(2 ** 62))
    # drawn last: every value drawn before keeps its sample's value of earlier releases
    low, high = d.rotor if d.rotor is not None else cv.rotor_momentum_range
    rotor = float(rng.uniform(low, high)) if high > low else float(low)
    return (mass, 0.5 * (inertia + inertia.T), com, thrust, torque, weak_unit, weak, lag,
            delay, voltage, noise, seed, rotor)


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of sample `index` of `seed`: ``SeedSequence(seed).spawn(...)[index]``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(index),)))


def draw(cv: CompiledVehicle, seed: int, indices: Iterable[int],
         distributions: Distributions = Distributions()) -> PlantSamples:
    """The plants of samples `indices` of `seed` (each from its own generator, `sample_rng`)."""
    idx = np.asarray(list(indices), dtype=np.int64)
    rows = [_one(cv, sample_rng(seed, i), distributions) for i in idx]
    cols = list(zip(*rows)) if rows else [()] * 13
    n_units = cv.n_units

    def stack(k, shape, dtype=float):
        return np.array(cols[k], dtype=dtype).reshape((len(idx), *shape))

    return PlantSamples(
        index=idx, mass_scale=stack(0, ()), inertia=stack(1, (3, 3)),
        com_offset_m=stack(2, (3,)), thrust_scale=stack(3, (n_units,)),
        torque_scale=stack(4, (n_units,)), weak_unit=stack(5, (), np.int64),
        weak_factor=stack(6, ()), lag_scale=stack(7, ()), compute_delay=stack(8, (), bool),
        voltage_v=stack(9, ()), noise_scale=stack(10, ()), noise_seed=stack(11, (), np.int64),
        rotor_scale=stack(12, ()))


# ------------------------------------------------------------------ into the kernel's arrays
def scaled_unit_params(params: np.ndarray, offset: np.ndarray, thrust: np.ndarray,
                       torque: np.ndarray) -> np.ndarray:
    """The packed unit models (`rotortune.propulsion.compiled.pack`, concatenated at
    `offset`) with unit j's thrust times ``thrust[j]`` and torque times ``torque[j]``.

    Both families are linear in their output blocks (polynomial coefficients, Takagi-Sugeno
    consequents), so scaling a block scales that output exactly, everywhere.

    Examples
    --------
    >>> from rotortune.pipeline.reference import reference_folder
    >>> from rotortune.propulsion.compiled import pack, unit_forces
    >>> from rotortune.propulsion.model_file import load_model
    >>> p = pack(load_model(reference_folder("kruk") / "models" / "coaxial.json"))
    >>> q = scaled_unit_params(p, np.array([0, len(p)]), np.array([0.9]), np.array([1.1]))
    >>> a, b = unit_forces(p, 0.6, 0.5, 23.0), unit_forces(q, 0.6, 0.5, 23.0)
    >>> [round(y / x, 12) for x, y in zip(a, b)]
    [0.9, 1.1, 1.0]
    """
    out = np.array(params, dtype=float)
    for j in range(len(offset) - 1):
        o = int(offset[j])
        if out[o] == 0.0:  # polynomial: three blocks of prod(orders + 1)
            size = int(np.prod(out[o + HEADER:o + HEADER + 3] + 1))
            start = o + HEADER + 3
        else:              # Takagi-Sugeno: centres, widths (2R each), then blocks of 4R
            rules = int(out[o + HEADER])
            size = 4 * rules
            start = o + HEADER + 2 + 4 * rules
        out[start:start + size] *= thrust[j]
        out[start + size:start + 2 * size] *= torque[j]
    return out


def sample_vehicle(cv: CompiledVehicle, samples: PlantSamples, row: int) -> CompiledVehicle:
    """`cv` with sample `row`'s true plant: its inertia tensor, the unit arms from its centre
    of mass, its units' thrust and torque. The mass is the options' (`sample_options`); the
    controller's arrays (mixer, inverse tables, hover thrust) stay nominal."""
    inertia = np.ascontiguousarray(samples.inertia[row])
    return dataclasses.replace(
        cv, inertia=inertia, inertia_inv=np.linalg.inv(inertia),
        unit_arm=np.ascontiguousarray(cv.unit_arm - samples.com_offset_m[row]),
        unit_params=scaled_unit_params(cv.unit_params, cv.unit_offset,
                                       samples.thrust_scale[row], samples.torque_scale[row]))


def sample_arrays(base: PlantArrays, cv: CompiledVehicle) -> PlantArrays:
    """The kernel's `PlantArrays` of a sampled vehicle (`sample_vehicle`): `base` with its
    true-plant fields replaced."""
    return base._replace(inertia=cv.inertia, inertia_inv=cv.inertia_inv,
                         unit_arm=cv.unit_arm, unit_params=cv.unit_params)


def sample_options(cv: CompiledVehicle, samples: PlantSamples, row: int,
                   base: SimOptions = SimOptions()) -> SimOptions:
    """The `SimOptions` of sample `row`: its motor lag, battery, compute delay, noise and
    rotors' momentum."""
    lag = None
    if cv.motor_lag_s is not None:
        k = float(samples.lag_scale[row])
        lag = (float(cv.motor_lag_s[0]) * k, float(cv.motor_lag_s[1]) * k)
    return dataclasses.replace(base, motor_lag_s=lag, voltage="constant",
                               voltage_v=float(samples.voltage_v[row]),
                               compute_delay=bool(samples.compute_delay[row]),
                               noise_scale=base.noise_scale * float(samples.noise_scale[row]),
                               rotor_scale=base.rotor_scale * float(samples.rotor_scale[row]))


__all__ = ["Distributions", "PlantSamples", "draw", "mean_arm_m", "sample_arrays",
           "sample_options", "sample_rng", "sample_vehicle", "scaled_unit_params"]
