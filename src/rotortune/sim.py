"""Running simulations: `simulate` one gain set, `simulate_batch` many, `Trajectory` results.

A run takes a vehicle, a scenario (reference signals and duration), gains, a plant and a
seed; it returns a self-describing `Trajectory` with named signals, `.plot()` and `.to_csv()`.
A run that diverges stops early and is marked unstable; in a batch that never raises.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from ._files import atomic_path
from .dynamics.compile import (CompiledVehicle, SimOptions, compile_vehicle, gains_vector,
                               options_vector)
from .dynamics.kernel import N_CHANNELS, N_NOISE, run, run_batch
from .dynamics.layout import N_GAINS
from .errors import InputError
from .signals import Scenario, load_scenario
from .vehicle import Controller, Vehicle, load_vehicle

CHANNELS = ("roll_rad", "pitch_rad", "yaw_rad", "roll_rate_rad_s", "pitch_rate_rad_s",
            "yaw_rate_rad_s", "altitude_m", "vertical_speed_m_s")
REFERENCE = ("roll_rad", "pitch_rad", "yaw_rad", "altitude_m")
AXES = ("roll", "pitch", "yaw", "vertical")
_COMPILED: dict[int, tuple[Vehicle, CompiledVehicle]] = {}


def compiled(vehicle: Vehicle) -> CompiledVehicle:
    """The kernel arrays of `vehicle`, built once per vehicle object."""
    hit = _COMPILED.get(id(vehicle))
    if hit is None or hit[0] is not vehicle:
        if len(_COMPILED) > 8:
            _COMPILED.clear()
        hit = (vehicle, compile_vehicle(vehicle))
        _COMPILED[id(vehicle)] = hit
    return hit[1]


def plant_arrays(cv: CompiledVehicle) -> tuple:
    """The tuple `dynamics.kernel.run` takes."""
    t = cv.tables
    return (cv.mass_kg, cv.inertia, cv.inertia_inv, cv.unit_params, cv.unit_offset,
            cv.unit_motors, cv.unit_coaxial, cv.unit_arm, cv.unit_axis, cv.unit_spin, cv.pinv,
            cv.act_unit, cv.act_torque, t.voltage_v, t.thrust_max, t.single_duty, t.coax_duty,
            t.coax_range, t.coax_base, cv.hover_thrust_n, cv.n_motors, cv.px4_mix, cv.px4_alloc,
            cv.ap_factors)


def stand_axis(vehicle: Vehicle, axis: str | None = None) -> str:
    """The axis the vehicle's stand turns about; an error without a stand section or when
    `axis` names another."""
    if vehicle.spec.stand is None:
        raise InputError("the stand plant needs a 'stand' section in the vehicle file",
                         file=vehicle.path, field="stand")
    turns = vehicle.spec.stand.axis
    if axis not in (None, turns):
        raise InputError(f"the stand turns about {turns}, not {axis}", field="--axis")
    return turns


def resolve_plant(vehicle: Vehicle, plant: str, axis: str | None, scenario: Scenario) -> str:
    """The kernel plant name for (plant, axis): roll/pitch/yaw/vertical, stand-*, full."""
    if plant == "full":
        return "full"
    if plant == "stand":
        turns = stand_axis(vehicle, axis)
        moved = [c for c, spec in scenario.signals.items() if c != turns]
        if moved and turns not in scenario.signals:
            raise InputError(f"scenario '{scenario.name}' moves {', '.join(moved)} but the "
                             f"stand turns about {turns}: use a scenario with a {turns} signal",
                             field="--scenario")
        return f"stand-{turns}"
    if plant == "axis":
        axis = axis or scenario.axis
        if axis not in AXES:
            raise InputError("the axis plant needs an axis (roll, pitch, yaw or vertical): give "
                             "--axis or use a scenario that names one", field="--axis")
        return axis
    raise InputError(f"unknown plant '{plant}' (axis, stand, full)", field="--plant")


def resolve_gains(vehicle: Vehicle, gains) -> np.ndarray:
    """A (`N_GAINS`,) gains vector from None (the vehicle file's), a Controller, a gains file or an
    array."""
    if gains is None:
        if vehicle.spec.controller is None:
            raise InputError("no gains: the vehicle file has no controller section; give "
                             "--gains", file=vehicle.path, field="controller")
        return gains_vector(vehicle.spec.controller, vehicle)
    if isinstance(gains, Controller):
        return gains_vector(gains, vehicle)
    if isinstance(gains, (str, Path)):
        return gains_vector(load_gains(gains), vehicle)
    g = np.asarray(gains, dtype=float)
    if g.shape != (N_GAINS,):
        raise InputError(f"a gains vector has {N_GAINS} values, got shape {g.shape}")
    return g


def load_gains(path: str | Path) -> Controller:
    """Read a gains file: a YAML mapping with a ``controller`` section as in vehicle files,
    or the gains a vehicle flew: a PX4/ArduPilot parameter file (``.params``, ``.param``) or
    the parameters in a log (``.ulg``, ``.bin``), in that firmware's structure."""
    from pydantic import ValidationError

    from ._yaml import _field_path, _line_of, _message, read_yaml

    from .firmware.files import PARAMETER_SUFFIXES, read_params

    path = Path(path)
    if path.suffix.lower() in PARAMETER_SUFFIXES:
        firmware, params = read_params(path)
        return Controller(structure=firmware, params=params)
    doc, root = read_yaml(path, "gains file not found")
    if not isinstance(doc, dict) or "controller" not in doc:
        raise InputError("expected a mapping with a 'controller' section", file=path)
    try:
        return Controller.model_validate(doc["controller"])
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ("controller",) + tuple(err["loc"])
        raise InputError(_message(err), file=path, line=_line_of(root, loc),
                         field=_field_path(loc)) from None


def noise_sd(cv: CompiledVehicle, plant: str, opts: SimOptions) -> np.ndarray:
    """Standard deviation of the noise on every measured channel (`CHANNELS`) of a run:
    the vehicle's, scaled by the options and, on the stand, by the stand's noise scale."""
    att, rate, alt, vz, acc = cv.noise_sd
    sd = np.array([att, att, att, rate, rate, rate, alt, vz, acc]) * opts.noise_scale
    if plant.startswith("stand") and cv.stand is not None:
        sd *= cv.stand[5]
    return sd if opts.noise else np.zeros(N_NOISE)


def noise_draws(seed: int, n: int) -> np.ndarray:
    """(n, N_NOISE) standard normal draws of a seed: the measured channels first, then the
    accelerometer, so the channels' draws do not depend on how many more follow."""
    rng = np.random.default_rng(seed)
    channels = rng.standard_normal((n, N_CHANNELS))
    return np.column_stack([channels, rng.standard_normal((n, N_NOISE - N_CHANNELS))])


def _noise(cv: CompiledVehicle, plant: str, n: int, seed: int, opts: SimOptions):
    return noise_draws(seed, n), noise_sd(cv, plant, opts)


def _setup(vehicle, scenario, plant, axis, opts, duration_s):
    if isinstance(vehicle, (str, Path)):
        vehicle = load_vehicle(vehicle)
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    cv = compiled(vehicle)
    plant_name = resolve_plant(vehicle, plant or scenario.plant or "axis", axis, scenario)
    rate = vehicle.spec.loop_rate_hz
    t = scenario.time(rate) if duration_s is None else np.arange(int(round(duration_s * rate))) / rate
    ref = scenario.reference(t)
    reference = np.column_stack([ref[k] for k in REFERENCE])
    options = options_vector(cv, plant_name, rate, float(t[-1] + 1 / rate) if len(t) else 0.0,
                             opts, vehicle.spec.sensors.gyro_cutoff_hz)
    return vehicle, scenario, cv, plant_name, t, reference, options


def hover_state(reference: np.ndarray, inner_only: bool = False) -> np.ndarray:
    """Full-plant state at rest, level, at the reference's initial altitude (at 0 when the
    reference drives the inner loops: its altitude channel is then a climb rate)."""
    s = np.zeros(9)
    s[0] = 1.0
    s[7] = -reference[0, 3] if len(reference) and not inner_only else 0.0
    return s


@dataclass(frozen=True)
class Trajectory:
    """One simulation run with named signals (SI units, body FRD / world NED).

    Attributes
    ----------
    time : (n,) s, k * dt
    reference : dict name -> (n,)   roll/pitch/yaw [rad], altitude [m, up]
    measured, true : dict name -> (n,)  see `CHANNELS`; measured is what the controller saw
    duty : (n, motors) commanded duty of every motor
    thrust : (n, units) thrust of every unit (N)
    voltage : (n,) V
    saturated : (n,) bool, the mixer could not meet the demand
    stable : bool; False when the run diverged and stopped early (arrays end there)
    plant, axis, seed, vehicle, scenario : what was run
    """

    time: np.ndarray
    reference: dict
    measured: dict
    true: dict
    duty: np.ndarray
    thrust: np.ndarray
    voltage: np.ndarray
    saturated: np.ndarray
    stable: bool
    plant: str
    seed: int
    vehicle: str
    scenario: str
    unit_names: tuple
    effort: float
    command_noise: float
    notes: tuple = ()
    inner_only: bool = False

    @property
    def steps(self) -> int:
        return len(self.time)

    def response(self, axis: str) -> tuple[np.ndarray, np.ndarray]:
        """(reference, true response) of one axis: roll, pitch, yaw or vertical; with
        `inner_only` the rate (or climb rate, up) its inner loop tracks."""
        ref_col, out_col, sign = _response_columns(axis, self.inner_only)
        return self.reference[REFERENCE[ref_col]], sign * self.true[CHANNELS[out_col]]

    def ise(self, axis: str) -> float:
        """Integral of the squared tracking error of one axis (rad²·s or m²·s)."""
        ref, y = self.response(axis)
        dt = self.time[1] - self.time[0] if len(self.time) > 1 else 0.0
        return float(np.sum((ref - y) ** 2) * dt)

    def axes(self) -> tuple[str, ...]:
        """The axes this plant moves."""
        return {"roll": ("roll",), "pitch": ("pitch",), "yaw": ("yaw",),
                "vertical": ("vertical",), "stand-roll": ("roll",), "stand-pitch": ("pitch",),
                "full": ("roll", "pitch", "yaw", "vertical")}[self.plant]

    def to_csv(self, path: str | Path) -> Path:
        """Write every signal as a CSV column (atomically); the header names carry units."""
        cols = {"time_s": self.time}
        cols.update({f"ref_{k}": v for k, v in self.reference.items()})
        cols.update({f"meas_{k}": v for k, v in self.measured.items()})
        cols.update({f"true_{k}": v for k, v in self.true.items()})
        cols.update({f"duty_{m}": self.duty[:, m] for m in range(self.duty.shape[1])})
        cols.update({f"thrust_{u}_n": self.thrust[:, j] for j, u in enumerate(self.unit_names)})
        cols["voltage_v"] = self.voltage
        cols["saturated"] = self.saturated.astype(int)
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*cols.values()):
                w.writerow([f"{v:.9g}" for v in row])
        return Path(path)

    def plot(self, path: str | Path | None = None, axes: Sequence[str] | None = None):
        """Reference against response per axis, squared error below; save if `path`."""
        from .figures import trajectory_figure

        return trajectory_figure(self, path, axes)


