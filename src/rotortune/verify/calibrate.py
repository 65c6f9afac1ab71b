"""Calibration: the stand friction, inertia, motor lag and sensor noise that make the
simulation match a recording, and the calibrated vehicle file written beside the old one.

The dynamic parameters are fitted by least squares (scipy's trust-region reflective) on the
response (angle, and rate where the log has it, each weighted by its noise level), with the
simulation run without noise; the noise levels then come from the residual's high-frequency
part. Candidates change only the options vector (friction, inertia scale, lag), so no
vehicle is rebuilt during the fit.
"""
from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from rotortune.airframe.vehicle import (
    Inertia,
    MotorLag,
    SensorNoise,
    Vehicle,
    load_vehicle,
    resolve_vehicle_path,
    write_vehicle_text,
)
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import SimOptions
from rotortune.dynamics.kernel import N_CHANNELS, N_NOISE, run
from rotortune.dynamics.layout import (
    O_GYRO_HZ,
)
from rotortune.logs import Log
from rotortune.sim.channels import CHANNELS
from rotortune.sim.run import plant_arrays
from rotortune.verify.compare import Comparison, compare, json_number
from rotortune.verify.replay import (
    _MEASURED,
    Replay,
    prepare,
    replay_scenario,
    run_replay,
    simulated_response,
    with_calibration,
)

PARAMS = ("noise", "friction", "inertia", "lag")
#: what ``--calibrate`` takes: a rig with its own controller also fits a scale of its unit
#: models' thrust and torque (`rotortune.verify.rig_fit`)
CLI_PARAMS = PARAMS + ("thrust",)
_BIG = 10.0  # residual (in noise levels) of each sample after a candidate diverged


@dataclass(frozen=True)
class Calibration:
    """The result of `calibrate`.

    Attributes
    ----------
    vehicle : Vehicle
        The calibrated vehicle (loaded from `path` when a file was written).
    values, nominal : dict name -> float
        Calibrated and starting values: ``viscous_nms_rad``, ``coulomb_nm`` (stand),
        ``inertia_scale`` (of the whole inertia tensor), ``rise_s``, ``fall_s`` (motor lag),
        ``attitude_rad``, ``rate_rad_s`` (sensor noise of the vehicle in flight).
    before, after : Comparison
        The replay with the nominal and the calibrated vehicle.
    cost_before, cost_after : float
        Sum of squared weighted residuals (noise levels²) of the fit.
    evaluations : int ; wall_s : float
    path : Path or None ; notes : tuple of str
    bounds : dict name -> (lower, upper)
        The search range of each fitted parameter (noise levels are measured, not fitted).
    on_bound : tuple of str
        The fitted parameters that ended on a bound of their range.
    sd : dict name -> float
        Standard deviation of each fitted parameter from the Jacobian at the optimum
        (`jacobian_sd`; nan: unidentifiable from this recording).
    unidentifiable : tuple of str
        The fitted parameters whose deviation is not finite or exceeds their value.
    """

    vehicle: Vehicle
    values: dict
    nominal: dict
    before: Comparison
    after: Comparison
    cost_before: float
    cost_after: float
    evaluations: int
    wall_s: float
    path: Path | None
    params: tuple
    notes: tuple = field(default_factory=tuple)
    bounds: dict = field(default_factory=dict)
    on_bound: tuple = field(default_factory=tuple)
    sd: dict = field(default_factory=dict)
    unidentifiable: tuple = field(default_factory=tuple)

    def to_dict(self) -> dict:
        return {"params": list(self.params),
                "values": {k: json_number(v, 8) for k, v in self.values.items()},
                "nominal": {k: json_number(v, 8) for k, v in self.nominal.items()},
                "cost_before": json_number(self.cost_before),
                "cost_after": json_number(self.cost_after),
                "before": self.before.to_dict()["axes"], "after": self.after.to_dict()["axes"],
                "evaluations": self.evaluations, "wall_s": json_number(self.wall_s, 3),
                "vehicle_file": None if self.path is None else str(self.path),
                "bounds": {k: [json_number(a, 8), json_number(b, 8)]
                           for k, (a, b) in self.bounds.items()},
                "on_bound": list(self.on_bound),
                "sd": {k: json_number(v, 8) for k, v in self.sd.items()},
                "unidentifiable": list(self.unidentifiable),
                "warnings": [n for n in self.notes if " ended on its bound" in n
                             or " is not identifiable" in n],
                "notes": list(self.notes)}


