"""The sequential tuning procedure: per axis (rate loop, then angle loop), stand, merged.

1. Axis plants: for roll, pitch and yaw the rate loop is tuned first on rate doublets (the
   reference drives the inner loop), then the angle loop on an angle step; for vertical the
   climb-rate loop, then altitude.
2. Stand: the tuned gains on the stand plant about its axis, with the stand's noise: the
   predicted stand tracking, to compare with a real stand recording.
3. Merged: all loops together in the full plant on the full manoeuvre, noise inflated
   (default x1.2), refining per-loop scale factors of the per-axis gains.
Every candidate is scored over the robust set by its worst case, plus a penalty when its
loop, linearised from what the kernel runs (`tuning.margins`), misses GM >= 6 dB, PM >= 45
deg or its delay margin at the worst corner of the robust set and the battery; the margins
of the result are reported with that corner.
No stage hands back gains whose nominal ISE on a scored axis is worse than that of the gains
the tuning started from (the tracking constraint, `_ise_limit`), unless the start is unstable
on the robust set or misses the margins.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rotortune.airframe.effectiveness import operating_point, require_flyable
from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.control import structures
from rotortune.control.layout import (
    F0,
    F_STRUCTURE,
    G_CUTOFF,
    G_D,
    G_I,
    G_ILIM,
    G_MID,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    NO_LIMIT,
    STRUCTURE_NAMES,
    Structure,
)
from rotortune.core.units import G0
from rotortune.dynamics.compile import SimOptions, gains_vector, options_vector
from rotortune.dynamics.kernel import N_CHANNELS, run, run_variations
from rotortune.sim import costs
from rotortune.sim.channels import REFERENCE, response_columns
from rotortune.sim.run import (
    compiled,
    hover_state,
    noise_draws,
    noise_sd,
    plant_arrays,
    simulate,
    stand_axis,
)
from rotortune.sim.signals import Disturbance, Scenario, load_scenario
from rotortune.sim.verdict import failed
from rotortune.tuning.margins import REQUIRED_GM_DB, REQUIRED_PM_DEG, vehicle_margins
from rotortune.tuning.optimise import search
from rotortune.tuning.robust import Perturbation, perturb, ranges, vehicle_robust_set

MARGIN_PENALTY = 2.0
# A candidate that misses a margin at all pays this share of MARGIN_PENALTY on top of its
# shortfall: without it the search settles just outside a requirement (a delay margin 0.1 %
# short costs nothing it would notice).
MARGIN_MISS = 0.25
# The search asks this share more of each margin requirement than the verdict does: a loop
# parked on its requirement in the single-axis model misses it by a hair in the full plant,
# whose coupling the model leaves out (0.3-0.4 % of the delay margin on Kruk)
MARGIN_SLACK = 0.05
# Above any cost a candidate that tracks as well as the start can have (composite costs are
# of order 1, the margin penalty at most 4): the tracking constraint ranks every candidate
# that tracks worse than the start below every one that does not.
TRACKING_PENALTY = 100.0
# Every rate (climb-rate) run and the merged run end on a step disturbance the controller is
# not told of (a CoM offset, a gust, a payload: `sim.signals.Disturbance`), this share of the
# axis's weaker torque authority at hover (vertical: of the weight), so the integrators'
# rejection of it is scored with the tracking terms; the integrators have no floor.
DISTURBANCE_SHARE = 0.10
# the merged run's disturbance, on all four axes at once: this share of each axis's (at the
# full share the heavy, sluggish, empty-battery corner of Kruk cannot carry all four)
MERGED_DISTURBANCE = 0.5
# how long each run goes on after its disturbance, s
_REJECT_S = 3.0
# a motor at its idle for longer than this at a stretch fails the idle check (s); shorter:
# the mixer cut the demand for a few control periods, named but not failed
IDLE_HOLD_S = 0.1


@dataclass(frozen=True)
class Stage:
    """One tuning stage: which gains move, within which bounds, on which run."""

    name: str
    loop: str | None              # the loop whose margins are checked (None: merged)
    plant: str                    # kernel plant
    scenario: Scenario
    inner_only: bool
    axes: tuple[str, ...]         # axes whose tracking is scored
    params: tuple[str, ...]       # names, for reports
    bounds: tuple[tuple[float, float], ...]
    # (x (c, p), base (N_GAINS,)) -> (c, N_GAINS)
    to_gains: Callable[[np.ndarray, np.ndarray], np.ndarray]
    start: np.ndarray             # parameters of the gains the stage starts from
    noise_scale: float = 1.0
    margin: str = "inner"         # which loop's margins: inner or outer


def _scenario(name, duration, signals, plant="axis", axis=None, disturbance=None
              ) -> Scenario:
    doc = {"name": name, "duration_s": duration, "plant": plant, "axis": axis,
           "signals": signals}
    if disturbance is not None:
        doc["disturbance"] = disturbance
    return Scenario.from_dict(doc)


def disturbance_size(vehicle: Vehicle, loop: str, authority: dict | None = None) -> float:
    """The tuning runs' step disturbance on `loop`: `DISTURBANCE_SHARE` of its weaker torque
    authority at hover at the mid battery (N·m; `authority`: that operating point's
    ``authority_nm``, when known), or of the weight (N, vertical)."""
    if loop == "vertical":
        return DISTURBANCE_SHARE * vehicle.mass_kg * G0
    neg, pos = (authority or _mid_authority(vehicle))[loop]
    return DISTURBANCE_SHARE * min(abs(neg or 0.0), abs(pos or 0.0))


def _mid_authority(vehicle: Vehicle) -> dict:
    bat = vehicle.spec.battery
    return operating_point(vehicle, 0.5 * (bat.voltage_full_v
                                           + bat.voltage_empty_v)).authority_nm


def _with_disturbance(vehicle: Vehicle, loops: Sequence[str], t0_s: float,
                      scale: float = 1.0) -> dict:
    keys = {"roll": "roll_nm", "pitch": "pitch_nm", "yaw": "yaw_nm", "vertical": "down_n"}
    authority = None if list(loops) == ["vertical"] else _mid_authority(vehicle)
    return {"t0_s": t0_s, **{keys[lp]: scale * disturbance_size(vehicle, lp, authority)
                             for lp in loops}}


def _set(indices):
    def to_gains(x, base):
        g = np.repeat(base[None, :], len(x), axis=0)
        g[:, list(indices)] = x
        return g
    return to_gains


def structure_of(g: np.ndarray) -> Structure:
    """The controller structure a gains vector is in."""
    return STRUCTURE_NAMES[int(g[F0 + F_STRUCTURE])]


def plant_scale(vehicle: Vehicle, g: np.ndarray) -> np.ndarray:
    """Inertia (roll, pitch, yaw) and mass (vertical) as the loops' outputs see them: divided
    by what one unit of output does (`control.structures.output_scale`), so that the bounds
    are those of the cascade's N·m and N whatever the structure's output units (the margins
    take the output path's gain at hover at every corner themselves, `tuning.margins`)."""
    bat = vehicle.spec.battery
    k = structures.output_scale(compiled(vehicle), g,
                                0.5 * (bat.voltage_full_v + bat.voltage_empty_v))
    return np.append(np.diag(vehicle.inertia), vehicle.mass_kg) / k


_KEY_INDEX = {"outer": G_OUTER, "mid": G_MID, "p": G_P, "i": G_I, "d": G_D}


def _bounds(g: np.ndarray, loop: str, keys: Sequence[str],
            physical: Sequence[tuple[float, float]],
            template: dict | None = None) -> tuple[tuple[float, float], ...]:
    """`physical` bounds (in the kernel's units) widened to hold the starting gains and,
    for a firmware structure, kept within the firmware's documented ranges."""
    structure = structure_of(g)
    b = LOOPS.index(loop) * N_GAIN
    out: list[tuple[float, float]] = []
    for key, (lo, hi) in zip(keys, physical):
        start = g[b + _KEY_INDEX[key]]
        lo, hi = min(lo, start), max(hi, start)
        rng = None if structure == "cascade" else structures.param_range(structure, loop, key,
                                                                          template)
        if rng is not None:
            lo, hi = (max(lo, rng[0]), min(hi, rng[1])) if max(lo, rng[0]) < min(hi, rng[1]) \
                else rng
        out.append((lo, hi))
    return tuple(out)


def axis_stages(vehicle: Vehicle, loop: str, base: np.ndarray,
                template: dict | None = None) -> list[Stage]:
    """The inner then outer stage of one loop, bounds scaled by its inertia (or mass) as the
    loop's output sees it, within the firmware's ranges for a firmware structure."""
    k = LOOPS.index(loop)
    b = k * N_GAIN
    scale = plant_scale(vehicle, base)
    ardupilot = structure_of(base) == "ardupilot"
    keys: tuple[str, ...]
    idx: tuple[int, ...]
    physical: tuple[tuple[float, float], ...]
    if loop == "vertical":
        m = scale[3]
        keys, idx = ("p", "i"), (b + G_P, b + G_I)
        physical = ((0.5 * m, 10.0 * m), (0.0, 5.0 * m))
        if ardupilot:  # velocity P, then the acceleration PID (throttle per m/s²)
            keys, idx = ("mid", "p", "i"), (b + G_MID, b + G_P, b + G_I)
            physical = ((1.0, 8.0), (0.2 * m, 5.0 * m), (0.0, 5.0 * m))
        inner = Stage(
            "vertical.velocity", loop, "vertical",
            _scenario("climb-rate doublet, then a downdraft", 3.0 + _REJECT_S, {"altitude": {
                "type": "doublet", "t0_s": 0.3, "width_s": 1.0, "amplitude_m": 1.0}},
                axis="vertical", disturbance=_with_disturbance(vehicle, ("vertical",), 3.0)),
            True, ("vertical",), tuple("velocity_p" if x == "mid" else x for x in keys),
            _bounds(base, loop, keys, physical, template), _set(idx), base[list(idx)])
        outer = Stage(
            "vertical.altitude", loop, "vertical",
            _scenario("altitude step", 4.0, {"altitude": {
                "type": "step", "t0_s": 0.3, "amplitude_m": 1.0}}, axis="vertical"),
            False, ("vertical",), ("p",), _bounds(base, loop, ("outer",), ((0.3, 3.0),)),
            _set((b + G_OUTER,)), base[[b + G_OUTER]], margin="outer")
        return [inner, outer]
    inertia = scale[k]
    yaw = loop == "yaw"
    # yaw authority is small (reaction torques only): tune it in its linear range
    rate_amp, width, dur = (15.0, 0.6, 2.0) if yaw else (57.3, 0.4, 1.5)
    names = ("p", "i") if yaw else ("p", "i", "d")
    idx = (b + G_P, b + G_I) if yaw else (b + G_P, b + G_I, b + G_D)
    bounds: tuple[tuple[float, float], ...] = (
        (1.0 * inertia, 40.0 * inertia), (0.0, 40.0 * inertia))
    if not yaw:
        bounds += ((0.0, 0.6 * inertia),)
    bounds = _bounds(base, loop, names, bounds, template)
    inner = Stage(f"{loop}.rate", loop, loop,
                  _scenario(f"{loop}-rate doublet, then a step torque", dur + _REJECT_S, {loop: {
                      "type": "doublet", "t0_s": 0.2, "width_s": width,
                      "amplitude_deg": rate_amp}},
                      axis=loop, disturbance=_with_disturbance(vehicle, (loop,), dur)),
                  True, (loop,), names, bounds, _set(idx), base[list(idx)])
    step, dur = (10.0, 3.0) if yaw else (10.0, 2.0)
    outer = Stage(f"{loop}.angle", loop, loop,
                  _scenario(f"{loop} step", dur, {loop: {
                      "type": "step", "t0_s": 0.2, "amplitude_deg": step}}, axis=loop),
                  False, (loop,), ("p",), _bounds(base, loop, ("outer",), ((1.0, 15.0),)),
                  _set((b + G_OUTER,)), base[[b + G_OUTER]], margin="outer")
    return [inner, outer]


def merged_stage(base: np.ndarray, noise_scale: float = 1.2,
                 vehicle: Vehicle | None = None) -> Stage:
    """Per-loop scale factors (inner PID, outer P) of the per-axis gains, full plant, on the
    full manoeuvre and then (with `vehicle`) a step disturbance on every axis at once; a
    firmware structure's scaled gains stay within the firmware's documented ranges."""
    structure = structure_of(base)
    ranges = {}
    for k, loop in enumerate(LOOPS):
        for key in ("outer", "p", "i", "d"):
            rng = None if structure == "cascade" else structures.param_range(structure, loop, key)
            if rng is not None:
                ranges[k * N_GAIN + _KEY_INDEX[key]] = rng

    def to_gains(x, base_g):
        g = np.repeat(base_g[None, :], len(x), axis=0)
        for k in range(4):
            b = k * N_GAIN
            for gi in (G_P, G_I, G_D):
                g[:, b + gi] = base_g[b + gi] * x[:, 2 * k]
            g[:, b + G_OUTER] = base_g[b + G_OUTER] * x[:, 2 * k + 1]
        for i, (lo, hi) in ranges.items():
            g[:, i] = np.clip(g[:, i], lo, hi)
        return g
    params = tuple(f"{lp}.{part}_scale" for lp in LOOPS for part in ("inner", "outer"))
    scenario = load_scenario("full-manoeuvre")
    if vehicle is not None:
        scenario = replace(scenario, name="full manoeuvre, then a disturbance",
                           duration_s=scenario.duration_s + 2 * _REJECT_S,
                           disturbance=Disturbance(**_with_disturbance(
                               vehicle, LOOPS, scenario.duration_s, MERGED_DISTURBANCE)))
    return Stage("merged", None, "full", scenario, False,
                 ("roll", "pitch", "yaw", "vertical"), params, ((0.6, 1.5),) * 8, to_gains,
                 np.ones(8), noise_scale=noise_scale)


class StageEvaluator:
    """Scores gain candidates of one stage over the robust set: a pure function of arrays,
    (candidates, parameters) -> worst-case cost, so a population can be farmed out."""

    def __init__(self, vehicle: Vehicle, stage: Stage, base: np.ndarray,
                 perturbations: list[Perturbation], *, seed: int = 0,
                 weights: costs.CostWeights = costs.CostWeights(),
                 options: SimOptions | None = None,
                 quantile: float = 1.0, margins: bool = True, ise_limit: dict | None = None):
        self.vehicle, self.stage, self.base, self.weights = vehicle, stage, base, weights
        self.margins = margins
        # nominal ISE per scored axis a candidate must not exceed (see `tracking_penalty`)
        self.ise_limit = dict(ise_limit or {})
        self.quantile = quantile
        cv = compiled(vehicle)
        self.cv = cv
        rate = vehicle.spec.loop_rate_hz
        self.dt = 1.0 / rate
        t = stage.scenario.time(rate)
        ref = stage.scenario.reference(t)
        self.reference = np.column_stack([ref[k] for k in REFERENCE])
        opts = options or SimOptions()
        extra: dict[str, Any] = {}
        if stage.inner_only and stage.scenario.disturbance is not None:
            # a rate run has no angle loop: a steady rate error the integrator (or its limit)
            # leaves under the disturbance turns the angle without bound, which in flight the
            # angle loop would hold; only the rate limit judges divergence here
            extra["angle_limit_rad"] = 1e6
        opts = SimOptions(**{**opts.__dict__, "inner_only": stage.inner_only,
                             "noise_scale": opts.noise_scale * stage.noise_scale, **extra})
        self.options = opts
        dist = stage.scenario.disturbance
        base_opt = options_vector(cv, stage.plant, rate, len(t) * self.dt, opts,
                                  vehicle.spec.sensors.gyro_cutoff_hz,
                                  dist.as_tuple() if dist else None)
        sd = noise_sd(cv, stage.plant, opts)
        self.arrays = plant_arrays(cv)
        self.options_v = np.array([perturb(cv, base_opt, p) for p in perturbations])
        self.noise = np.array([noise_draws(seed + 1000 * p.seed, len(t)) for p in perturbations])
        self.sd = sd
        self.state0 = hover_state(self.reference, stage.inner_only)
        self.perturbations = perturbations

    def simulate(self, gains: np.ndarray):
        """Run every candidate on every variation in one parallel call: (true (c, v, n, 8),
        [steps, stable, effort, command noise, saturated steps], each (c, v))."""
        c, n, v = len(gains), len(self.reference), len(self.options_v)
        true = np.zeros((c, v, n, N_CHANNELS))
        out = [np.zeros((c, v), dtype=np.int64), np.zeros((c, v), dtype=np.int64),
               np.zeros((c, v)), np.zeros((c, v)), np.zeros((c, v), dtype=np.int64)]
        run_variations(self.arrays, np.ascontiguousarray(gains), self.options_v, self.reference,
                       self.noise, self.sd, self.state0, true, *out)
        return true, out

    def duties(self, gains: np.ndarray) -> list[np.ndarray]:
        """The duty every motor was given on every variation, for one gains vector: a list
        of (steps, motors) arrays, each cut where its run ended (a divergence)."""
        n, cv = len(self.reference), self.cv
        out = []
        for j in range(len(self.options_v)):
            duty = np.zeros((n, cv.n_motors))
            steps = run(self.arrays, np.ascontiguousarray(gains, dtype=float),
                        self.options_v[j], self.reference, self.noise[j], self.sd,
                        self.state0, np.zeros((0, cv.n_motors)), np.zeros((n, N_CHANNELS)),
                        np.zeros((n, N_CHANNELS)), duty, np.zeros((n, cv.n_units)),
                        np.zeros(n), np.zeros(n, dtype=np.int8))[0]
            out.append(duty[:steps])
        return out

    def cost_matrix(self, gains: np.ndarray) -> np.ndarray:
        """Composite cost of every candidate on every variation, (c, v)."""
        return self._costs(*self.simulate(gains))[0]

    def score(self, gains: np.ndarray) -> list[dict]:
        """Per candidate, from one simulation: the cost on every variation, the ISE per
        scored axis on the nominal variation and the worst over the set (inf when
        unstable), and the nominal mean squared change of the motor commands."""
        true, out = self.simulate(gains)
        noise = out[3]
        mats, ise = self._costs(true, out)
        return [{"cost": mats[c], "ise": {a: float(v[c, 0]) for a, v in ise.items()},
                 "worst_ise": {a: float(v[c].max()) for a, v in ise.items()},
                 "command_noise": float(noise[c, 0] / (len(self.reference) * self.cv.n_motors))}
                for c in range(len(gains))]

    def _costs(self, true, out) -> tuple[np.ndarray, dict]:
        """(composite cost (c, v), ISE per scored axis (c, v), inf where unstable). The
        tracking terms are summed over the scored axes; the run's motor-command noise,
        saturation and effort are counted once per run, however many axes it scores (one
        loop's noise weighs the same in its axis stage and in the merged run)."""
        steps, stable, eff, noise, sat = out
        c, v = steps.shape
        total = np.zeros((c, v))
        ise = {}
        zero = np.zeros(c)
        for axis in self.stage.axes:
            rc, oc, sign = response_columns(axis, self.stage.inner_only)
            r = self.reference[:, rc]
            ise[axis] = np.zeros((c, v))
            for j in range(v):
                y = sign * true[:, j, :, oc]
                ise[axis][:, j] = costs.ise(r, y, self.dt, steps[:, j])
                total[:, j] += costs.composite(
                    r, y, self.dt, steps=steps[:, j], n_motors=self.cv.n_motors, effort=zero,
                    command_noise=zero, saturated_steps=zero,
                    weights=costs.CostWeights(overshoot=self.weights.overshoot, command_noise=0.0,
                                              saturation=0.0, effort=0.0))
        total += costs.run_terms(len(self.reference), self.cv.n_motors, effort=eff,
                                 command_noise=noise, saturated_steps=sat, weights=self.weights)
        # diverged, oscillating at the end, not tracking or saturated most of the run: a
        # failure, scored like a divergence (`rotortune.sim.verdict`)
        # (an inner stage ending on a disturbance: no tracking check, a slow integrator is a
        # worse score there, not a failure)
        bad = ~stable.astype(bool) | failed(
            true, self.reference, self.dt, self.stage.axes, steps=steps, saturated_steps=sat,
            inner_only=self.stage.inner_only,
            tracking=not (self.stage.inner_only and self.stage.scenario.disturbance))
        total[bad] = np.inf
        for a in ise:
            ise[a][bad] = np.inf
        return total, ise

    def tracking_penalty(self, ise: dict) -> np.ndarray:
        """The tracking constraint: a candidate whose nominal ISE on a scored axis exceeds
        `ise_limit` (the starting gains', see `tune`) costs more than any candidate that
        keeps within it, the more the further it goes beyond."""
        out = np.zeros(len(next(iter(ise.values()))))
        for axis, limit in self.ise_limit.items():
            if limit is None or not np.isfinite(limit) or axis not in ise:
                continue
            excess = np.maximum(ise[axis][:, 0] / max(limit, 1e-300) - 1.0, 0.0)
            out += np.where(excess > 0, TRACKING_PENALTY * (1.0 + excess), 0.0)
        return out

    def margin_penalty(self, gains: np.ndarray) -> np.ndarray:
        """`MARGIN_PENALTY` times how far each candidate's stage loop falls short of GM >= 6
        dB, PM >= 45 deg and its delay margin, each raised by `MARGIN_SLACK` and relative to
        its requirement, at the
        worst corner of the robust set and the battery (`tuning.margins.vehicle_margins`,
        for the run as this stage's options say), plus `MARGIN_MISS` for missing at all;
        infinite where the loop is unstable."""
        loop = self.stage.loop
        if loop is None or not self.margins:
            return np.zeros(len(gains))
        out = np.zeros(len(gains))
        for i, g in enumerate(gains):
            m = vehicle_margins(self.vehicle, g, (loop,), options=self.options,
                                robust=self.perturbations, which=self.stage.margin).get(loop)
            miss = 0.0 if m is None else m.shortfall(MARGIN_SLACK)
            out[i] = MARGIN_PENALTY * (miss + (MARGIN_MISS if miss > 0 else 0.0))
        return out

    def aggregate(self, matrix: np.ndarray) -> np.ndarray:
        """Worst case (or a high quantile) per candidate; unstable on any variation: inf."""
        if self.quantile >= 1.0:
            return matrix.max(axis=1)
        q = np.quantile(np.where(np.isfinite(matrix), matrix, 0.0), self.quantile, axis=1)
        return np.where(np.isfinite(matrix).all(axis=1), q, np.inf)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        gains = self.stage.to_gains(np.atleast_2d(x), self.base)
        matrix, ise = self._costs(*self.simulate(gains))
        return (self.aggregate(matrix) + self.margin_penalty(gains)
                + self.tracking_penalty(ise))


@dataclass
class StageResult:
    """What one stage found, against the gains it started from."""

    name: str
    params: dict
    cost_start: float
    cost: float
    ise_start: dict
    ise: dict
    stable_everywhere: bool
    unstable_variations: list
    history: list
    evaluations: int
    seconds: float
    scenario: str
    #: loops whose margins the stage recovered from a start that missed them (merged only):
    #: their gains were lowered, so the stage may track worse than its start
    margins_recovered: list = field(default_factory=list)


@dataclass
class TuneResult:
    """The gains a tuning produced, every stage's result, margins and notes."""

    gains: np.ndarray
    start: np.ndarray
    controller: Controller
    stages: list = field(default_factory=list)
    margins: dict = field(default_factory=dict)
    stand: dict | None = None
    notes: list = field(default_factory=list)
    seconds: float = 0.0
    robust: list = field(default_factory=list)
    comparison: list = field(default_factory=list)  # start vs tuned gains on every stage
    idle: dict | None = None  # `idle_check` of the tuned gains
    # each varied quantity's (low, high) over the robust set (`rotortune.tuning.robust.ranges`)
    robust_ranges: dict = field(default_factory=dict)


def controller_from_vector(g: np.ndarray, template: Controller | None) -> Controller:
    """A Controller with the gains of a vector (filters and limits as in the vector); for a
    firmware structure, `template`'s parameters with the tuned gains."""
    structure = structure_of(g)
    if structure != "cascade":
        params = template.params if template is not None and template.structure == structure \
            else None
        return Controller(structure=structure,
                          params=structures.firmware_params(structure, g, params))
    doc: dict[str, Any] = {"structure": "cascade"}
    for k, loop in enumerate(LOOPS):
        b = k * N_GAIN
        inner = {"p": float(g[b + G_P]), "i": float(g[b + G_I]), "d": float(g[b + G_D])}
        if g[b + G_CUTOFF] > 0:
            inner["d_cutoff_hz"] = float(g[b + G_CUTOFF])
        if g[b + G_ILIM] < NO_LIMIT:
            inner["i_limit"] = float(g[b + G_ILIM])
        if g[b + 7] < NO_LIMIT:
            inner["output_limit"] = float(g[b + 7])
        if g[b + 4] > 0:
            inner["ff"] = float(g[b + 4])
        if loop == "vertical":
            doc[loop] = {"altitude": {"p": float(g[b + G_OUTER])}, "velocity": inner}
        else:
            doc[loop] = {"angle": {"p": float(g[b + G_OUTER])}, "rate": inner}
    return Controller.model_validate(doc)


def starting_gains(vehicle: Vehicle, structure: str | None = None) -> np.ndarray:
    """The vehicle file's gains, or conservative ones scaled by inertia and mass; in another
    structure than the vehicle file's, the firmware's defaults (with the parameters derived
    for the vehicle)."""
    ctl = vehicle.spec.controller
    structure = structure or (ctl.structure if ctl is not None else "cascade")
    if structure != "cascade":
        params = ctl.params if ctl is not None and ctl.structure == structure else {}
        # `structure` is the caller's string: validated here as the constructor would
        return gains_vector(Controller.model_validate({"structure": structure, "params": params}),
                            vehicle)
    if ctl is not None and ctl.structure == "cascade":
        g = gains_vector(ctl)
        missing = [lp for lp in LOOPS if getattr(ctl, lp) is None]
    else:
        g, missing = gains_vector(Controller()), list(LOOPS)
    for loop in missing:
        k = LOOPS.index(loop)
        b = k * N_GAIN
        if loop == "vertical":
            m = vehicle.mass_kg
            g[b + G_OUTER], g[b + G_P], g[b + G_I], g[b + G_ILIM] = 1.0, 3 * m, 1 * m, 4 * m
        else:
            inertia = vehicle.inertia[k, k]
            g[b + G_OUTER], g[b + G_P], g[b + G_I] = (
                (3.0 if loop == "yaw" else 5.0), 10 * inertia, 5 * inertia)
            g[b + G_D] = 0.0 if loop == "yaw" else 0.2 * inertia
            g[b + G_CUTOFF] = 0.0 if loop == "yaw" else 30.0
            g[b + G_ILIM] = 5 * inertia
    return g


def tune(vehicle: Vehicle, *, stages: str = "all", loops=LOOPS, budget: int = 8,
         seed: int = 0, robust: str = "cautious", noise_inflation: float = 1.2,
         start: np.ndarray | Controller | None = None,
         weights: costs.CostWeights = costs.CostWeights(),
         quantile: float = 1.0, structure: str | None = None,
         progress: Callable[[str, int, float], None] | None = None) -> TuneResult:
    """Tune a vehicle's gains by the sequential procedure.

    Parameters
    ----------
    stages : {"axis", "stand", "full", "all"}
    loops : loops of the axis stage (default all four)
    budget : generations of the global search per stage (0: only score the start gains)
    robust : ``cautious`` (worst case over the robust set) or ``nominal``
    noise_inflation : noise factor of the merged stage
    start : starting gains: a vector or a Controller (default the vehicle file's)
    quantile : how a candidate's costs over the robust set are summarised: 1.0 the worst
        case, e.g. 0.9 the 90 % quantile
    structure : {"cascade", "px4", "ardupilot"}, the controller structure to tune in (default
        the vehicle file's); a firmware structure starts from the firmware's defaults unless
        the vehicle file's controller is in it, and its result is the firmware's parameters
    progress : called with (stage, generation, best cost)

    Examples
    --------
    The roll loop's two stages, and the bounds of the first (rate P, I, D):

    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> kruk = load_vehicle("kruk")
    >>> g = starting_gains(kruk)  # the vehicle file's cascade gains
    >>> [(s.name, s.params, s.scenario.name) for s in axis_stages(kruk, "roll", g)]
    [('roll.rate', ('p', 'i', 'd'), 'roll-rate doublet, then a step torque'),
     ('roll.angle', ('p',), 'roll step')]
    >>> [[round(float(x), 4) for x in b] for b in axis_stages(kruk, "roll", g)[0].bounds]
    [[0.31, 12.4], [0.0, 12.4], [0.0, 0.186]]

    With no search budget the start gains are only scored (a search takes minutes):

    >>> r = tune(kruk, stages="axis", loops=("roll",), budget=0, robust="nominal")
    >>> [(s.name, round(s.cost, 4), round(s.ise["roll"], 6)) for s in r.stages]
    [('roll.rate', 0.8987, 0.712018), ('roll.angle', 0.1029, 0.005173)]
    >>> r.controller.roll == kruk.spec.controller.roll, r.robust
    (True, ['nominal'])

    Its notes say what the checks found: the vehicle file's yaw rate loop, with the rotors'
    reaction, crosses over too fast for its delay margin; its motors touch their idle on the
    full manoeuvre, for less than `IDLE_HOLD_S` at a stretch (`idle_check`):

    >>> print(r.notes[0][:61])
    yaw inner loop misses the required margins (GM >= 6 dB, PM >=
    >>> r.idle["ok"], r.idle["detail"][:52]
    (True, 'on full-manoeuvre, no motor held at its floor longer')
    >>> {k: round(v["inner"]["phase_margin_deg"], 1) for k, v in r.margins.items()}
    {'roll': 59.3, 'pitch': 59.7, 'yaw': 99.7, 'vertical': 70.3}
    >>> m = r.margins["roll"]["outer"]  # the worst over the battery levels of the set's plant
    >>> m["corner"], m["delay_margin_required_s"], m["ok"]
    ('nominal, empty battery', 0.065, True)
    """
    t0 = time.perf_counter()
    require_flyable(vehicle)  # no margins or tuning without hover and authority
    perts = vehicle_robust_set(vehicle, robust)
    ctl = start if isinstance(start, Controller) else vehicle.spec.controller
    if start is None:
        g0 = starting_gains(vehicle, structure)
    elif isinstance(start, Controller):
        g0 = gains_vector(start, vehicle)
    else:
        g0 = np.asarray(start, dtype=float)
    template = ctl if ctl is not None and ctl.structure == structure_of(g0) else None
    g = g0.copy()
    template_params = template.params if template is not None else None
    stage_results: list[StageResult] = []
    notes: list[str] = []
    plan = []
    if stages in ("axis", "all"):
        for loop in loops:
            plan += [("axis", loop, i) for i in range(2)]
    if stages in ("full", "all"):
        plan.append(("full", None, 0))
    start_margins = all_margins(vehicle, g0, robust=perts)
    for kind, loop, i in plan:
        stage = (axis_stages(vehicle, loop, g, template_params)[i] if kind == "axis"
                 else merged_stage(g, noise_inflation, vehicle))
        ev = StageEvaluator(vehicle, stage, g, perts, seed=seed, weights=weights,
                            quantile=quantile)
        ts = time.perf_counter()
        ev.ise_limit = _ise_limit(ev, g0, start_margins)
        start_cost = float(ev(stage.start[None])[0])
        if budget > 0:
            merged = kind == "full"
            res = search(ev, stage.bounds, seed=seed,
                         maxiter=max(1, budget // 2) if merged else budget,
                         x0=stage.start, popsize=3 if merged else max(4, 12 // len(stage.bounds)),
                         polish_evaluations=20 if merged else 40,
                         progress=_stage_progress(progress, stage.name))
            x, cost, hist, nev = res.x, res.cost, res.history, res.evaluations
            if not cost < start_cost:
                x, cost = stage.start, start_cost  # never worse than where it started
        else:
            x, cost, hist, nev = stage.start, start_cost, [], 1
        new = stage.to_gains(x[None], g)[0]
        recovered: list[str] = []
        if kind == "full" and budget > 0:
            x = _keep_axis_runs(vehicle, stage, g, g0, x, notes, perts, seed, weights,
                                [lp for knd, lp, _ in plan if knd == "axis"])
            x, recovered = _keep_margins(vehicle, stage, g, x, notes, perts)
            x = _keep_idle(vehicle, stage, g, x, notes, perts, seed, noise_inflation)
            new = stage.to_gains(x[None], g)[0]
            cost = float(ev(x[None])[0])
            if not cost < start_cost and not recovered:  # pulled back, tracks worse than the start
                x, cost, new = stage.start, start_cost, g.copy()
        before, after = ev.score(np.vstack([g, new]))
        unstable = [p.name for p, c in zip(perts, after["cost"]) if not np.isfinite(c)]
        stage_results.append(StageResult(
            stage.name, dict(zip(stage.params, map(float, x))), start_cost, float(cost),
            before["ise"], after["ise"], not unstable, unstable, hist, nev,
            time.perf_counter() - ts, stage.scenario.name, list(recovered)))
        g = new
    stand = (_stand(vehicle, g, seed) if stages in ("stand", "all")
             and vehicle.spec.stand is not None else None)
    result = TuneResult(gains=g, start=g0, controller=controller_from_vector(g, template),
                        stages=stage_results, stand=stand, notes=notes,
                        robust=[p.name for p in perts], robust_ranges=ranges(perts))
    result.comparison = compare(vehicle, g0, g, plan, perts, seed, weights, noise_inflation)
    result.margins = all_margins(vehicle, g, robust=perts)
    result.idle = idle_check(vehicle, g, perts, seed=seed, noise_inflation=noise_inflation)
    if not result.idle["ok"]:
        result.notes.append(result.idle["detail"])
    for loop, m in result.margins.items():
        for part in ("inner", "outer"):
            if not m[part]["ok"]:
                result.notes.append(_margin_note(loop, part, m[part]))
    for s in result.stages:
        if not s.stable_everywhere:
            result.notes.append(f"stage {s.name}: unstable on {', '.join(s.unstable_variations)}")
    result.seconds = time.perf_counter() - t0
    return result


def _stage_progress(progress: Callable[[str, int, float], None] | None,
                    name: str) -> Callable[[int, float], None] | None:
    """`tune`'s progress callback bound to one stage's name, for `search`."""
    if progress is None:
        return None
    return lambda k, c: progress(name, k, c)


def _ise_limit(ev: StageEvaluator, g0: np.ndarray, start_margins: dict) -> dict:
    """The tracking constraint of a stage: on every scored axis, the nominal ISE the tuning's
    starting gains reach on the stage's run. A cautious tuner never hands back gains that
    track worse than those it started from, unless the start is unstable somewhere on the
    robust set or its loop misses the required margins (then tracking may be traded for
    stability). The composite cost chooses among the gains that keep within it."""
    ref = ev.score(g0[None])[0]
    if not np.isfinite(ref["cost"]).all():
        return {}
    out = {}
    for axis in ev.stage.axes:
        m = start_margins.get(axis)
        if m is not None and not (m["inner"]["ok"] and m["outer"]["ok"]):
            continue
        out[axis] = ref["ise"][axis]
    return out


def _keep_axis_runs(vehicle, stage, base, start, x, notes, perts, seed, weights, loops):
    """Check the merged scale factors `x` on the per-axis stages' runs of `loops` (the rate
    and the angle run of each): a loop whose merged gains make one of its runs unstable
    somewhere on the robust set (a failed verdict included: saturated most of the run, not
    tracking), or track it worse (nominal ISE) than the gains the tuning started from, is
    pulled back towards its per-axis gains (its factors halved towards 1, up to 6 times,
    then 1). The margins are checked after this (`_keep_margins`). Returns the factors."""
    x = np.array(x, dtype=float)
    for loop in dict.fromkeys(loops):
        k = LOOPS.index(loop)
        if np.allclose(x[2 * k:2 * k + 2], 1.0):
            continue
        evs = [StageEvaluator(vehicle, st, base, perts, seed=seed, weights=weights)
               for st in axis_stages(vehicle, loop, base)]
        limits = []
        for ev in evs:
            ref = ev.score(np.vstack([start, base]))
            ok = [bool(np.isfinite(r["cost"]).all()) for r in ref]
            limits.append(max(ref[0]["ise"][loop] if ok[0] else -np.inf,
                              ref[1]["ise"][loop] if ok[1] else -np.inf))
        pulled = False
        for attempt in range(7):
            g = stage.to_gains(x[None], base)
            scores = [ev.score(g)[0] for ev in evs]
            if all(np.isfinite(r["cost"]).all() and r["ise"][loop] <= lim * (1 + 1e-9)
                   for r, lim in zip(scores, limits)):
                break
            pulled = True
            x[2 * k:2 * k + 2] = (1.0 if attempt == 5 else
                                  1.0 + 0.5 * (x[2 * k:2 * k + 2] - 1.0))
        if pulled:
            notes.append(f"merged refinement of {loop} pulled back towards the per-axis gains: "
                         f"it failed or tracked worse on {loop}'s own rate or angle run")
    return x


def _effective_outer(stage, base, x):
    """Merged scale factors with every outer factor brought to what its gain really is: a
    factor beyond the firmware range's clip changes nothing (``MC_YAW_P`` 4.97 x1.5 flies
    5), so lowering it from there would not lower the gain, and `_keep_margins` would take
    the unchanged gain for one at its floor."""
    g = stage.to_gains(x[None], base)[0]
    x = x.copy()
    for k in range(len(LOOPS)):
        i = k * N_GAIN + G_OUTER
        if base[i] > 0:
            x[2 * k + 1] = min(x[2 * k + 1], g[i] / base[i])
    return x


def _keep_margins(vehicle, stage, base, x, notes, perts=None):
    """Pull merged scale factors back towards 1 (the per-axis gains, whose margins were
    checked) for every loop whose margins the merged result loses; where the gains it
    started from miss the margins already (e.g. re-tuning a calibrated vehicle), lower the
    loop's factors until they hold. Returns (x, the loops whose margins were recovered)."""
    x = _effective_outer(stage, base, np.array(x, dtype=float))
    robust = "cautious" if perts is None else perts
    before = all_margins(vehicle, base, robust=robust)

    def margins(k):
        return all_margins(vehicle, stage.to_gains(x[None], base)[0], (LOOPS[k],),
                           robust=robust).get(LOOPS[k])

    recovered: list[str] = []
    for k, loop in enumerate(LOOPS):
        if loop not in before:
            continue
        ok_before = before[loop]["inner"]["ok"] and before[loop]["outer"]["ok"]
        pulled = False
        for _ in range(8):
            m = margins(k)
            if m is None or not ok_before or (m["inner"]["ok"] and m["outer"]["ok"]):
                break
            x[2 * k:2 * k + 2] = 1.0 + 0.5 * (x[2 * k:2 * k + 2] - 1.0)
            pulled = True
        else:
            x[2 * k:2 * k + 2] = 1.0
        if pulled:
            notes.append(f"merged refinement of {loop} pulled back towards the per-axis gains "
                         "to keep its margins")
        if ok_before:
            continue
        b = LOOPS.index(loop) * N_GAIN
        for _ in range(24):  # the start misses them: lower the loop that does
            m = margins(k)
            if m["inner"]["ok"] and m["outer"]["ok"]:
                g = stage.to_gains(x[None], base)[0]
                notes.append(f"merged refinement rescaled {loop}'s gains (inner P "
                             f"x{g[b + G_P] / base[b + G_P]:.2f}, outer P "
                             f"x{g[b + G_OUTER] / base[b + G_OUTER]:.2f}) to recover the "
                             "margins the gains it started from miss")
                recovered.append(loop)
                break
            if not m["inner"]["ok"]:
                x[2 * k] *= 0.85
            elif not m["outer"]["ok"]:
                was = stage.to_gains(x[None], base)[0][b + G_OUTER]
                x[2 * k + 1] *= 0.85
                if stage.to_gains(x[None], base)[0][b + G_OUTER] >= was:  # at its floor:
                    x[2 * k + 1] /= 0.85
                    x[2 * k] *= 1.15  # a faster inner loop gives the outer one its phase
    return x, recovered


#: how much `_keep_idle` lowers one loop's merged factors (inner and outer together) a step
IDLE_STEP = 0.85


def _keep_idle(vehicle, stage, base, x, notes, perts, seed, noise_inflation, steps=8):
    """Lower the merged scale factors of the loop whose demand holds a motor at its idle
    (`idle_check` fails) until none is held longer than `IDLE_HOLD_S`.

    Each step tries every loop's inner and outer factors lowered together by `IDLE_STEP`
    (the two loops' bandwidths keep their ratio, so the outer loop keeps its phase) and
    keeps the one that shortens the longest stretch at idle the most, among those whose
    loop keeps the margins it had. Stops when the check passes, when no loop shortens it,
    or after `steps`. Returns the factors; a note says what was lowered and what it bought.
    """
    x = np.array(x, dtype=float)

    def held(xs):
        c = idle_check(vehicle, stage.to_gains(xs[None], base)[0], perts, seed=seed,
                       noise_inflation=noise_inflation)
        return c, max(m["longest_at_idle_s"] for m in c["motors"])

    known: dict[tuple[str, bytes], bool] = {}  # a step's chosen trial is the next one's x

    def margins_ok(xs, loop):
        key = (loop, xs.tobytes())
        if key not in known:
            m = all_margins(vehicle, stage.to_gains(xs[None], base)[0], (loop,),
                            robust=perts).get(loop)
            known[key] = m is not None and m["inner"]["ok"] and m["outer"]["ok"]
        return known[key]

    check, worst = held(x)
    if check["ok"]:
        return x
    first, lowered = worst, dict[str, float]()
    for _ in range(steps):
        best = None
        for k, loop in enumerate(LOOPS):
            if base[k * N_GAIN + G_P] <= 0:
                continue
            trial = x.copy()
            trial[2 * k:2 * k + 2] *= IDLE_STEP
            c, w = held(trial)
            if w >= worst - 1e-12 or (best is not None and w >= best[0]):
                continue
            if margins_ok(x, loop) and not margins_ok(trial, loop):
                continue
            best = (w, loop, trial, c)
        if best is None:
            break
        worst, loop, x, check = best
        lowered[loop] = lowered.get(loop, 1.0) * IDLE_STEP
        if check["ok"]:
            break
    if lowered:
        what = ", ".join(f"{lp}'s x{f:.2f}" for lp, f in lowered.items())
        notes.append(f"merged refinement lowered gains ({what}, inner and outer) so that no "
                     f"motor is held at its idle: its longest stretch there {1000 * first:.0f}"
                     f" -> {1000 * worst:.0f} ms (limit {1000 * IDLE_HOLD_S:.0f} ms)")
    return x


def compare(vehicle, start, tuned, plan, perts, seed, weights, noise_inflation) -> list[dict]:
    """The starting and the tuned gains on every stage's run: nominal ISE per axis and
    worst-case cost over the robust set (each stage rebuilt around the tuned gains)."""
    out = []
    for kind, loop, i in plan:
        stage = (axis_stages(vehicle, loop, tuned)[i] if kind == "axis"
                 else merged_stage(tuned, noise_inflation, vehicle))
        ev = StageEvaluator(vehicle, stage, tuned, perts, seed=seed, weights=weights)
        a, b = ev.score(np.vstack([start, tuned]))
        out.append({"stage": stage.name, "scenario": stage.scenario.name,
                    "command_noise_start": a["command_noise"],
                    "command_noise_tuned": b["command_noise"],
                    "ise_start": a["ise"], "ise_tuned": b["ise"],
                    "worst_ise_start": a["worst_ise"], "worst_ise_tuned": b["worst_ise"],
                    "worst_cost_start": float(a["cost"].max()),
                    "worst_cost_tuned": float(b["cost"].max()),
                    "stable_start": bool(np.isfinite(a["cost"]).all()),
                    "stable_tuned": bool(np.isfinite(b["cost"]).all())})
    return out


def _fmt(v, digits: int = 1):
    return "inf" if v is None else f"{v:.{digits}f}"


def _margin_note(loop: str, part: str, m: dict) -> str:
    """The note of a loop that misses its margins: the requirements, the worst corner."""
    head = (f"{loop} {part} loop misses the required margins (GM >= {REQUIRED_GM_DB:g} dB, "
            f"PM >= {REQUIRED_PM_DEG:g} deg, delay >= {m['delay_margin_required_s']:.3f} s) "
            f"at '{m['corner']}': ")
    if not m["stable"]:  # a gain margin below 0 dB: the gain reduction that stabilises it
        gm = m["gain_margin_db"]
        return head + ("unstable" if gm is None else f"unstable (GM {gm:.1f} dB: less gain)")
    return head + (f"GM {_fmt(m['gain_margin_db'])} dB, PM {_fmt(m['phase_margin_deg'])} deg, "
                   f"delay {_fmt(m['delay_margin_s'], 3)} s")


def all_margins(vehicle: Vehicle, g: np.ndarray, loops=LOOPS, *,
                robust: str | Sequence[Perturbation] = "cautious",
                options: SimOptions | None = None) -> dict:
    """Inner and outer margins of every loop (of `loops`) that has gains, each the worst
    over the battery and the robust set's corners (`tuning.margins.vehicle_margins`), as
    dicts (`Margins.to_dict`: with the corner of each)."""
    found = vehicle_margins(vehicle, g, tuple(loops), robust=robust,
                            options=options or SimOptions())
    return {loop: {"inner": inner.to_dict(), "outer": outer.to_dict()}
            for loop, (inner, outer) in found.items()}


def idle_check(vehicle: Vehicle, g: np.ndarray,
               robust: str | Sequence[Perturbation] = "cautious", *, seed: int = 0,
               noise_inflation: float = 1.2) -> dict:
    """Whether the gains keep every motor above its floor on the bundled full manoeuvre
    (the merged stage's run without its tuning disturbance, noise inflated) over the robust
    set.

    Each motor's floor is the one the output path of the gains' structure really applies
    (`control.structures.duty_floors`): the cascade's mixer its idle duty, PX4 its output's
    minimum (``PWM_MAIN_MINn``, at the motor's idle), ArduPilot one ``MOT_SPIN_MIN`` for every
    motor (above the idle of the motors that idle lower). Where that floor is below the
    motor's idle (a given ``MOT_SPIN_MIN`` under it) the floor is the idle: below it the rotor
    stops. The mixers never command a motor below their floor; a motor held at it is one the
    gains asked for less, and the mixer gave way (the torque or thrust demand was cut). The
    check fails when any motor is held at its floor for longer than `IDLE_HOLD_S` at a
    stretch on any variation; shorter touches are named in the detail (the demand cut for a
    few control periods).

    Returns
    -------
    dict
        ``scenario``, ``ok``, ``detail`` (one line), ``hold_limit_s``, and per motor
        ``lowest_duty`` (over every variation), ``idle_duty`` (the vehicle's),
        ``floor_duty`` (the floor compared against), ``floor_source`` (``"idle_duty"``,
        ``"PWM_MAIN_MIN3"``, ``"MOT_SPIN_MIN 0.28"``; ``"idle_duty (above MOT_SPIN_MIN
        0.15)"`` where the structure's floor is below the idle), ``structure_floor_duty``
        (what the structure's output path holds the motor at), ``headroom`` (lowest minus
        floor), ``at_idle_share`` (the largest share of a run spent at the floor),
        ``longest_at_idle_s`` (the longest stretch at it) and ``corner`` (the variation of
        that stretch, else of the lowest duty).

    Examples
    --------
    PX4's stock gains on Kruk keep every motor clear of its output's minimum; ArduPilot's
    hold its single motors (idle 0.13) at the one MOT_SPIN_MIN, the coaxial lower motors'
    idle 0.28:

    >>> from rotortune.airframe.vehicle import Controller, load_vehicle
    >>> kruk = load_vehicle("kruk")
    >>> c = idle_check(kruk, gains_vector(Controller(structure="px4"), kruk), "nominal")
    >>> c["ok"], min(m["headroom"] for m in c["motors"]) > 0.05, c["motors"][2]["floor_source"]
    (True, True, 'PWM_MAIN_MIN3')
    >>> a = idle_check(kruk, gains_vector(Controller(structure="ardupilot"), kruk), "nominal")
    >>> a["motors"][2]["idle_duty"], a["motors"][2]["floor_duty"], a["motors"][2]["floor_source"]
    (0.13, 0.28, 'MOT_SPIN_MIN 0.28')
    """
    perts = vehicle_robust_set(vehicle, robust) if isinstance(robust, str) else list(robust)
    stage = merged_stage(g, noise_inflation)  # the bundled manoeuvre: no tuning disturbance
    ev = StageEvaluator(vehicle, stage, g, perts, seed=seed)
    idle = np.asarray(vehicle.idle_duty, dtype=float)
    held_at, said_by = structures.duty_floors(g, idle)
    # below a motor's idle its rotor stops: a structure's floor under it counts from the idle
    floor = np.maximum(held_at, idle)
    source = [s if held_at[m] >= idle[m] else f"idle_duty (above {s})"
              for m, s in enumerate(said_by)]
    runs = ev.duties(g)
    lows = np.array([d.min(axis=0) if len(d) else np.full(len(idle), np.inf) for d in runs])
    shares = np.array([(d <= floor + 1e-9).mean(axis=0) if len(d) else np.zeros(len(idle))
                       for d in runs])
    longest = np.array([[_longest(d[:, m] <= floor[m] + 1e-9) for m in range(len(idle))]
                        for d in runs]) * ev.dt
    unit_of = {m: u.name for u in vehicle.units for m in u.spec.motors}
    motors: list[dict[str, Any]] = []
    for m in range(len(idle)):
        j = int(np.argmin(lows[:, m]))
        at = int(np.argmax(longest[:, m]))
        motors.append({"motor": m, "unit": unit_of.get(m), "lowest_duty": float(lows[j, m]),
                       "idle_duty": float(idle[m]), "floor_duty": float(floor[m]),
                       "floor_source": source[m], "structure_floor_duty": float(held_at[m]),
                       "headroom": float(lows[j, m] - floor[m]),
                       "at_idle_share": float(shares[:, m].max()),
                       "longest_at_idle_s": float(longest[at, m]),
                       "corner": perts[at].name if longest[at, m] > 0 else perts[j].name})
    held = [x for x in motors if x["longest_at_idle_s"] > IDLE_HOLD_S + 1e-12]
    touched = [x for x in motors if 0 < x["longest_at_idle_s"] <= IDLE_HOLD_S + 1e-12]

    def floor_of(x):  # "idle" where the floor is the vehicle's idle duty
        word = "idle" if x["floor_duty"] == x["idle_duty"] else "floor"
        return f"{word} {x['floor_duty']:.3f} ({x['floor_source']})"

    def said(xs, verb):
        return ", ".join(f"motor {x['motor']} ({x['unit']}) {verb} its {floor_of(x)}"
                         f" for {1000 * x['longest_at_idle_s']:.0f} ms at a stretch on "
                         f"'{x['corner']}'" for x in xs)

    if held:
        detail = (f"on {stage.scenario.name}, the gains ask for less than the floor: "
                  + said(held, "held at") + f" (longer than {1000 * IDLE_HOLD_S:.0f} ms: the "
                  "rotor would stop; the mixer gives way and the demand is cut)")
    elif touched:
        detail = (f"on {stage.scenario.name}, no motor held at its floor longer than "
                  f"{1000 * IDLE_HOLD_S:.0f} ms over {len(perts)} variation(s); touched: "
                  + said(touched, "at"))
    else:
        close = min(motors, key=lambda x: x["headroom"])
        detail = (f"every motor above its idle floor on {stage.scenario.name} over "
                  f"{len(perts)} variation(s); least headroom {close['headroom']:.3f} (motor "
                  f"{close['motor']}, above its {floor_of(close)}, '{close['corner']}')")
    return {"scenario": stage.scenario.name, "ok": not held, "detail": detail,
            "hold_limit_s": IDLE_HOLD_S, "motors": motors}


def _longest(flags: np.ndarray) -> int:
    """The longest stretch of True in a 1-D boolean array, in samples."""
    if not flags.any():
        return 0
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())


def _stand(vehicle: Vehicle, g: np.ndarray, seed: int) -> dict:
    """The predicted stand tracking of the tuned gains: a step on the stand's axis."""

    axis = stand_axis(vehicle)  # an InputError without a stand section
    sc = _scenario(f"stand {axis} step", 4.0, {axis: {"type": "step", "t0_s": 0.5,
                                                      "amplitude_deg": 10.0}}, plant="stand",
                   axis=axis)
    tr = simulate(vehicle, sc, g, plant="stand", seed=seed)
    ref, y = tr.response(axis)
    return {"axis": axis, "stable": tr.verdict.ok, "status": tr.verdict.status,
            "scenario": sc.name,
            **costs.report(ref, y, tr.time[1] - tr.time[0]), "trajectory": tr}