def simulate(vehicle, scenario, gains=None, *, plant: str | None = None,
             axis: str | None = None, seed: int = 0, options: SimOptions = SimOptions(),
             duration_s: float | None = None, state0: np.ndarray | None = None,
             duty: np.ndarray | None = None) -> Trajectory:
    """Simulate one gain set on a plant.

    Parameters
    ----------
    vehicle : Vehicle, path or bundled name
    scenario : Scenario, builtin name or scenario file
    gains : None (the vehicle file's controller), Controller, gains file or (`N_GAINS`,) vector
    plant : {"axis", "stand", "full"}; default the scenario's, else "axis"
    axis : for the axis plant: roll, pitch, yaw or vertical (default the scenario's)
    seed : noise seed; the same seed gives the same run
    options : SimOptions
    state0 : (9,) initial full-plant state [qw, qx, qy, qz, p, q, r, z, vz] (default at rest,
        level, at the reference's initial altitude)
    duty : (n, motors) open-loop duties: the controller and mixer are bypassed

    Examples
    --------
    >>> import rotortune as rt
    >>> tr = rt.simulate("falcon-v5", "roll-step", seed=1)
    >>> tr.stable, tr.plant
    (True, 'roll')
    """
    vehicle, scenario, cv, plant_name, t, reference, opt = _setup(
        vehicle, scenario, plant, axis, options, duration_s)
    g = resolve_gains(vehicle, gains)
    draws, sd = _noise(cv, plant_name, len(t), seed, options)
    s0 = hover_state(reference, options.inner_only) if state0 is None else state0
    return run_trajectory(vehicle, plant_name, t, reference, g, opt, draws, sd, s0, duty,
                          scenario=scenario.name, seed=seed, notes=_notes(cv, options),
                          inner_only=options.inner_only)