def parse_params(text: str | None) -> tuple[str, ...]:
    """``"noise,friction"`` -> ("noise", "friction"), checked against `PARAMS`."""
    if text is None:
        return ()
    names = tuple(p.strip() for p in str(text).split(",") if p.strip())
    bad = [p for p in names if p not in CLI_PARAMS]
    if bad or not names:
        raise InputError(f"unknown calibration parameter(s) {', '.join(bad) or '(none)'} "
                         f"(choose from {', '.join(CLI_PARAMS)})", parameter="calibrate")
    return names


def hf_noise_sd(residual: np.ndarray, alpha: float = 1.0) -> float:
    """Standard deviation of white noise from a residual's first differences.

    For white noise of sd s through a first-order low-pass ``y += alpha (x - y)`` (alpha 1:
    no filter), the first difference has variance ``2 alpha² s² / (2 - alpha)``; slow parts
    of the residual (model error, the loop's response to the noise) barely change from one
    sample to the next, so they add little. Robust: from the median absolute difference.
    """
    d = np.diff(np.asarray(residual, float))
    d = d[np.isfinite(d)]
    if len(d) < 2:
        return 0.0
    sd_diff = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    return sd_diff / (alpha * math.sqrt(2.0 / (2.0 - alpha)))


def jacobian_sd(jac: np.ndarray, fun: np.ndarray) -> np.ndarray:
    """Standard deviations of least-squares parameters from the Jacobian at the optimum:
    the diagonal of ``s² (J^T J)^-1`` with ``s²`` the residual variance (``|r|² / (m - p)``);
    nan for a parameter in a direction ``J^T J`` does not see (unidentifiable).

    Examples
    --------
    A straight line fitted to four points: the textbook ``s² (X^T X)^-1``.

    >>> x = np.array([0.0, 1.0, 2.0, 3.0])
    >>> jac = np.column_stack([np.ones(4), x])   # d(residual)/d(a, b) of a + b x - y
    >>> r = np.array([0.1, -0.2, 0.2, -0.1])      # residuals at the optimum
    >>> s2 = (r @ r) / 2
    >>> want = np.sqrt(np.diag(s2 * np.linalg.inv(jac.T @ jac)))
    >>> bool(np.allclose(jacobian_sd(jac, r), want))
    True
    >>> jacobian_sd(np.column_stack([x, 2 * x]), r)  # two parameters, one direction
    array([nan, nan])
    """
    m, p = jac.shape
    s2 = float(fun @ fun) / max(m - p, 1)
    w, vec = np.linalg.eigh(jac.T @ jac)
    out = np.full(p, np.nan)
    if not len(w) or w.max() <= 0:
        return out
    keep = w > 1e-10 * w.max()
    inv = (vec[:, keep] / w[keep]) @ vec[:, keep].T
    var = np.diag(inv) * s2
    # a parameter that takes part in an unseen direction is not pinned down
    seen = np.abs(vec[:, ~keep]).max(axis=1) < 1e-3 if (~keep).any() else np.ones(p, bool)
    out[seen] = np.sqrt(np.maximum(var[seen], 0.0))
    return out


def _vehicle_values(vehicle: Vehicle, opts: SimOptions) -> dict:
    spec = vehicle.spec
    st = spec.stand
    lag = opts.motor_lag_s or (None if spec.motor_lag is None else
                               (spec.motor_lag.rise_s, spec.motor_lag.fall_s))
    n = spec.sensors.noise
    return {"viscous_nms_rad": st.viscous_nms_rad if st else 0.0,
            "coulomb_nm": st.coulomb_nm if st else 0.0, "inertia_scale": 1.0,
            "rise_s": lag[0] if lag else math.nan, "fall_s": lag[1] if lag else math.nan,
            "attitude_rad": n.attitude_rad, "rate_rad_s": n.rate_rad_s}


