"""The vehicle file: airframe from CAD, propulsion units, battery, sensors, controller.

`load_vehicle` reads and validates a ``vehicle.yaml`` (or a bundled vehicle by name) into a
`Vehicle`: the validated description plus each unit's fitted model, positions relative to the
centre of mass and normalised thrust axes. Every error names the file, the field path and
its line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import (
    AllowInfNan,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from rotortune.airframe.rotor import Rotors, unit_rotors
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.firmware_params import check_names
from rotortune.core.yamlfile import line_of, read_yaml, validate
from rotortune.propulsion.model import UnitModel
from rotortune.propulsion.model_file import load_model

BUNDLED = ("kruk", "falcon-v5")
#: bundled lab rigs (a stand with its own controller), loaded by name like the vehicles
RIGS = ("efrei-1dof",)
Spin = Literal["cw", "ccw"]


def _not_bool(value):
    # YAML reads `true`/`yes`/`on` as booleans, and pydantic would take them as 1 (0 for
    # false): a mass of `true` would fly as 1 kg
    if isinstance(value, bool):
        raise ValueError("expected a number, not a boolean")
    return value


def _finite(value):
    # refused before any range check, which would otherwise report NaN as out of range
    value = _not_bool(value)
    try:
        number = float(value) if isinstance(value, (int, float, str)) else None
    except ValueError:
        return value  # not a number: pydantic says so
    if number is not None and not math.isfinite(number):
        raise ValueError("expected a finite number")
    return value


#: a number in a vehicle or gains file: an int (``6``) or float, never a boolean, NaN or inf
Number = Annotated[float, BeforeValidator(_finite), AllowInfNan(False)]
#: a whole number in a vehicle file, never a boolean
Whole = Annotated[int, BeforeValidator(_not_bool)]
Vec3 = tuple[Number, Number, Number]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Inertia(_Strict):
    """Inertia tensor about the centre of mass in body axes (FRD), kg·m²."""

    xx: Number = Field(gt=0)
    yy: Number = Field(gt=0)
    zz: Number = Field(gt=0)
    xy: Number = 0.0
    xz: Number = 0.0
    yz: Number = 0.0

    @property
    def matrix(self) -> np.ndarray:
        """The symmetric 3x3 tensor (products of inertia as written, J_ij = -∫ x_i x_j dm)."""
        return np.array([[self.xx, self.xy, self.xz],
                         [self.xy, self.yy, self.yz],
                         [self.xz, self.yz, self.zz]])

    @model_validator(mode="after")
    def _physical(self):
        eig = np.linalg.eigvalsh(self.matrix)
        if eig[0] <= 0:
            raise ValueError(f"inertia tensor is not positive definite (principal moments "
                             f"{', '.join(f'{e:.4g}' for e in eig)} kg·m²)")
        if eig[0] + eig[1] < eig[2] * (1 - 1e-9):
            raise ValueError(f"principal moments {', '.join(f'{e:.4g}' for e in eig)} kg·m² "
                             "break the triangle inequality (I1 + I2 >= I3): no real body "
                             "has them")
        return self


class PwmRange(_Strict):
    """ESC pulse width of duty 0 and duty 1, microseconds."""

    min: Number = Field(default=1000.0, ge=500, le=2500)
    max: Number = Field(default=2000.0, ge=500, le=2500)

    @model_validator(mode="after")
    def _order(self):
        if self.max <= self.min:
            raise ValueError(f"max ({self.max:g} us) must exceed min ({self.min:g} us)")
        return self


class Battery(_Strict):
    """Battery pack: cells in series, full/empty voltage under no load, internal resistance."""

    cells: Whole = Field(ge=1, le=24)
    voltage_full_v: Number = Field(gt=0)
    voltage_empty_v: Number = Field(gt=0)
    internal_resistance_ohm: Number = Field(default=0.0, ge=0)
    capacity_ah: Number | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _check(self):
        if self.voltage_empty_v >= self.voltage_full_v:
            raise ValueError("voltage_empty_v must be below voltage_full_v")
        for name in ("voltage_full_v", "voltage_empty_v"):
            per_cell = getattr(self, name) / self.cells
            if not 2.5 <= per_cell <= 4.5:
                raise ValueError(f"{name} is {per_cell:.2f} V per cell for {self.cells} "
                                 "cells; expected 2.5-4.5 V per cell")
        return self


class SensorNoise(_Strict):
    """Standard deviations of measurement noise, SI units."""

    attitude_rad: Number = Field(default=0.0, ge=0)
    rate_rad_s: Number = Field(default=0.0, ge=0)
    altitude_m: Number = Field(default=0.0, ge=0)
    vertical_speed_m_s: Number = Field(default=0.0, ge=0)
    # accelerometer, for ArduPilot's accel loop
    vertical_accel_m_s2: Number = Field(default=0.0, ge=0)


class Sensors(_Strict):
    noise: SensorNoise = SensorNoise()
    gyro_cutoff_hz: Number | None = Field(default=None, gt=0)


class PidGains(_Strict):
    """One PID loop: gains, derivative filter cutoff, integrator and output limits."""

    p: Number = Field(ge=0)
    i: Number = Field(default=0.0, ge=0)
    d: Number = Field(default=0.0, ge=0)
    ff: Number = Field(default=0.0, ge=0)
    d_cutoff_hz: Number | None = Field(default=None, gt=0)
    i_limit: Number | None = Field(default=None, gt=0)
    output_limit: Number | None = Field(default=None, gt=0)


class PGain(_Strict):
    p: Number = Field(ge=0)


class AxisLoops(_Strict):
    angle: PGain
    rate: PidGains


class VerticalLoops(_Strict):
    altitude: PGain
    velocity: PidGains


STRUCTURES = ("cascade", "px4", "ardupilot")
#: a lab rig's own controller on one axis (`rotortune.control.rig`)
RIG_STRUCTURES = ("pid", "discrete")


class TermScale(_Strict):
    """The firmware's own factor on each PID term (e.g. a derivative gain multiplied by 1000
    in the code): the term is ``scale * gain * signal``."""

    p: Number = 1.0
    i: Number = 1.0
    d: Number = 1.0


class RigPid(_Strict):
    """A rig's discrete PID on one axis, as its firmware runs it once per sample.

    Positional form: ``u = bias + kp·sp·e + ki·si·S + kd·sd·D`` with the error ``e`` in
    `unit`, ``S`` the running sum of the errors (per sample, no dt: a firmware that
    multiplies by dt has dt in its ki) and ``D`` the change of the error since the last
    sample (``derivative: error``) or minus the change of the measurement
    (``measurement``). Incremental (velocity) form: ``u += kp·sp·(e - e1) + ki·si·e +
    kd·sd·(e - 2 e1 + e2)`` from ``bias``. The command is clipped to
    [output_min, output_max], in the firmware's own units.
    """

    loop: Literal["angle", "rate"] = "angle"
    unit: Literal["deg", "rad"] = "deg"
    sample_time_s: Number = Field(gt=0, le=1.0)
    form: Literal["positional", "incremental"] = "positional"
    derivative: Literal["error", "measurement"] = "error"
    kp: Number = 0.0
    ki: Number = 0.0
    kd: Number = 0.0
    scale: TermScale = TermScale()
    bias: Number = 0.0
    i_limit: Number | None = Field(default=None, gt=0)
    output_min: Number | None = None
    output_max: Number | None = None

    @model_validator(mode="after")
    def _limits(self):
        lo, hi = self.output_min, self.output_max
        if lo is not None and hi is not None and not hi > lo:
            raise ValueError(f"output_max {hi:g} is not above output_min {lo:g}")
        return self


class RigDiscrete(_Strict):
    """A z-domain transfer function from the error (in `unit`) to the command:
    ``U(z)/E(z) = (b0 + b1 z^-1 + ...) / (a0 + a1 z^-1 + ...)``, one step per sample."""

    loop: Literal["angle", "rate"] = "angle"
    unit: Literal["deg", "rad"] = "deg"
    sample_time_s: Number = Field(gt=0, le=1.0)
    numerator: list[Number] = Field(min_length=1, max_length=8)
    denominator: list[Number] = Field(min_length=1, max_length=8)
    bias: Number = 0.0
    output_min: Number | None = None
    output_max: Number | None = None

    @model_validator(mode="after")
    def _coefficients(self):
        if abs(self.denominator[0]) < 1e-12:
            raise ValueError("denominator[0] (a0) must not be zero: the law has to be causal")
        lo, hi = self.output_min, self.output_max
        if lo is not None and hi is not None and not hi > lo:
            raise ValueError(f"output_max {hi:g} is not above output_min {lo:g}")
        return self


class RigOutput(_Strict):
    """How the command drives one motor's duty: ``duty = clip(offset + gain·f(u), min, max)``
    with ``f(u) = u`` (``side: both``: around a base duty), ``max(u, 0)`` (``positive``:
    this motor pushes for a positive command) or ``max(-u, 0)`` (``negative``)."""

    motor: Whole = Field(ge=0)
    side: Literal["both", "positive", "negative"] = "both"
    offset: Number = 0.0
    gain: Number
    min: Number = Field(default=0.0, ge=0, le=1)
    max: Number = Field(default=1.0, ge=0, le=1)

    @model_validator(mode="after")
    def _range(self):
        if not self.max > self.min:
            raise ValueError(f"max {self.max:g} is not above min {self.min:g}")
        return self


class Controller(_Strict):
    """Controller structure and gains.

    ``cascade`` (rotortune's own): per axis angle P -> rate PID giving torque in N·m, vertical
    altitude P -> climb-rate PID giving thrust in N, the inverse-model mixer. ``px4`` and
    ``ardupilot``: the firmware's own structure, its gains given as firmware parameters by
    name in ``params`` (e.g. ``MC_ROLLRATE_P``, ``ATC_RAT_RLL_P``), in the firmware's units.
    ``pid`` and ``discrete``: a lab rig's own controller on the stand's axis (``pid`` or
    ``discrete`` section) and how its command drives each motor (``outputs``).
    """

    structure: Literal["cascade", "px4", "ardupilot", "pid", "discrete"] = "cascade"
    roll: AxisLoops | None = None
    pitch: AxisLoops | None = None
    yaw: AxisLoops | None = None
    vertical: VerticalLoops | None = None
    params: dict[str, Number] | None = None
    pid: RigPid | None = None
    discrete: RigDiscrete | None = None
    outputs: list[RigOutput] | None = Field(default=None, min_length=1)

    @model_validator(mode="after")
    def _loops_or_params(self):
        loops = [n for n in ("roll", "pitch", "yaw", "vertical") if getattr(self, n) is not None]
        rig = [n for n in ("pid", "discrete", "outputs") if getattr(self, n) is not None]
        if self.structure in RIG_STRUCTURES:
            other = loops + (["params"] if self.params is not None else []) + [
                n for n in RIG_STRUCTURES if n != self.structure and getattr(self, n) is not None]
            if other:
                raise ValueError(f"structure {self.structure} takes a '{self.structure}' "
                                 f"section and 'outputs', not {', '.join(other)}")
            if getattr(self, self.structure) is None or self.outputs is None:
                missing = [n for n in (self.structure, "outputs") if getattr(self, n) is None]
                raise ValueError(f"structure {self.structure} needs its "
                                 f"{' and '.join(repr(m) for m in missing)} section")
            motors = [o.motor for o in self.outputs]
            if len(set(motors)) != len(motors):
                raise ValueError(f"outputs drive motor(s) {sorted(motors)}: each motor once")
            return self
        if rig:
            raise ValueError(f"{', '.join(repr(r) for r in rig)} belong to a rig controller "
                             "(structure pid or discrete)")
        if self.structure == "cascade" and self.params is not None:
            raise ValueError("'params' (firmware parameters) need structure px4 or ardupilot")
        if self.structure != "cascade" and loops:
            raise ValueError(f"structure {self.structure} takes its gains as firmware "
                             f"'params', not {', '.join(loops)} sections")
        return self


class MotorLag(_Strict):
    """First-order motor/ESC response (``rotortune bench lag``): time constants, seconds."""

    rise_s: Number = Field(gt=0, le=2.0)
    fall_s: Number = Field(gt=0, le=2.0)


class Stand(_Strict):
    """Rotary test stand: one rotational degree of freedom about a pivot."""

    axis: Literal["roll", "pitch"]
    pivot_offset_m: Vec3 = (0.0, 0.0, 0.0)
    viscous_nms_rad: Number = Field(default=0.0, ge=0)
    coulomb_nm: Number = Field(default=0.0, ge=0)
    added_inertia_kgm2: Number = Field(default=0.0, ge=0)
    noise_scale: Number = Field(default=1.0, ge=0)


#: the idle duty (spin-min) above the ESC's start threshold on the bench, by default
IDLE_MARGIN = 0.03
#: the idle duty of a unit whose model keeps no start threshold (ArduPilot's MOT_SPIN_MIN
#: default: an ESC starts below it on most multirotors)
IDLE_FALLBACK = 0.15
#: idle duties are below this: half the range idling is a misunderstanding, not an idle
IDLE_MAX = 0.5


PositiveOrList = Annotated[float, Field(gt=0)] | list[Annotated[float, Field(gt=0)]]


class RotorSpec(_Strict):
    """A unit's rotors (`rotortune.airframe.rotor`): the inertia about the spin axis, given
    or estimated from the propeller and the bell, and optionally the motor's kv; a value or
    ``[upper, lower]`` for a coaxial unit."""

    inertia_kg_m2: PositiveOrList | None = None
    # inertia_kg_m2 measured (a pendulum; the default) or itself an estimate (CAD, a
    # datasheet): the robust set's range on it (rotortune.airframe.rotor)
    inertia_measured: bool | None = None
    propeller_mass_kg: PositiveOrList | None = None
    propeller_diameter_m: PositiveOrList | None = None
    bell_mass_kg: PositiveOrList | None = None
    bell_radius_m: PositiveOrList | None = None
    kv_rpm_per_v: PositiveOrList | None = None
    blades: Whole = Field(default=2, ge=1, le=8)  # per propeller: the blade-pass frequency


class UnitSpec(_Strict):
    """One propulsion unit as the file describes it."""

    name: str = Field(min_length=1)
    kind: Literal["single", "coaxial"]
    model: str = Field(min_length=1)
    position_m: Vec3
    axis: Vec3 = (0.0, 0.0, -1.0)
    motors: list[Whole]
    spin: Spin | list[Spin]
    split: Literal["torque", "ratio"] = "torque"
    lower_ratio: Number = Field(default=1.0, ge=0, le=10)
    # the duty each motor idles at in flight (spin-min); None: from the model's bench data
    idle_duty: Number | list[Number] | None = None
    # the rotors' inertia about the spin axis (and speed source); None: left out
    rotor: RotorSpec | None = None

    @field_validator("idle_duty")
    @classmethod
    def _idle(cls, v):
        for x in [v] if isinstance(v, (int, float)) else (v or []):
            if not 0.0 <= x < IDLE_MAX:
                raise ValueError(f"idle duty {x:g} is outside [0, {IDLE_MAX:g}): the duty a "
                                 "motor idles at in flight (spin-min), a fraction of the "
                                 "PWM range (0.08 is 8 %)")
        return v

    @field_validator("axis")
    @classmethod
    def _axis(cls, v):
        n = float(np.linalg.norm(v))
        if n < 1e-6:
            raise ValueError("thrust axis must be a non-zero vector")
        return tuple(float(x) / n for x in v)

    @model_validator(mode="after")
    def _motors(self):
        want = 1 if self.kind == "single" else 2
        if len(self.motors) != want:
            raise ValueError(f"a {self.kind} unit has {want} motor output(s), got "
                             f"{len(self.motors)}")
        spins = [self.spin] if isinstance(self.spin, str) else list(self.spin)
        if len(spins) != want:
            raise ValueError(f"a {self.kind} unit needs {want} spin direction(s) "
                             f"({'cw or ccw' if want == 1 else '[upper, lower]'})")
        if isinstance(self.idle_duty, list) and len(self.idle_duty) != want:
            raise ValueError(f"idle_duty of a {self.kind} unit is one duty for "
                             f"{'its motor' if want == 1 else 'both motors'} or a list of "
                             f"{want} ({'[duty]' if want == 1 else '[upper, lower]'}), got "
                             f"{len(self.idle_duty)}")
        return self

    @property
    def spins(self) -> tuple[str, ...]:
        """Spin of each motor, seen from above (along the thrust axis, from its tip)."""
        return (self.spin,) if isinstance(self.spin, str) else tuple(self.spin)


class VehicleSpec(_Strict):
    """The validated contents of a vehicle file (see docs/file-formats.md)."""

    name: str = Field(min_length=1)
    description: str = ""
    mass_kg: Number = Field(gt=0, le=1000)
    inertia_kgm2: Inertia
    center_of_mass_m: Vec3 = (0.0, 0.0, 0.0)
    loop_rate_hz: Number = Field(default=400.0, ge=20, le=20000)
    pwm_us: PwmRange = PwmRange()
    battery: Battery
    units: list[UnitSpec] = Field(min_length=1)
    sensors: Sensors = Sensors()
    motor_lag: MotorLag | None = None
    controller: Controller | None = None
    stand: Stand | None = None

    @model_validator(mode="after")
    def _units(self):
        names = [u.name for u in self.units]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"unit names must be unique: {', '.join(sorted(dup))} repeated")
        motors = [m for u in self.units for m in u.motors]
        if sorted(motors) != list(range(len(motors))):
            raise ValueError(f"motor outputs must be unique and contiguous from 0 "
                             f"(0..{len(motors) - 1}); got {sorted(motors)}")
        ctl = self.controller
        if ctl is not None and ctl.structure in RIG_STRUCTURES:
            if self.stand is None:
                raise ValueError(f"a rig controller (structure {ctl.structure}) runs the "
                                 "stand: the file needs a 'stand' section")
            bad = [o.motor for o in ctl.outputs or () if o.motor >= len(motors)]
            if bad:
                raise ValueError(f"controller outputs drive motor(s) {bad}: the units have "
                                 f"motors 0..{len(motors) - 1}")
        return self


@dataclass(frozen=True)
class Unit:
    """A propulsion unit ready for physics: model, lever arm, axis and spin signs.

    Attributes
    ----------
    spec : UnitSpec
    model : UnitModel
    arm_m : ndarray (3,)
        Position relative to the centre of mass, body FRD, metres.
    axis : ndarray (3,)
        Unit thrust direction in body FRD.
    spin_sign : ndarray
        +1 for cw, -1 for ccw per motor; reaction torque vector = spin_sign * Q * axis.
    idle_duty : tuple of float
        The duty each motor idles at in flight (spin-min; coaxial: upper, lower): the
        vehicle file's, else the ESC start threshold of the model's bench data plus
        `IDLE_MARGIN` (`IDLE_FALLBACK` where the model keeps none).
    idle_note : str or None
        How the idle was assumed when the file does not give it.
    rotors : Rotors
        Each motor's rotor inertia and speed curve (`rotortune.airframe.rotor`).
    """

    spec: UnitSpec
    model: UnitModel
    arm_m: np.ndarray
    axis: np.ndarray
    spin_sign: np.ndarray
    idle_duty: tuple[float, ...]
    idle_note: str | None = None
    rotors: Rotors = Rotors((), None)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def kind(self) -> str:
        return self.spec.kind


@dataclass(frozen=True)
class Vehicle:
    """A validated vehicle with its unit models loaded.

    Attributes
    ----------
    spec : VehicleSpec
        Everything the file says, validated.
    units : tuple of Unit
    path : Path
        The vehicle file.
    """

    spec: VehicleSpec
    units: tuple[Unit, ...]
    path: Path

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def mass_kg(self) -> float:
        return self.spec.mass_kg

    @property
    def inertia(self) -> np.ndarray:
        """Inertia tensor (3x3) about the centre of mass, kg·m²."""
        return self.spec.inertia_kgm2.matrix

    @property
    def n_motors(self) -> int:
        return sum(len(u.spec.motors) for u in self.units)

    @property
    def idle_duty(self) -> np.ndarray:
        """(n_motors,) the idle duty (spin-min) of every motor output."""
        out = np.zeros(self.n_motors)
        for u in self.units:
            out[list(u.spec.motors)] = u.idle_duty
        return out

    @property
    def idle_notes(self) -> list[str]:
        """How the idle duties the file does not give were assumed: one note per
        assumption, naming the units it applies to.

        Examples
        --------
        >>> load_vehicle("falcon-v5").idle_notes  # doctest: +NORMALIZE_WHITESPACE
        ['units front-right, rear-left, front-left, rear-right: idle duty 0.155 (upper),
        0.28 (lower) assumed: the ESC start threshold on the bench (0.125 by rpm, 0.25 by
        thrust) + 0.03 (units[i].idle_duty in the vehicle file sets it)']
        """
        groups: dict[str, list[str]] = {}
        for u in self.units:
            if u.idle_note is not None:
                groups.setdefault(u.idle_note, []).append(u.name)
        return [f"unit{'s' if len(names) > 1 else ''} {', '.join(names)}: {note} "
                "(units[i].idle_duty in the vehicle file sets it)"
                for note, names in groups.items()]

    @property
    def rotor_notes(self) -> list[str]:
        """What was assumed of the rotors, one note per assumption naming its units; a
        warning for units with no rotor inertia (their spin-up reaction and gyroscopic
        torque are left out of the plant).

        Examples
        --------
        >>> print(load_vehicle("kruk").rotor_notes[0])  # doctest: +NORMALIZE_WHITESPACE
        units front, rear: rotor inertia 0.000374 kg·m² estimated: the propeller as a uniform
        rod of its diameter, the bell as a thin ring (both overestimates; x0.4-1.0 of it in the
        robust set); the lower rotor's speed assumed equal to the upper's at the same duty (the
        bench's speed sensor saw the upper; +-10 % in the robust set)
        """
        groups: dict[str, list[str]] = {}
        missing = []
        for u in self.units:
            if not any(j > 0 for j in u.rotors.inertia_kg_m2):
                missing.append(u.name)
            elif u.rotors.note is not None:
                groups.setdefault(u.rotors.note, []).append(u.name)
        out = [f"unit{'s' if len(names) > 1 else ''} {', '.join(names)}: {note}"
               for note, names in groups.items()]
        if missing:
            out.append(f"warning: no rotor inertia for unit{'s' if len(missing) > 1 else ''} "
                       f"{', '.join(missing)}: the reaction of their rotors speeding up and "
                       "the gyroscopic torque are left out, and the yaw margins are "
                       "optimistic (units[i].rotor in the vehicle file)")
        lo, hi = self.rotor_momentum_range
        if (lo, hi) != (1.0, 1.0):
            sources = sorted({f"inertia {i}" for u in self.units for i, j in
                              zip(u.rotors.inertia_source, u.rotors.inertia_kg_m2) if j > 0}
                             | {f"speed {s}" for u in self.units for s in u.rotors.speed_source})
            out.append(f"rotors' angular momentum x{lo:.3g}-{hi:.3g} in the robust set and the "
                       f"Monte Carlo draws ({', '.join(sources)})")
        return out

    @property
    def rotor_momentum_range(self) -> tuple[float, float]:
        """(low, high) factor on every rotor's angular momentum that the robust set and the
        Monte Carlo draws cover: the widest any unit's estimated or measured inertia and
        speed span (`rotortune.airframe.rotor`); (1, 1) without rotor inertia.

        Examples
        --------
        >>> load_vehicle("kruk").rotor_momentum_range  # estimated inertia, coaxial lowers
        (0.342, 1.155)
        """
        ranges = [u.rotors.momentum_range() for u in self.units]
        return (round(min(r[0] for r in ranges), 6), round(max(r[1] for r in ranges), 6))

    @property
    def rotor_inertia(self) -> np.ndarray:
        """(n_motors,) each motor's rotor inertia about its spin axis, kg·m² (0: none)."""
        out = np.zeros(self.n_motors)
        for u in self.units:
            if u.rotors.inertia_kg_m2:
                out[list(u.spec.motors)] = u.rotors.inertia_kg_m2
        return out


def bundled_vehicle_path(name: str) -> Path:
    """Path of a bundled reference vehicle's file (``kruk``, ``falcon-v5``) or rig's
    (``efrei-1dof``)."""
    if name not in BUNDLED + RIGS:
        raise InputError(f"no bundled vehicle '{name}' (bundled: "
                         f"{', '.join(BUNDLED + RIGS)})")
    return Path(str(resources.files("rotortune") / "data" / name / "vehicle.yaml"))


def resolve_vehicle_path(name_or_path: str | Path) -> Path:
    """A vehicle file path, or a bundled vehicle's name, as a path."""
    if str(name_or_path) in BUNDLED + RIGS and not Path(name_or_path).exists():
        return bundled_vehicle_path(str(name_or_path))
    return Path(name_or_path)


def _shared_outputs(doc: dict, root, path: Path) -> None:
    """Refuse two units driving one motor output, at the line of the second unit using it
    (the schema's own check sees only the whole list of units)."""
    units = doc.get("units")
    if not isinstance(units, list):
        return
    first: dict[int, str] = {}
    for i, unit in enumerate(units):
        motors = unit.get("motors") if isinstance(unit, dict) else None
        if not isinstance(motors, list):
            continue
        name = unit.get("name", f"units[{i}]")
        for m in motors:
            if not isinstance(m, int) or isinstance(m, bool):
                continue
            if m in first:
                other = first[m]
                raise InputError(
                    f"motor output {m} is already used by unit '{other}': each output drives "
                    f"one motor" if other != name else
                    f"motor output {m} is given twice in unit '{name}'",
                    file=path, line=line_of(root, ("units", i, "motors")),
                    field=f"units[{i}].motors")
            first[m] = name


def idle_duty(spec: UnitSpec, model: UnitModel, index: int = 0
              ) -> tuple[tuple[float, ...], str | None]:
    """(idle duty of each motor, how it was assumed) of one unit: the file's `idle_duty`
    (note None), else each motor's ESC start threshold on the bench (`UnitModel.start_duty`)
    plus `IDLE_MARGIN`, `IDLE_FALLBACK` where the model keeps none.

    Examples
    --------
    >>> kruk = load_vehicle("kruk")
    >>> front = kruk.units[0]
    >>> idle, note = idle_duty(front.spec, front.model)
    >>> idle
    (0.155, 0.28)
    >>> print(note)  # doctest: +NORMALIZE_WHITESPACE
    idle duty 0.155 (upper), 0.28 (lower) assumed: the ESC start threshold on the bench
    (0.125 by rpm, 0.25 by thrust) + 0.03
    """
    n = model.n_motors
    given = spec.idle_duty
    if given is not None:
        chosen = [float(given)] * n if isinstance(given, (int, float)) else list(given)
        return tuple(float(x) for x in chosen), None
    start = model.start_duty or (None,) * n
    evidence = list((model.report.get("esc_start") or {}).get("evidence") or ["bench"] * n)
    names = ("",) if n == 1 else (" (upper)", " (lower)")
    idle, found, missing = [], [], []
    for m in range(n):
        s = start[m]
        if s is None:
            idle.append(IDLE_FALLBACK)
            missing.append(m)
            continue
        idle.append(round(s + IDLE_MARGIN, 6))
        found.append(f"{s:g} by {evidence[m] if m < len(evidence) else 'bench'}")
    values = ", ".join(f"{x:g}{names[m]}" for m, x in enumerate(idle))
    if missing:
        which = "" if n == 1 else " for the " + " and ".join(names[m].strip(" ()")
                                                           for m in missing)
        why = (f"its model keeps no ESC start threshold{which} (fitted by an older "
               f"rotortune, or made by hand): {IDLE_FALLBACK:g}, ArduPilot's default "
               "MOT_SPIN_MIN" + (f"; the bench's ({', '.join(found)}) + {IDLE_MARGIN:g} "
                                 "for the other" if found else ""))
    else:
        why = f"the ESC start threshold on the bench ({', '.join(found)}) + {IDLE_MARGIN:g}"
    bad = [x for x in idle if x >= IDLE_MAX]
    if bad:
        raise InputError(f"unit {spec.name}: the ESC start threshold on the bench + "
                         f"{IDLE_MARGIN:g} gives an idle duty of {bad[0]:g}, not below "
                         f"{IDLE_MAX:g}: check the bench data or set units[{index}].idle_duty",
                         field=f"units[{index}].idle_duty")
    return tuple(idle), f"idle duty {values} assumed: {why}"


def _firmware_params(spec: VehicleSpec, root, path: Path) -> None:
    """Refuse a misspelt firmware parameter in the controller section (see `check_names`)."""
    ctl = spec.controller
    if ctl is not None and ctl.structure in ("px4", "ardupilot") and ctl.params:
        check_names(ctl.structure, ctl.params, file=path, field_prefix="controller.params.",
                    line=lambda n: line_of(root, ("controller", "params", n)))


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Read, validate and load a vehicle file or a bundled vehicle by name.

    Model paths in the file are relative to the file's folder.

    Raises
    ------
    InputError
        Naming the file, the field path (e.g. ``units[2].position_m``), its line, and what
        was expected.

    Examples
    --------
    >>> kruk = load_vehicle("kruk")
    >>> kruk.name, kruk.n_motors, [u.kind for u in kruk.units]
    ('Kruk', 8, ['coaxial', 'single', 'single', 'coaxial', 'single', 'single'])
    >>> kruk.units[0].name, kruk.units[0].arm_m.round(3), kruk.units[0].spin_sign
    ('front', array([ 0.485,  0.   , -0.08 ]), array([ 1., -1.]))
    >>> try:
    ...     load_vehicle("hawk")
    ... except InputError as exc:
    ...     print(exc)
    hawk: vehicle file not found (or give a bundled name: kruk, falcon-v5)
    """
    path = resolve_vehicle_path(name_or_path)
    doc, root = read_yaml(path, "vehicle file not found (or give a bundled name: "
                                f"{', '.join(BUNDLED)})")
    if not isinstance(doc, dict):
        raise InputError("expected a YAML mapping of vehicle fields", file=path)
    _shared_outputs(doc, root, path)
    spec = validate(VehicleSpec, doc, file=path, root=root)
    _firmware_params(spec, root, path)
    units = []
    cm = np.asarray(spec.center_of_mass_m)
    for i, u in enumerate(spec.units):
        model_path = (path.parent / u.model)
        try:
            model = load_model(model_path)
        except InputError as exc:
            raise InputError(f"unit model: {exc}", file=path, field=f"units[{i}].model",
                             line=line_of(root, ("units", i, "model"))) from None
        if model.kind != u.kind:
            raise InputError(f"unit is {u.kind} but its model {u.model} is {model.kind}",
                             file=path, field=f"units[{i}].model",
                             line=line_of(root, ("units", i, "model")))
        try:
            idle, note = idle_duty(u, model, i)
        except InputError as exc:
            raise InputError(exc.message, file=path, field=exc.field,
                             line=line_of(root, ("units", i, "model"))) from None
        try:
            rotors = unit_rotors(u.rotor, model, i, u.name)
        except InputError as exc:
            raise InputError(exc.message, file=path, field=exc.field,
                             line=line_of(root, ("units", i, "rotor"))) from None
        units.append(Unit(u, model, np.asarray(u.position_m) - cm, np.asarray(u.axis),
                          np.array([1.0 if s == "cw" else -1.0 for s in u.spins]), idle,
                          note, rotors))
    return Vehicle(spec, tuple(units), path)


def write_vehicle_with_noise(source: str | Path, out: str | Path,
                             noise: dict[str, float]) -> Path:
    """Write a copy of a vehicle file with `noise` merged into ``sensors.noise``.

    The source is never overwritten (`out` must differ); model paths are rewritten relative
    to the new file's folder, and the copy is validated by loading it before it replaces
    anything. Comments of the source are not carried over (PyYAML drops them).
    """
    import os

    src = resolve_vehicle_path(source)
    out = Path(out)
    if out.resolve() == src.resolve():
        raise InputError("will not overwrite the vehicle file: give another --out", file=out)
    load_vehicle(src)  # the source must be valid to begin with
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    for unit in doc["units"]:
        model = (src.parent / unit["model"]).resolve()
        unit["model"] = os.path.relpath(model, out.resolve().parent)
    sensors = doc.setdefault("sensors", {}) or {}
    doc["sensors"] = sensors
    sensors["noise"] = {**(sensors.get("noise") or {}), **{k: float(v) for k, v in noise.items()}}
    text = (f"# {doc.get('name', 'vehicle')}: copy of {src.name} with sensors.noise from the "
            "bench (rotortune bench noise)\n" + yaml.safe_dump(doc, sort_keys=False))
    return write_vehicle_text(out, text)


def write_vehicle_text(out: Path, text: str) -> Path:
    """Write a vehicle file atomically, only once `text` loads as a valid vehicle where it
    will stand (relative model paths resolve from `out`'s folder)."""

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.check.yaml")
    try:
        tmp.write_text(text, encoding="utf-8")
        load_vehicle(tmp)
    finally:
        tmp.unlink(missing_ok=True)
    return write_text_atomic(out, text)