def run_trajectory(vehicle: Vehicle, plant: str, time: np.ndarray, reference: np.ndarray,
                   gains: np.ndarray, options: np.ndarray, draws: np.ndarray, sd: np.ndarray,
                   state0: np.ndarray, duty: np.ndarray | None = None, *, scenario: str,
                   seed: int, notes: tuple = (), inner_only: bool = False) -> Trajectory:
    """One kernel run from prepared arrays (kernel plant name, reference (n, 4), gains and
    options vectors, noise draws and levels, initial state, optional open-loop duties
    (n, motors)) into a `Trajectory`; `simulate` and log replay both end here."""
    cv = compiled(vehicle)
    n = len(time)
    duty_in = np.zeros((0, cv.n_motors)) if duty is None else np.ascontiguousarray(duty, float)
    if duty is not None and duty_in.shape != (n, cv.n_motors):
        raise InputError(f"open-loop duties need shape ({n}, {cv.n_motors}), got "
                         f"{duty_in.shape}")
    meas = np.zeros((n, N_CHANNELS))
    true = np.zeros((n, N_CHANNELS))
    rec_duty = np.zeros((n, cv.n_motors))
    thrust = np.zeros((n, cv.n_units))
    volt = np.zeros(n)
    sat = np.zeros(n, dtype=np.int8)
    steps, stable, effort, noise, _ = run(plant_arrays(cv), gains, options, reference, draws, sd,
                                          np.asarray(state0, float), duty_in, meas, true,
                                          rec_duty, thrust, volt, sat)
    cut = slice(0, steps)
    return Trajectory(
        time=time[cut], reference={k: reference[cut, i] for i, k in enumerate(REFERENCE)},
        measured={k: meas[cut, i] for i, k in enumerate(CHANNELS)},
        true={k: true[cut, i] for i, k in enumerate(CHANNELS)}, duty=rec_duty[cut],
        thrust=thrust[cut], voltage=volt[cut], saturated=sat[cut].astype(bool),
        stable=bool(stable), plant=plant, seed=seed, vehicle=vehicle.name,
        scenario=scenario, unit_names=tuple(u.name for u in vehicle.units),
        effort=float(effort), command_noise=float(noise), notes=tuple(notes),
        inner_only=inner_only)