def calibrated_vehicle(vehicle: Vehicle, values: dict, params) -> Vehicle:
    """`vehicle` with the calibrated `values` of `params`, through the validated spec."""
    spec = vehicle.spec
    update: dict[str, object] = {}
    if "friction" in params and spec.stand is not None:
        update["stand"] = spec.stand.model_copy(update={
            "viscous_nms_rad": float(values["viscous_nms_rad"]),
            "coulomb_nm": float(values["coulomb_nm"])})
    if "inertia" in params:
        k = float(values["inertia_scale"])
        i = spec.inertia_kgm2
        update["inertia_kgm2"] = Inertia(**{f: getattr(i, f) * k
                                            for f in ("xx", "yy", "zz", "xy", "xz", "yz")})
    if "lag" in params:
        update["motor_lag"] = MotorLag(rise_s=float(values["rise_s"]),
                                       fall_s=float(values["fall_s"]))
    if "noise" in params:
        noise = spec.sensors.noise.model_copy(update={
            "attitude_rad": float(values["attitude_rad"]),
            "rate_rad_s": float(values["rate_rad_s"])})
        SensorNoise.model_validate(noise.model_dump())
        update["sensors"] = spec.sensors.model_copy(update={"noise": noise})
    return Vehicle(spec.model_copy(update=update), vehicle.units, vehicle.path)


