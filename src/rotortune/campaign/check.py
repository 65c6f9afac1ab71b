"""The Monte Carlo check: every drawn plant flies the scenario with the gains, in chunks on
any executor; each run's verdict, tracking and loop margins.

A `Campaign` says what is checked (vehicle, gains, scenario, seed, distributions); `fly`
runs samples of it and returns their `SampleResults`, in sample order whatever the
executor and the chunking: sample i's plant and noise come from (seed, i) alone
(`rotortune.campaign.plants`), and each sample is one serial kernel run, so the numbers are
the same on one process, on a thread or process pool, or on a Dask cluster.

A sample's run is the kernel's full plant (`rotortune.dynamics.kernel.run`) with the
sample's true plant arrays and options; its verdict is `rotortune.sim.verdict.verdict` on
the true outputs (stable, oscillating, not tracking, diverged), its tracking the integral
of squared error per axis (`rotortune.sim.costs.ise`, infinite when it diverged), and its
margins (``margins=True``) those of every loop's linear model at the sample's hover
(`rotortune.tuning.margins.hover_point` probes the sample's own plant: its thrust scales,
centre of mass, mass and battery; the axis' true inertia, its motor lag and compute delay),
with the delay margin required of its motor rise time. A sample's off-diagonal inertia is
in its run, not in its margins (the loop models are per axis).

Examples
--------
>>> from rotortune.airframe.vehicle import load_vehicle
>>> kruk = load_vehicle("kruk")
>>> c = Campaign.of(kruk, None, "roll-step", seed=3, margins=False)
>>> r = fly(c, range(4))
>>> r.index.tolist(), r.statuses()
([0, 1, 2, 3], ['stable', 'stable', 'stable', 'stable'])
>>> fly(c, [2]).ise[0].tolist() == r.ise[2].tolist()     # sample 2 alone: the same run
True
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import pickle
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rotortune.airframe.vehicle import Vehicle, load_vehicle
from rotortune.campaign.plants import (
    Distributions,
    PlantSamples,
    draw,
    sample_arrays,
    sample_options,
    sample_vehicle,
)
from rotortune.control.gains import GainsSource
from rotortune.control.layout import G_P, LOOPS, N_GAIN
from rotortune.core.files import atomic_path
from rotortune.dynamics import kernel
from rotortune.dynamics.compile import CompiledVehicle, SimOptions, options_vector
from rotortune.dynamics.layout import O_MASS_SCALE
from rotortune.sim import costs
from rotortune.sim.channels import AXES, response_columns
from rotortune.sim.run import (
    compiled,
    compiled_gains,
    hover_state,
    noise_draws,
    noise_sd,
    plant_arrays,
    run_setup,
    run_trajectory,
)
from rotortune.sim.signals import Scenario, load_scenario
from rotortune.sim.trajectory import Trajectory
from rotortune.sim.verdict import DIVERGED, NOT_TRACKING, OSCILLATING, STABLE, verdict
from rotortune.tuning.margins import (
    delay_required,
    equivalent_lag,
    gyro_cutoff_hz,
    hover_point,
    plant_at_hover,
    plant_margins,
)

#: verdicts by severity (the index is a sample's status code)
STATUSES = (STABLE, NOT_TRACKING, OSCILLATING, DIVERGED)
#: a margin's three numbers: gain margin (dB), phase margin (deg), delay margin (s)
MARGINS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s")
PARTS = ("inner", "outer")
PLANT = "full"  # a check flies the whole vehicle, whatever plant the scenario names

Progress = Callable[[int, int, str], None]


@dataclass(frozen=True, eq=False)
class Campaign:
    """What a check flies: the vehicle, its compiled gains, the scenario's reference and the
    draws.

    Build one with `Campaign.of`. It is what every chunk of samples is sent with: the
    vehicle as its validated model and the scenario as its reference arrays, not as files (a
    worker needs rotortune, not the vehicle's folder).

    Attributes
    ----------
    vehicle : Vehicle
    gains : (N_GAINS,) compiled gains
    scenario : str
        The scenario's name.
    time, reference : (n,), (n, 4)
        The control instants and the reference (`rotortune.sim.run.run_setup`).
    disturbance : tuple or None
        The scenario's step disturbance, the kernel's order.
    seed : int
    margins : bool
        Compute every sample's loop margins (about as long again as its run).
    distributions : Distributions
    options : SimOptions
        The runs' options before a sample's own (lag, battery, delay, noise scale).
    gains_label : str
        Where the gains came from (said in the certificate).
    """

    vehicle: Vehicle
    gains: np.ndarray
    scenario: str
    time: np.ndarray
    reference: np.ndarray
    disturbance: tuple | None = None
    seed: int = 0
    margins: bool = True
    distributions: Distributions = Distributions()
    options: SimOptions = SimOptions()
    gains_label: str = "the vehicle file's"

    @classmethod
    def of(cls, vehicle: Vehicle | str | Path, gains: GainsSource | np.ndarray = None,
           scenario: Scenario | str | Path = "full-manoeuvre", *, seed: int = 0,
           duration_s: float | None = None, margins: bool = True,
           distributions: Distributions = Distributions(),
           options: SimOptions = SimOptions()) -> Campaign:
        """A campaign from any vehicle, gains and scenario form `rotortune.sim.simulate`
        takes (a vehicle file or bundled name; gains: None for the vehicle file's, a gains
        or parameter file, a `Controller`, a compiled vector; a builtin scenario or file),
        `duration_s` to cut or lengthen the scenario. Every sample flies the full plant."""
        v = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        _, _, _, _, t, reference, _ = run_setup(v, sc, plant=PLANT, options=options,
                                                duration_s=duration_s)
        label = ("the vehicle file's" if gains is None else str(gains)
                 if isinstance(gains, (str, Path)) else "given")
        return cls(v, compiled_gains(v, gains), sc.name, t, reference,
                   sc.disturbance.as_tuple() if sc.disturbance else None, int(seed),
                   bool(margins), distributions, options, label)

    def token(self) -> str:
        """A key of what a worker prepares from this campaign (the vehicle's arrays)."""
        return hashlib.sha256(pickle.dumps(self.vehicle)).hexdigest()

    def draw(self, indices: Iterable[int]) -> PlantSamples:
        """The plants of samples `indices`."""
        return draw(_prepared(self).cv, self.seed, indices, self.distributions)


@dataclass
class _Prepared:
    """A vehicle's arrays, made once per process (a worker keeps them for its chunks)."""

    cv: CompiledVehicle
    base: kernel.PlantArrays


_PREPARED: dict[str, _Prepared] = {}


def _prepared(c: Campaign) -> _Prepared:
    key = c.token()
    hit = _PREPARED.get(key)
    if hit is not None:
        return hit
    cv = compiled(c.vehicle)
    p = _Prepared(cv, plant_arrays(cv))
    if len(_PREPARED) > 4:
        _PREPARED.clear()
    _PREPARED[key] = p
    return p


# --------------------------------------------------------------------------- one sample
def _kernel_inputs(c: Campaign, p: _Prepared, samples: PlantSamples, row: int):
    """(sampled vehicle, kernel arrays, options vector, noise draws, noise levels, options)
    of one sample: the same for a check's run and its replay."""
    cv_s = sample_vehicle(p.cv, samples, row)
    opts = sample_options(p.cv, samples, row, c.options)
    rate = c.vehicle.spec.loop_rate_hz
    o = options_vector(p.cv, PLANT, rate, float(c.time[-1] + 1 / rate) if len(c.time) else 0.0,
                       opts, c.vehicle.spec.sensors.gyro_cutoff_hz, c.disturbance)
    o[O_MASS_SCALE] = float(samples.mass_scale[row])
    draws = noise_draws(int(samples.noise_seed[row]), len(c.time))
    return cv_s, sample_arrays(p.base, cv_s), o, draws, noise_sd(p.cv, PLANT, opts), opts


def _margins(c: Campaign, p: _Prepared, cv_s: CompiledVehicle, opts: SimOptions,
             mass_scale: float, voltage_v: float) -> tuple[np.ndarray, float]:
    """(loops, 2, 3) margins of a sample (NaN for a loop that is off or has no model) and
    the delay margin it requires."""

    out = np.full((len(LOOPS), len(PARTS), len(MARGINS)), np.nan)
    dt = 1.0 / c.vehicle.spec.loop_rate_hz
    lag = opts.motor_lag_s if opts.motor_lag and opts.motor_lag_s is not None else None
    required = delay_required(dt, None if lag is None else lag[0])
    rotor = bool(opts.rotor_inertia and np.any(p.cv.rotor_inertia > 0))
    try:
        hp = hover_point(cv_s, c.gains, voltage_v, mass_scale)
    except (ValueError, np.linalg.LinAlgError):
        return out, required
    for k, loop in enumerate(LOOPS):
        if c.gains[k * N_GAIN + G_P] <= 0:
            continue
        scale = p.cv.mass_kg * mass_scale if loop == "vertical" else cv_s.inertia[k, k]
        plant = plant_at_hover(hp, c.gains, loop, scale, dt=dt, substeps=int(opts.substeps),
                               lag_s=None if lag is None else equivalent_lag(*lag),
                               gyro_hz=gyro_cutoff_hz(c.gains, opts.gyro_cutoff_hz
                                                      or c.vehicle.spec.sensors.gyro_cutoff_hz),
                               compute_delay=bool(opts.compute_delay), rotor=rotor,
                               rotor_scale=opts.rotor_scale)
        try:
            found = plant_margins(c.gains, loop, plant, delay_required_s=required)
        except (ValueError, np.linalg.LinAlgError):
            continue
        for j, m in enumerate(found):
            out[k, j] = (m.gain_margin_db, m.phase_margin_deg, m.delay_margin_s)
    return out, required


@dataclass
class SampleResults:
    """What each sample did, one row per sample (in sample order).

    Attributes
    ----------
    samples : PlantSamples
        Their plants.
    status : (n,) int
        Index into `STATUSES` (0 stable, 1 not tracking, 2 oscillating, 3 diverged).
    reasons : list of tuple of str
        The verdict's reasons per sample.
    steps, saturated_steps : (n,) int
    ise : (n, 4) float
        Integral of squared error per axis (`AXES`), rad²·s (altitude m²·s); inf: diverged.
    margins : (n, 4, 2, 3) float
        Per loop (`LOOPS`), inner and outer, `MARGINS`; NaN where not computed.
    delay_required_s : (n,) float
    planned_steps : int
    """

    samples: PlantSamples
    status: np.ndarray
    reasons: list
    steps: np.ndarray
    saturated_steps: np.ndarray
    ise: np.ndarray
    margins: np.ndarray
    delay_required_s: np.ndarray
    planned_steps: int = 0

    @property
    def index(self) -> np.ndarray:
        return self.samples.index

    def __len__(self) -> int:
        return len(self.status)

    def statuses(self) -> list[str]:
        """Each sample's verdict by name."""
        return [STATUSES[int(s)] for s in self.status]

    def to_csv(self, path: str | Path, unit_names: Sequence[str]) -> Path:
        """Every sample a row (atomically): verdict, ISE per axis, margins per loop and part,
        and its plant's numbers; the header names carry units."""
        import csv

        cols: dict[str, list] = {"index": self.index.tolist(), "status": self.statuses()}
        for j, a in enumerate(AXES):
            cols[f"ise_{a}_{'m2s' if a == 'vertical' else 'rad2s'}"] = self.ise[:, j].tolist()
        for k, loop in enumerate(LOOPS):
            for j, part in enumerate(PARTS):
                for i, name in enumerate(MARGINS):
                    cols[f"{loop}_{part}_{name}"] = self.margins[:, k, j, i].tolist()
        cols["delay_margin_required_s"] = self.delay_required_s.tolist()
        s = self.samples
        for name in ("mass_scale", "lag_scale", "voltage_v", "noise_scale", "compute_delay",
                     "weak_unit", "weak_factor", "noise_seed", "rotor_scale"):
            cols[name] = getattr(s, name).tolist()
        for i, axis in enumerate("xyz"):
            cols[f"com_offset_{axis}_m"] = s.com_offset_m[:, i].tolist()
        for r0, c0 in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
            cols[f"inertia_{'xyz'[r0]}{'xyz'[c0]}_kgm2"] = s.inertia[:, r0, c0].tolist()
        for j, u in enumerate(unit_names):
            cols[f"thrust_scale_{u}"] = s.thrust_scale[:, j].tolist()
            cols[f"torque_scale_{u}"] = s.torque_scale[:, j].tolist()
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*cols.values()):
                w.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])
        return Path(path)

    @classmethod
    def concatenate(cls, parts: Sequence[SampleResults]) -> SampleResults:
        """Results of chunks, joined in sample order."""
        parts = sorted(parts, key=lambda r: int(r.index[0]) if len(r) else -1)
        fields_ = [f.name for f in dataclasses.fields(PlantSamples)]
        samples = PlantSamples(**{f: np.concatenate([getattr(r.samples, f) for r in parts])
                                  for f in fields_})

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(r, name) for r in parts])

        return cls(samples, cat("status"), [x for r in parts for x in r.reasons], cat("steps"),
                   cat("saturated_steps"), cat("ise"), cat("margins"), cat("delay_required_s"),
                   planned_steps=parts[0].planned_steps if parts else 0)


