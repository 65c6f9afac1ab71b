"""Running simulations: `simulate` one gain set, `simulate_batch` many controllers at once.

A run takes a vehicle, a scenario (reference signals and duration), gains, a plant and a
seed; it returns a self-describing `Trajectory` with named signals, `.plot()` and `.to_csv()`.
A run that diverges stops early and is marked unstable; in a batch that never raises.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rotortune.airframe.vehicle import Controller, Vehicle, load_vehicle
from rotortune.control.gains import GainsSource, resolve_controller
from rotortune.control.layout import N_GAINS
from rotortune.core.cache import IdentityCache
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import (
    CompiledVehicle,
    SimOptions,
    compile_vehicle,
    gains_vector,
    options_vector,
)
from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE, PlantArrays, run, run_batch
from rotortune.sim.channels import AXES, CHANNELS, REFERENCE
from rotortune.sim.signals import Scenario, builtin_scenarios, load_scenario
from rotortune.sim.trajectory import BatchResult, Trajectory

_COMPILED = IdentityCache(maxsize=8)


def compiled(vehicle: Vehicle) -> CompiledVehicle:
    """The kernel arrays of `vehicle`, built once per vehicle object."""
    return _COMPILED.get(vehicle, (), lambda: compile_vehicle(vehicle))


def plant_arrays(cv: CompiledVehicle) -> PlantArrays:
    """The vehicle's arrays as the kernels (`rotortune.dynamics.kernel.run`) take them.

    Parameters
    ----------
    cv : CompiledVehicle

    Returns
    -------
    PlantArrays
        A named tuple of `cv`'s arrays (and its inverse tables'), by the same names.
    """
    t = cv.tables
    return PlantArrays(
        mass_kg=cv.mass_kg, inertia=cv.inertia, inertia_inv=cv.inertia_inv,
        unit_params=cv.unit_params, unit_offset=cv.unit_offset, unit_motors=cv.unit_motors,
        unit_coaxial=cv.unit_coaxial, unit_arm=cv.unit_arm, unit_axis=cv.unit_axis,
        unit_spin=cv.unit_spin, pinv=cv.pinv, act_unit=cv.act_unit, act_torque=cv.act_torque,
        voltage_v=t.voltage_v, thrust_max=t.thrust_max, thrust_min=t.thrust_min,
        single_duty=t.single_duty, coax_duty=t.coax_duty, coax_range=t.coax_range,
        coax_base=t.coax_base, hover_thrust_n=cv.hover_thrust_n, n_motors=cv.n_motors,
        px4_mix=cv.px4_mix, px4_alloc=cv.px4_alloc, ap_factors=cv.ap_factors,
        idle_duty=cv.idle_duty, rotor_inertia=cv.rotor_inertia, rotor_speed=cv.rotor_speed,
        rotor_axis=cv.rotor_axis)


def stand_axis(vehicle: Vehicle, axis: str | None = None) -> str:
    """The axis the vehicle's stand turns about; an error without a stand section or when
    `axis` names another."""
    if vehicle.spec.stand is None:
        raise InputError("the stand plant needs a 'stand' section in the vehicle file",
                         file=vehicle.path, field="stand")
    turns = vehicle.spec.stand.axis
    if axis not in (None, turns):
        raise InputError(f"the stand turns about {turns}, not {axis}: leave it out or give "
                         f"{turns}", parameter="axis")
    return turns


def _builtins_moving(channel: str) -> list[str]:
    """The builtin scenarios whose only signal is on `channel` (what to suggest instead)."""
    return [name for name in builtin_scenarios()
            if set(load_scenario(name).signals) == {channel}]


def resolve_plant(vehicle: Vehicle, plant: str, axis: str | None, scenario: Scenario) -> str:
    """The kernel plant name for (plant, axis): roll/pitch/yaw/vertical, stand-*, full."""
    if plant == "full":
        return "full"
    if plant == "stand":
        turns = stand_axis(vehicle, axis)
        moved = [c for c, spec in scenario.signals.items() if c != turns]
        if moved and turns not in scenario.signals:
            instead = _builtins_moving(turns)
            hint = f" (builtin: {', '.join(instead)})" if instead else ""
            raise InputError(f"scenario '{scenario.name}' moves {', '.join(moved)} but the "
                             f"stand turns about {turns}: use a scenario with a {turns} "
                             f"signal{hint}", parameter="scenario")
        return f"stand-{turns}"
    if plant == "axis":
        axis = axis or scenario.axis
        if axis not in AXES:
            raise InputError("the axis plant needs an axis (roll, pitch, yaw or vertical): give "
                             "one or use a scenario that names one", parameter="axis")
        return axis
    raise InputError(f"unknown plant '{plant}' (axis, stand, full)", parameter="plant")


def compiled_gains(vehicle: Vehicle, gains: GainsSource | np.ndarray) -> np.ndarray:
    """The kernel's (`N_GAINS`,) gains vector of `gains`: any form `resolve_controller` takes,
    compiled once; or a vector already compiled (the tuner's candidates), checked."""
    if isinstance(gains, np.ndarray):
        g = np.asarray(gains, dtype=float)
        if g.shape != (N_GAINS,):
            raise InputError(f"a gains vector has {N_GAINS} values, got shape {g.shape}")
        return g
    return gains_vector(resolve_controller(vehicle, gains), vehicle)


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


def _loaded(vehicle, scenario) -> tuple[Vehicle, Scenario]:
    if isinstance(vehicle, (str, Path)):
        vehicle = load_vehicle(vehicle)
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    return vehicle, scenario


def _setup(vehicle, scenario, plant, axis, opts, duration_s):
    vehicle, scenario = _loaded(vehicle, scenario)
    cv = compiled(vehicle)
    plant_name = resolve_plant(vehicle, plant or scenario.plant or "axis", axis, scenario)
    rate = vehicle.spec.loop_rate_hz
    t = (scenario.time(rate) if duration_s is None
         else np.arange(int(round(duration_s * rate))) / rate)
    ref = scenario.reference(t)
    reference = np.column_stack([ref[k] for k in REFERENCE])
    options = options_vector(cv, plant_name, rate, float(t[-1] + 1 / rate) if len(t) else 0.0,
                             opts, vehicle.spec.sensors.gyro_cutoff_hz,
                             scenario.disturbance.as_tuple() if scenario.disturbance else None)
    return vehicle, scenario, cv, plant_name, t, reference, options


def run_setup(vehicle, scenario, *, plant: str | None = None, axis: str | None = None,
              options: SimOptions = SimOptions(), duration_s: float | None = None) -> tuple:
    """What `simulate` prepares for a run, for callers that run the kernel themselves (a
    Monte Carlo check): (vehicle, scenario, compiled vehicle, kernel plant name, time (n,),
    reference (n, 4), options vector)."""
    return _setup(vehicle, scenario, plant, axis, options, duration_s)


def hover_state(reference: np.ndarray, inner_only: bool = False) -> np.ndarray:
    """Full-plant state at rest, level, at the reference's initial altitude (at 0 when the
    reference drives the inner loops: its altitude channel is then a climb rate)."""
    s = np.zeros(9)
    s[0] = 1.0
    s[7] = -reference[0, 3] if len(reference) and not inner_only else 0.0
    return s


def simulate(vehicle, scenario, gains=None, *, plant: str | None = None,
             axis: str | None = None, seed: int = 0, options: SimOptions = SimOptions(),
             duration_s: float | None = None, state0: np.ndarray | None = None,
             duty: np.ndarray | None = None) -> Trajectory:
    """Simulate one gain set on a plant.

    Parameters
    ----------
    vehicle : Vehicle, path or bundled name
    scenario : Scenario, builtin name or scenario file
    gains : None (the vehicle file's controller), a Controller, a gains file, a PX4/ArduPilot
        parameter file or log (`rotortune.control.gains.resolve_controller`); or a gains
        vector already compiled (`rotortune.dynamics.compile.gains_vector`)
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
    g = compiled_gains(vehicle, gains)
    draws, sd = _noise(cv, plant_name, len(t), seed, options)
    s0 = hover_state(reference, options.inner_only) if state0 is None else state0
    return run_trajectory(vehicle, plant_name, t, reference, g, opt, draws, sd, s0, duty,
                          scenario=scenario.name, seed=seed, notes=_notes(cv, options),
                          inner_only=options.inner_only)


def run_trajectory(vehicle: Vehicle, plant: str, time: np.ndarray, reference: np.ndarray,
                   gains: np.ndarray, options: np.ndarray, draws: np.ndarray, sd: np.ndarray,
                   state0: np.ndarray, duty: np.ndarray | None = None, *, scenario: str,
                   seed: int, notes: tuple = (), inner_only: bool = False,
                   arrays: PlantArrays | None = None) -> Trajectory:
    """One kernel run from prepared arrays (kernel plant name, reference (n, 4), gains and
    options vectors, noise draws and levels, initial state, optional open-loop duties
    (n, motors)) into a `Trajectory`; `simulate` and log replay both end here. `arrays`:
    the kernel's arrays when the true plant is not the vehicle's (a check's sample,
    `rotortune.campaign.plants`; default `plant_arrays` of the vehicle)."""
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
    pa = plant_arrays(cv) if arrays is None else arrays
    steps, stable, effort, noise, *_ = run(pa, gains, options, reference, draws, sd,
                                          np.asarray(state0, float), duty_in, meas, true,
                                          rec_duty, thrust, volt, sat)
    cut = slice(0, steps)
    notes = tuple(notes) + tuple(extrapolation_notes(vehicle, rec_duty[cut], volt[cut]))
    return Trajectory(
        time=time[cut], reference={k: reference[cut, i] for i, k in enumerate(REFERENCE)},
        measured={k: meas[cut, i] for i, k in enumerate(CHANNELS)},
        true={k: true[cut, i] for i, k in enumerate(CHANNELS)}, duty=rec_duty[cut],
        thrust=thrust[cut], voltage=volt[cut], saturated=sat[cut].astype(bool),
        stable=bool(stable), plant=plant, seed=seed, vehicle=vehicle.name,
        scenario=scenario, unit_names=tuple(u.name for u in vehicle.units),
        effort=float(effort), command_noise=float(noise), notes=tuple(notes),
        inner_only=inner_only, planned_steps=n)


def extrapolation_notes(vehicle: Vehicle, duty: np.ndarray, voltage_v: np.ndarray) -> list[str]:
    """One note per unit whose model was evaluated beyond its bench data during a run:
    how many samples, and whether the voltage or the duties (for a coaxial unit: pairs
    beyond the measured support, a yaw by duty split the bench never made) took it there.

    Parameters
    ----------
    vehicle : Vehicle
    duty : (n, motors) the commanded duty of every motor, sample by sample
    voltage_v : (n,) the battery voltage
    """
    notes = []
    n = len(voltage_v)
    for u in vehicle.units:
        box = u.model.validity
        x = np.column_stack([duty[:, list(u.spec.motors)], voltage_v])
        out = box.outside(x)
        if n == 0 or not out.any():
            continue
        lo, hi = box.lower[-1], box.upper[-1]
        tol = 1e-9 * max(1.0, abs(hi))  # as `ValidityBox.outside`
        v_out = (voltage_v < lo - tol) | (voltage_v > hi + tol)
        reasons = []
        if v_out.any():
            reasons.append(f"battery voltage beyond the bench's {lo:.2f}-{hi:.2f} V in "
                           f"{int(v_out.sum())} (the voltage rule scales it)")
        d_out = box.outside(np.column_stack([x[:, :-1], np.clip(voltage_v, lo, hi)]))
        if d_out.any():
            what = ("duties beyond the measured ones" if box.support is None else
                    "duty pairs beyond the measured ones" + (
                        "" if box.measures_split else
                        " (the bench never split its duties: its yaw by duty split is "
                        "extrapolated)"))
            reasons.append(f"{what} in {int(d_out.sum())}")
        if not reasons:
            continue
        notes.append(f"unit {u.name}: model extrapolated in {int(out.sum())} of {n} samples "
                     f"({100.0 * out.mean():.1f} %): " + "; ".join(reasons))
    return notes


def _notes(cv: CompiledVehicle, opts: SimOptions) -> tuple:
    notes = []
    if opts.voltage == "sag" and not cv.has_current:
        notes.append("battery sag needs unit models with current; discharging linearly from "
                     "full to empty instead")
    return tuple(notes)


def simulate_batch(vehicle, scenario, controllers: Sequence[Controller | str | Path], *,
                   plant: str | None = None, axis: str | None = None, seed: int = 0,
                   options: SimOptions = SimOptions(),
                   duration_s: float | None = None) -> BatchResult:
    """Simulate every controller of `controllers` in one compiled, parallel call.

    Each entry is what `simulate` takes as gains (a `Controller`, a gains file, a parameter
    file or log). All candidates see the same noise (common random numbers), so their
    differences are the gains'. Never raises for a diverging candidate: it is marked
    unstable.

    Examples
    --------
    >>> import rotortune as rt
    >>> kruk = rt.load_vehicle("kruk")
    >>> c = kruk.spec.controller
    >>> rate = c.roll.rate.model_copy(update={"p": 0.5 * c.roll.rate.p})
    >>> soft = c.model_copy(update={"roll": c.roll.model_copy(update={"rate": rate})})
    >>> batch = rt.simulate_batch(kruk, "roll-step", [c, soft])
    >>> batch.stable.tolist()
    [True, True]
    """
    vehicle, scenario = _loaded(vehicle, scenario)
    g = np.array([gains_vector(resolve_controller(vehicle, c), vehicle) for c in controllers])
    return run_candidates(vehicle, scenario, g.reshape(-1, N_GAINS), plant=plant, axis=axis,
                          seed=seed, options=options, duration_s=duration_s)


def run_candidates(vehicle: Vehicle, scenario: Scenario, gains: np.ndarray, *,
                   plant: str | None = None, axis: str | None = None, seed: int = 0,
                   options: SimOptions = SimOptions(),
                   duration_s: float | None = None) -> BatchResult:
    """`simulate_batch` of compiled gain vectors (candidates, `N_GAINS`), as the tuner and
    the benchmarks make them."""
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