def calibrate(vehicle, log: Log, params=PARAMS, *, gains=None, plant: str = "stand",
              axis: str | None = None, window=None, options: SimOptions = SimOptions(),
              replay: Replay | None = None, out: str | Path | None = None,
              write: bool = True, duty: np.ndarray | None = None,
              max_evaluations: int = 300) -> Calibration:
    """Fit the vehicle's stand friction, inertia, motor lag and noise to a recording.

    Parameters
    ----------
    vehicle : Vehicle or path or bundled name
    log : Log
    params : subset of ("noise", "friction", "inertia", "lag")
        friction: the stand's viscous and Coulomb friction (stand plant only); inertia: one
        scale of the whole inertia tensor (on the stand it also absorbs an error of the
        stand's added inertia); lag: motor rise and fall time constants; noise: attitude
        and rate noise from the residuals (on the stand divided by ``stand.noise_scale``).
    gains : gains file, Controller or vector; default the vehicle file's
    plant, axis, window : as for `replay_scenario`
    options : SimOptions of the replay (noise is switched off for the fit)
    out : path of the calibrated vehicle file; default beside the source as
        ``<name>.calibrated.yaml`` (never the source itself)
    write : write the file (else only return the calibrated vehicle)
    duty : (n, motors) open-loop duties instead of the closed loop, optional
    max_evaluations : bound on the simulations of the least-squares fit

    Examples
    --------
    >>> from rotortune.logs import read_log
    >>> from rotortune.pipeline.reference import stand_log_path
    >>> path, columns = stand_log_path("kruk")  # synthetic: a "true" Kruk, viscous 0.3
    >>> cal = calibrate("kruk", read_log(path, columns), ("friction",), window=(0, 3),
    ...                 write=False)  # an example writes no file
    >>> round(cal.values["viscous_nms_rad"], 3)
    0.28
    >>> bool(cal.after.metrics["pitch"].rmse < cal.before.metrics["pitch"].rmse)
    True
    """
    from scipy.optimize import least_squares

    start = _time.perf_counter()
    if isinstance(vehicle, (str, Path)):
        vehicle = load_vehicle(vehicle)
    params = tuple(params)
    if "thrust" in params:
        raise InputError("thrust is calibrated on a rig flying its own controller (structure "
                         "pid or discrete); a flight structure's replay fits "
                         f"{', '.join(PARAMS)}", parameter="params")
    bad = [p for p in params if p not in PARAMS]
    if bad:
        raise InputError(f"unknown calibration parameter(s) {', '.join(bad)} (choose from "
                         f"{', '.join(PARAMS)})", parameter="params")
    if "friction" in params and plant != "stand":
        raise InputError("friction is the stand's bearing friction: calibrate it from a stand "
                         "recording (--plant stand)", parameter="params")
    if replay is None:
        replay = replay_scenario(log, vehicle, plant=plant, axis=axis, window=window)
    quiet = replace(options, noise=False, motor_lag=True)
    nominal = _vehicle_values(vehicle, options)
    notes = []

    # the fitted vector: names, start, bounds, scale
    names, x0, lo, hi = [], [], [], []
    if "friction" in params:
        torque = vehicle.mass_kg * 9.80665 * max(0.05, float(np.linalg.norm(
            vehicle.spec.stand.pivot_offset_m)))
        for nm in ("viscous_nms_rad", "coulomb_nm"):
            names.append(nm)
            x0.append(nominal[nm])
            lo.append(0.0)
            hi.append(max(20 * nominal[nm], torque))
    if "inertia" in params:
        names.append("inertia_scale")
        x0.append(1.0)
        lo.append(0.2)
        hi.append(5.0)
    if "lag" in params:
        for nm in ("rise_s", "fall_s"):
            v = nominal[nm]
            if not math.isfinite(v):
                v = 0.05
                notes.append("the vehicle file has no motor_lag: the fit starts at 0.05 s")
            names.append(nm)
            x0.append(v)
            lo.append(1e-3)
            hi.append(1.0)
    x0 = np.clip(np.asarray(x0, float), np.asarray(lo) + 1e-12, hi)
    scale = np.maximum(np.abs(x0), [0.02 if n.startswith(("visc", "coul")) else 0.01
                                    for n in names]) if len(names) else np.ones(0)

    ev = ReplayEvaluator(vehicle, replay, gains, quiet, duty)
    counter = ev.counter

    def residual(x):
        return ev.residual(dict(zip(names, x)))

    r0 = residual(x0)
    n = ev.n
    cost_before = float(np.sum(r0 ** 2) * n)
    values = dict(nominal)
    on_bound = []
    sd: dict[str, float] = {}
    unidentifiable = []
    if names:
        fit = least_squares(residual, x0, bounds=(lo, hi), x_scale=scale, diff_step=1e-3,
                            max_nfev=max_evaluations, xtol=1e-6, ftol=1e-8)
        values.update(dict(zip(names, (float(v) for v in fit.x))))
        cost_after = float(np.sum(fit.fun ** 2) * n)
        if not fit.success:
            notes.append(f"least squares stopped: {fit.message}")
        for nm, v, a, b, dev in zip(names, fit.x, lo, hi, jacobian_sd(fit.jac, fit.fun)):
            sd[nm] = float(dev)
            if v <= a + 1e-9 * max(1.0, abs(a)) or v >= b - 1e-9 * max(1.0, abs(b)):
                on_bound.append(nm)
                notes.append(f"{nm} ended on its bound ({v:.4g}): the recording does not pin "
                             "it down, or it lies outside the search range")
            if not (math.isfinite(dev) and dev < max(abs(v), 1e-9)):
                unidentifiable.append(nm)
                notes.append(f"{nm} is not identifiable from this recording (sd {dev:.3g} "
                             f"against {v:.3g})")
    else:
        cost_after = cost_before
    if "noise" in params:
        rec = ev.simulate({nm: values[nm] for nm in names})
        scale_stand = 1.0
        cv = ev.cv
        if ev.plant.startswith("stand") and cv.stand is not None and cv.stand[5] > 0:
            scale_stand = float(cv.stand[5])
        att, rate = [], []
        for c, y, _ in ev.channels:
            r = y - rec[:, ev.col[c]]
            if c.endswith("_rate_rad_s"):
                rate.append(hf_noise_sd(r, ev.alpha))
            elif c.endswith("_rad"):
                att.append(hf_noise_sd(r))
        if att:
            values["attitude_rad"] = float(np.mean(att)) / scale_stand
        if rate:
            values["rate_rad_s"] = float(np.mean(rate)) / scale_stand
        else:
            notes.append("the log has no rate measurement: rate noise kept")
        if scale_stand != 1.0:
            notes.append(f"noise measured on the stand divided by its noise_scale "
                         f"({scale_stand:g}) to give the vehicle's")
    if "lag" in params and values["rise_s"] <= 0:
        values["rise_s"] = nominal["rise_s"]
    new = calibrated_vehicle(vehicle, values, params)
    path = None
    if write:
        path = write_calibrated(vehicle, new, params, values, replay, out)
        new = load_vehicle(path)
    before = _comparison(vehicle, replay, gains, options, "nominal", duty)
    after = _comparison(new, replay, gains, options, "calibrated", duty)
    return Calibration(new, values, nominal, before, after, cost_before, cost_after,
                       counter[0], _time.perf_counter() - start, path, params, tuple(notes),
                       {nm: (float(a), float(b)) for nm, a, b in zip(names, lo, hi)},
                       tuple(on_bound), sd, tuple(unidentifiable))