def run_chunk(c: Campaign, samples: PlantSamples) -> SampleResults:
    """Fly the samples of one chunk, one after the other, in this process (what a worker
    runs)."""
    p = _prepared(c)
    n, m = len(c.time), len(samples)
    dt = float(c.time[1] - c.time[0]) if n > 1 else 1.0
    state0 = hover_state(c.reference, c.options.inner_only)
    axes = AXES
    status = np.zeros(m, dtype=np.int64)
    steps = np.zeros(m, dtype=np.int64)
    sat = np.zeros(m, dtype=np.int64)
    ise = np.zeros((m, len(axes)))
    margins = np.full((m, len(LOOPS), len(PARTS), len(MARGINS)), np.nan)
    required = np.zeros(m)
    reasons = []
    e2, e1, ei = np.zeros((0, 0)), np.zeros(0), np.zeros(0, dtype=np.int8)
    no_duty = np.zeros((0, p.cv.n_motors))
    for row in range(m):
        cv_s, arrays, o, draws, sd, opts = _kernel_inputs(c, p, samples, row)
        true = np.zeros((n, 8))
        st, ok, _, _, sa, _ = kernel.run(arrays, c.gains, o, c.reference, draws, sd, state0,
                                         no_duty, e2, true, e2, e2, e1, ei)
        v = verdict(true, c.reference, dt, axes, steps=st if ok else min(st, n - 1),
                    saturated_steps=int(sa), inner_only=c.options.inner_only)
        status[row], steps[row], sat[row] = STATUSES.index(v.status), st, sa
        reasons.append(tuple(v.reasons))
        for j, axis in enumerate(axes):
            ref_col, out_col, sign = response_columns(axis, c.options.inner_only)
            y = np.zeros(n)
            y[:st] = sign * true[:st, out_col]
            r = np.zeros(n)
            r[:st] = c.reference[:st, ref_col]
            ise[row, j] = costs.ise(r, y, dt, [st])[0]
        if c.margins:
            margins[row], required[row] = _margins(c, p, cv_s, opts,
                                                   float(samples.mass_scale[row]),
                                                   float(samples.voltage_v[row]))
    return SampleResults(samples, status, reasons, steps, sat, ise, margins, required, n)