def _notes(cv: CompiledVehicle, opts: SimOptions) -> tuple:
    notes = []
    if opts.voltage == "sag" and not cv.has_current:
        notes.append("battery sag needs unit models with current; discharging linearly from "
                     "full to empty instead")
    return tuple(notes)


@dataclass(frozen=True)
class BatchResult:
    """Many candidates on one scenario: true responses and per-candidate summaries.

    Attributes
    ----------
    time : (n,) ; reference : (n, 4) roll, pitch, yaw [rad], altitude [m up]
    true : (candidates, n, 8) true outputs (`CHANNELS`); rows after `steps` are zero
    steps : (candidates,) steps run; stable : (candidates,) bool
    effort, command_noise : (candidates,) sum of duty² and of squared duty changes
    saturated_steps : (candidates,)
    """

    time: np.ndarray
    reference: np.ndarray
    true: np.ndarray
    steps: np.ndarray
    stable: np.ndarray
    effort: np.ndarray
    command_noise: np.ndarray
    saturated_steps: np.ndarray
    plant: str
    inner_only: bool = False

    def response(self, axis: str) -> tuple[np.ndarray, np.ndarray]:
        """(reference (n,), true responses (candidates, n)) of one axis; with `inner_only`
        the rate (or climb rate) the inner loop tracks."""
        ref_col, out_col, sign = _response_columns(axis, self.inner_only)
        return self.reference[:, ref_col], sign * self.true[:, :, out_col]


def _response_columns(axis: str, inner_only: bool) -> tuple[int, int, float]:
    """(reference column, output channel, sign) of an axis' tracked signal."""
    k = AXES.index(axis)
    if k < 3:
        return k, (3 + k if inner_only else k), 1.0
    return 3, (7 if inner_only else 6), (-1.0 if inner_only else 1.0)


def simulate_batch(vehicle, scenario, gains: np.ndarray, *, plant: str | None = None,
                   axis: str | None = None, seed: int = 0, options: SimOptions = SimOptions(),
                   duration_s: float | None = None) -> BatchResult:
    """Simulate every row of `gains` (candidates, `N_GAINS`) in one compiled, parallel call.

    All candidates see the same noise (common random numbers), so their differences are
    the gains'. Never raises for a diverging candidate: it is marked unstable.
    """
    vehicle, scenario, cv, plant_name, t, reference, opt = _setup(
        vehicle, scenario, plant, axis, options, duration_s)
    g = np.ascontiguousarray(np.atleast_2d(np.asarray(gains, dtype=float)))
    if g.shape[1] != N_GAINS:
        raise InputError(f"gain candidates have {N_GAINS} values each, got {g.shape[1]}")
    n, c = len(t), g.shape[0]
    draws, sd = _noise(cv, plant_name, n, seed, options)
    true = np.zeros((c, n, N_CHANNELS))
    steps = np.zeros(c, dtype=np.int64)
    stable = np.zeros(c, dtype=np.int64)
    effort = np.zeros(c)
    noise = np.zeros(c)
    sat = np.zeros(c, dtype=np.int64)
    run_batch(plant_arrays(cv), g, opt, reference, draws, sd,
              hover_state(reference, options.inner_only), true, steps, stable, effort, noise,
              sat)
    return BatchResult(t, reference, true, steps, stable.astype(bool), effort, noise, sat,
                       plant_name, options.inner_only)