class ReplayEvaluator:
    """Runs one replay many times with changed plant parameters, noise off, recording the
    true outputs only, and gives the weighted residual against the recording.

    `values` may hold ``viscous_nms_rad``, ``coulomb_nm``, ``inertia_scale``, ``rise_s``,
    ``fall_s``; anything else is left as the vehicle has it. Each compared channel (angle,
    and rate where the log has it) is divided by its noise level (`hf_noise_sd` of the
    recording) and the whole by sqrt(samples).
    """

    def __init__(self, vehicle: Vehicle, replay: Replay, gains, options: SimOptions,
                 duty: np.ndarray | None = None):
        self.cv, self.plant, self.reference, self.opt0, self.g, self.draws, _ = prepare(
            vehicle, replay, gains, replace(options, noise=False))
        self.replay = replay
        self.arrays = plant_arrays(self.cv)
        self.n = len(replay.time)
        self.duty = (np.zeros((0, self.cv.n_motors)) if duty is None
                     else np.ascontiguousarray(duty, float))
        self.rec = np.zeros((self.n, N_CHANNELS))
        self.zero_sd = np.zeros(N_NOISE)
        self.alpha = 1.0
        if self.opt0[O_GYRO_HZ] > 0:
            dt = 1.0 / vehicle.spec.loop_rate_hz
            self.alpha = dt / (dt + 1.0 / (2 * math.pi * self.opt0[O_GYRO_HZ]))
        self.channels = []
        for a in replay.axes:
            meas_name, rate_name = _MEASURED[a]
            y = replay.measured[a]
            self.channels.append((meas_name, y, max(hf_noise_sd(y), 1e-5)))
            if a in replay.rate:
                r = replay.rate[a]
                self.channels.append((rate_name, r, max(hf_noise_sd(r, self.alpha), 1e-4)))
        self.col = {c: CHANNELS.index(c) for c, _, _ in self.channels}
        self.counter = [0]
        self.steps = self.n

    def options_of(self, values: dict) -> np.ndarray:
        return with_calibration(self.opt0, values)

    def simulate(self, values: dict, duty: np.ndarray | None = None) -> np.ndarray:
        """True outputs (n, 8) of one run (rows after a divergence stay zero)."""

        self.counter[0] += 1
        self.rec[:] = 0.0
        empty = np.zeros((0, 0))
        d = self.duty if duty is None else np.ascontiguousarray(duty, float)
        self.steps, *_ = run(self.arrays, self.g, self.options_of(values), self.reference,
                             self.draws, self.zero_sd, self.replay.state0, d, empty, self.rec,
                             empty, empty, np.zeros(0), np.zeros(0, dtype=np.int8))
        return self.rec

    def residual(self, values: dict, duty: np.ndarray | None = None) -> np.ndarray:
        rec = self.simulate(values, duty)
        out = []
        for c, y, s in self.channels:
            e = (y - rec[:, self.col[c]]) / s
            if self.steps < self.n:
                e[self.steps:] = _BIG
            out.append(e)
        return np.concatenate(out) / math.sqrt(self.n)