def _chunks(n: int, size: int) -> list[slice]:
    return [slice(a, min(a + size, n)) for a in range(0, n, size)]


def default_chunk(n: int, workers: int | None) -> int:
    """Samples per chunk: about eight chunks per worker (for an even finish and a moving
    progress bar), between 4 and 256 samples each."""
    w = max(int(workers or 1), 1)
    return int(min(256, max(4, math.ceil(n / (8 * w)))))


def fly(c: Campaign, indices: Iterable[int] | int, *, executor: Executor | None = None,
        chunk_size: int | None = None, workers: int | None = None,
        progress: Progress | None = None) -> SampleResults:
    """Fly samples `indices` (or the first N) of a campaign.

    Parameters
    ----------
    c : Campaign
    indices : iterable of int, or int
        The sample numbers, or N for samples 0 .. N-1.
    executor : concurrent.futures.Executor, optional
        Where the chunks run (a process pool, a Dask client's executor,
        `rotortune.campaign.cluster.dask_executor`); None: here, one chunk after the other.
    chunk_size : int, optional
        Samples per chunk [default: `default_chunk` for `workers`].
    progress : callable, optional
        ``progress(done, total, message)`` after each chunk (samples done of all).

    The samples' plants are drawn here and sent to the executor as arrays, a chunk a task.
    An exception (Ctrl-C included) cancels every chunk not yet run and is raised again.
    """
    idx = list(range(indices)) if isinstance(indices, int) else [int(i) for i in indices]
    samples = c.draw(idx)
    total = len(idx)
    size = int(chunk_size or default_chunk(total, workers))
    if size < 1:
        raise ValueError("chunk_size must be at least 1")
    parts: list[SampleResults] = []
    done = 0
    if executor is None:
        for sl in _chunks(total, size):
            parts.append(run_chunk(c, samples[sl]))
            done += sl.stop - sl.start
            if progress:
                progress(done, total, f"{done}/{total} samples")
    else:
        futures = [executor.submit(run_chunk, c, samples[sl]) for sl in _chunks(total, size)]
        try:
            for f in as_completed(futures):
                r = f.result()
                parts.append(r)
                done += len(r)
                if progress:
                    progress(done, total, f"{done}/{total} samples")
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    if not parts:
        return run_chunk(c, samples)
    return SampleResults.concatenate(parts)


def replay(c: Campaign, sample: dict) -> Trajectory:
    """The run of one sample (a `PlantSamples.sample` dict, as the check's worst samples are
    written), recorded whole: the same kernel inputs as in the check, so the same numbers."""
    p = _prepared(c)
    samples = PlantSamples.from_dicts([sample])
    _, arrays, o, draws, sd, opts = _kernel_inputs(c, p, samples, 0)
    return run_trajectory(c.vehicle, PLANT, c.time, c.reference, c.gains, o, draws, sd,
                          hover_state(c.reference, c.options.inner_only),
                          scenario=c.scenario, seed=int(sample["noise_seed"]),
                          notes=(f"campaign sample {sample['index']}",),
                          inner_only=opts.inner_only, arrays=arrays)


__all__ = ["Campaign", "MARGINS", "PARTS", "STATUSES", "SampleResults", "default_chunk", "fly",
           "replay", "run_chunk"]