def _comparison(vehicle, replay, gains, options, label, duty=None) -> Comparison:
    """The replay compared without noise (the mean response, as fitted)."""
    tr = run_replay(vehicle, replay, gains, options=replace(options, noise=False), duty=duty)
    n = len(replay.time)
    return compare(replay.time, replay.setpoint, replay.measured,
                   {a: simulated_response(tr, a, n) for a in replay.axes}, stable=tr.stable,
                   label=f"{vehicle.name} ({label}) against {replay.source.name}")


def default_calibrated_path(vehicle: Vehicle, out_dir: str | Path | None = None) -> Path:
    """``<name>.calibrated.yaml`` beside the vehicle file; in `out_dir` (or the working
    folder) for a bundled vehicle, whose file lives inside the installed package."""
    src = resolve_vehicle_path(vehicle.path)
    name = f"{src.stem}.calibrated{src.suffix or '.yaml'}"
    package = Path(__file__).resolve().parents[1]
    if package in src.resolve().parents:
        return Path(out_dir or ".") / name
    return src.with_name(name)


def write_calibrated(source: Vehicle, new: Vehicle, params, values: dict, replay: Replay,
                     out: str | Path | None = None) -> Path:
    """Write the calibrated vehicle file: the source file's document with the calibrated
    fields replaced, model paths relative to the new file, a header naming the log and its
    sha256; validated by loading before it is renamed into place. Never the source."""
    src = resolve_vehicle_path(source.path)
    out = Path(out) if out is not None else default_calibrated_path(source)
    if out.resolve() == src.resolve():
        raise InputError("will not overwrite the vehicle file with its calibration: give "
                         "another output path", file=out)
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    for unit in doc["units"]:
        model = (src.parent / unit["model"]).resolve()
        unit["model"] = os.path.relpath(model, out.resolve().parent)
    spec = new.spec
    what = []
    if "friction" in params and spec.stand is not None:
        stand = doc.setdefault("stand", {})
        stand["viscous_nms_rad"] = round(spec.stand.viscous_nms_rad, 6)
        stand["coulomb_nm"] = round(spec.stand.coulomb_nm, 6)
        what.append("stand friction")
    if "inertia" in params:
        doc["inertia_kgm2"] = {k: round(v, 6) for k, v in
                               spec.inertia_kgm2.model_dump().items()}
        what.append(f"inertia (x{values['inertia_scale']:.4f})")
    if "lag" in params:
        if spec.motor_lag is None:
            raise ValueError("a lag calibration writes the motor lag it fitted: none is set")
        doc["motor_lag"] = {"rise_s": round(spec.motor_lag.rise_s, 5),
                            "fall_s": round(spec.motor_lag.fall_s, 5)}
        what.append("motor lag")
    if "noise" in params:
        sensors = doc.setdefault("sensors", {}) or {}
        doc["sensors"] = sensors
        noise = sensors.setdefault("noise", {}) or {}
        sensors["noise"] = noise
        noise["attitude_rad"] = float(f"{spec.sensors.noise.attitude_rad:.4g}")
        noise["rate_rad_s"] = float(f"{spec.sensors.noise.rate_rad_s:.4g}")
        what.append("sensor noise")
    end = replay.t0_s + len(replay.time) / new.spec.loop_rate_hz
    text = (f"# {doc.get('name', 'vehicle')}: {src.name} calibrated by rotortune verify "
            f"--calibrate {','.join(params)}\n"
            f"# calibrated: {', '.join(what) or 'nothing'}; from the log {replay.source.name} "
            f"({replay.t0_s:.3f}-{end:.3f} s, {replay.plant} plant)\n"
            f"# log sha256: {replay.sha256}\n" + yaml.safe_dump(doc, sort_keys=False))
    return write_vehicle_text(out, text)
