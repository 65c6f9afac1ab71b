"""Calibration of a rig flying its own controller on one or several recordings together, and
the frozen prediction of further recordings.

Least squares (scipy's trust-region reflective) on the angle of every recording, each
divided by its noise level and by the square root of its length so that each recording
weighs alike; the runs are noise-free, the noise level is then measured from the residual.
Every fitted parameter is reported with its bounds, a flag when it ends on one, and a
standard deviation from the Jacobian at the optimum (``(J^T J)^-1`` scaled by the residual
variance); a parameter whose deviation exceeds its value, or a singular ``J^T J``, is
reported unidentifiable.

Examples
--------
The plant parameters a calibration starts from, as the bundled EFREI bench file has them:

>>> from rotortune.airframe.vehicle import load_vehicle
>>> v = plant_values(load_vehicle("efrei-1dof"))
>>> v["viscous_nms_rad"], v["rise_s"], v["thrust_scale"]
(0.005, 0.08, 1.0)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.airframe.vehicle import (
    Vehicle,
    load_vehicle,
    resolve_vehicle_path,
    write_vehicle_text,
)
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.verify.calibrate import hf_noise_sd, jacobian_sd
from rotortune.verify.compare import Comparison, compare, json_number
from rotortune.verify.rig import RigReplay

#: what a rig calibration fits
RIG_PARAMS = ("noise", "friction", "inertia", "lag", "thrust")
_BIG = 10.0


@dataclass(frozen=True)
class FittedParameter:
    """One fitted value with its search range, whether it ended on a bound and its
    standard deviation from the Jacobian (nan when unidentifiable)."""

    name: str
    value: float
    start: float
    lower: float
    upper: float
    sd: float
    on_bound: bool
    identifiable: bool

    def to_dict(self) -> dict:
        return {"value": json_number(self.value, 8), "start": json_number(self.start, 8),
                "bounds": [json_number(self.lower, 8), json_number(self.upper, 8)],
                "sd": json_number(self.sd, 8), "on_bound": self.on_bound,
                "identifiable": self.identifiable}


@dataclass(frozen=True)
class RigCalibration:
    """A rig calibration: the fitted values, the comparisons before and after on each
    recording it was fitted on (in-sample), and the notes."""

    values: dict
    fitted: tuple
    before: tuple
    after: tuple
    cost_before: float
    cost_after: float
    evaluations: int
    params: tuple
    notes: tuple = field(default_factory=tuple)
    path: Path | None = None
    wall_s: float = math.nan

    @property
    def warnings(self) -> tuple:
        """A line per parameter on a bound or unidentifiable."""
        out = []
        for p in self.fitted:
            if p.on_bound:
                out.append(f"{p.name} ended on its bound ({p.value:.4g} in [{p.lower:.4g}, "
                           f"{p.upper:.4g}]): the recordings do not pin it down, or it lies "
                           "outside the range")
            if not p.identifiable:
                out.append(f"{p.name} is not identifiable from these recordings (sd "
                           f"{p.sd:.3g} against {p.value:.3g})")
        return tuple(out)

    def to_dict(self) -> dict:
        """JSON-ready; ``before``/``after`` are the first recording's axes (as a single-log
        calibration has them), ``logs`` every recording's."""
        return {"params": list(self.params), "in_sample": True,
                "values": {k: json_number(v, 8) for k, v in self.values.items()},
                "nominal": {p.name: json_number(p.start, 8) for p in self.fitted},
                "bounds": {p.name: [json_number(p.lower, 8), json_number(p.upper, 8)]
                           for p in self.fitted},
                "on_bound": [p.name for p in self.fitted if p.on_bound],
                "fitted": {p.name: p.to_dict() for p in self.fitted},
                "cost_before": json_number(self.cost_before),
                "cost_after": json_number(self.cost_after),
                "before": self.before[0].to_dict()["axes"],
                "after": self.after[0].to_dict()["axes"],
                "logs": [{"log": b.label.rpartition(" against ")[2],
                          "before": b.to_dict()["axes"], "after": a.to_dict()["axes"]}
                         for b, a in zip(self.before, self.after)],
                "evaluations": self.evaluations, "wall_s": json_number(self.wall_s, 2),
                "warnings": list(self.warnings),
                "vehicle_file": None if self.path is None else str(self.path),
                "notes": list(self.notes)}


def plant_values(vehicle: Vehicle) -> dict:
    """The plant parameters a rig calibration changes, as the vehicle file has them."""
    spec = vehicle.spec
    st = spec.stand
    lag = spec.motor_lag
    return {"viscous_nms_rad": st.viscous_nms_rad if st else 0.0,
            "coulomb_nm": st.coulomb_nm if st else 0.0, "inertia_scale": 1.0,
            "rise_s": lag.rise_s if lag else math.nan, "fall_s": lag.fall_s if lag else math.nan,
            "thrust_scale": 1.0, "attitude_rad": spec.sensors.noise.attitude_rad,
            "rate_rad_s": spec.sensors.noise.rate_rad_s}


def rig_comparison(rr: RigReplay, values: dict, label: str) -> Comparison:
    """The replay's noise-free response with `values` against its recording."""
    rec, _, steps, stable = rr.simulate(values)
    rp = rr.replay
    a = rp.axes[0]
    return compare(rp.time, rp.setpoint, rp.measured, {a: rec[:steps, 0]}, stable=stable,
                   notes=rp.notes + rr.notes,
                   label=f"{rr.vehicle.name} ({label}) against {rp.source.name}")


def calibrate_rig(replays: list[RigReplay], params=RIG_PARAMS, *,
                  max_evaluations: int = 1000) -> RigCalibration:
    """Fit the stand's friction, the inertia scale, the motor lag and the thrust scale of a
    rig's vehicle to one or several recordings at once (all `replays` share the vehicle).

    Raises
    ------
    InputError
        For an unknown parameter or no recordings.
    """
    import time

    from scipy.optimize import least_squares

    began = time.perf_counter()
    params = tuple(params)
    bad = [p for p in params if p not in RIG_PARAMS]
    if bad or not replays:
        raise InputError(f"unknown calibration parameter(s) {', '.join(bad) or '(none)'} "
                         f"(choose from {', '.join(RIG_PARAMS)})" if bad else
                         "no recording to calibrate on", parameter="calibrate")
    vehicle = replays[0].vehicle
    nominal = plant_values(vehicle)
    notes = []
    stand = vehicle.spec.stand
    if stand is None:  # rig_replay has refused a vehicle without one
        raise InputError("a rig calibration needs the vehicle's stand section",
                         file=vehicle.path, field="stand")
    torque = vehicle.mass_kg * 9.80665 * max(0.05, float(np.linalg.norm(stand.pivot_offset_m)))
    names, x0, lo, hi = [], [], [], []

    def add(name, start, a, b):
        names.append(name)
        x0.append(min(max(start, a), b))
        lo.append(a)
        hi.append(b)

    if "friction" in params:
        add("viscous_nms_rad", nominal["viscous_nms_rad"], 0.0, torque)
        add("coulomb_nm", nominal["coulomb_nm"], 0.0, 0.5 * torque)
    if "inertia" in params:
        add("inertia_scale", 1.0, 0.2, 5.0)
    if "lag" in params:
        for nm in ("rise_s", "fall_s"):
            v = nominal[nm]
            if not math.isfinite(v):
                v = 0.05
                notes.append(f"the vehicle file has no motor_lag: {nm} starts at 0.05 s")
            add(nm, v, 1e-3, 1.0)
    if "thrust" in params:
        add("thrust_scale", 1.0, 0.2, 5.0)
    x0a, loa, hia = np.asarray(x0, float), np.asarray(lo, float), np.asarray(hi, float)
    scale = np.maximum(np.abs(x0a), np.where(np.asarray(names).astype(str) == "coulomb_nm",
                                             0.01 * torque, 0.01)) if names else np.ones(0)
    channels = []
    for rr in replays:
        y = rr.replay.measured[rr.replay.axes[0]]
        channels.append((rr, y, max(hf_noise_sd(y), 1e-5)))

    def values_of(x) -> dict:
        v = dict(nominal)
        v.update(dict(zip(names, (float(t) for t in x))))
        return v

    def residual(x):
        out = []
        for rr, y, sd in channels:
            rec, _, steps, _ = rr.simulate({**values_of(x), "unlimited": True})
            e = (y - rec[:, 0]) / sd
            e[steps:] = _BIG
            out.append(e / math.sqrt(len(y)))
        return np.concatenate(out)

    r0 = residual(x0a)
    cost_before = float(np.sum(r0 ** 2))
    values = values_of(x0a)
    fitted: list[FittedParameter] = []
    cost_after = cost_before
    if names:
        # several starts: the file's plant, and more damped and weaker ones (an undamped
        # start may swing the stand over its top, far from the recording's basin)
        starts = [x0a]
        for visc, thrust in ((0.1, 1.0), (0.5, 1.0), (0.1, 0.5), (0.5, 0.5)):
            x = x0a.copy()
            if "viscous_nms_rad" in names:
                x[names.index("viscous_nms_rad")] = visc * torque
            if "thrust_scale" in names:
                x[names.index("thrust_scale")] = thrust
            if not any(np.array_equal(x, y) for y in starts):
                starts.append(np.clip(x, loa, hia))
        best = None
        for x_start in starts:
            res = least_squares(residual, x_start, bounds=(loa, hia), x_scale=scale,
                                diff_step=1e-3, max_nfev=max_evaluations // len(starts),
                                xtol=1e-6, ftol=1e-8)
            if best is None or res.cost < best.cost:
                best = res
        assert best is not None
        if not best.success:
            notes.append(f"least squares stopped: {best.message}")
        values = values_of(best.x)
        cost_after = float(np.sum(best.fun ** 2))
        sd = jacobian_sd(best.jac, best.fun)
        for j, nm in enumerate(names):
            v, a, b = float(best.x[j]), float(loa[j]), float(hia[j])
            tol = 1e-4 * (b - a)  # within a ten-thousandth of the range: on the bound
            on = v <= a + tol or v >= b - tol
            ident = math.isfinite(sd[j]) and sd[j] < max(abs(v), 1e-9)
            fitted.append(FittedParameter(nm, v, float(x0a[j]), a, b, float(sd[j]), bool(on),
                                          bool(ident)))
    if "noise" in params:
        att = []
        for rr, y, _ in channels:
            rec, _, steps, _ = rr.simulate(values)
            att.append(hf_noise_sd(y[:steps] - rec[:steps, 0]))
        noise_scale = stand.noise_scale if stand.noise_scale > 0 else 1.0
        values["attitude_rad"] = float(np.mean(att)) / noise_scale
        notes.append("rate noise kept (the recordings have no rate)")
    before = tuple(rig_comparison(rr, nominal, "nominal") for rr in replays)
    after = tuple(rig_comparison(rr, values, "calibrated") for rr in replays)
    evaluations = sum(rr.counter[0] for rr in replays)
    return RigCalibration(values, tuple(fitted), before, after, cost_before, cost_after,
                          evaluations, params, tuple(notes),
                          wall_s=time.perf_counter() - began)


def write_rig_calibrated(vehicle: Vehicle, cal: RigCalibration, replays: list[RigReplay],
                         out) -> Path:
    """Write ``<name>.calibrated.yaml`` at `out`: the vehicle file's document with the
    calibrated stand friction, inertia, motor lag and noise, and (``thrust``) each unit's
    model scaled into a copy beside it (``<model>.thrust-x<scale>.json``: thrust and torque
    coefficients of a polynomial model times the scale); a header names every recording and
    its sha256. Validated by loading before it is renamed into place; never the source."""
    import json
    import os

    import yaml

    src = resolve_vehicle_path(vehicle.path)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.resolve() == src.resolve():
        raise InputError("will not overwrite the vehicle file with its calibration: give "
                         "another output path", file=out)
    doc = yaml.safe_load(src.read_text(encoding="utf-8"))
    v = cal.values
    k = v["thrust_scale"]
    for unit in doc["units"]:
        model = (src.parent / unit["model"]).resolve()
        if "thrust" in cal.params and k != 1.0:
            mdoc = json.loads(model.read_text(encoding="utf-8"))
            coeffs = mdoc.get("parameters", {}).get("coefficients")
            if mdoc.get("family") != "polynomial" or not isinstance(coeffs, dict):
                raise InputError("a thrust calibration writes a scaled copy of a polynomial "
                                 "unit model; this one is not", file=model)
            for name in ("thrust_n", "torque_nm"):
                if name in coeffs:
                    coeffs[name] = (np.asarray(coeffs[name], float) * k).tolist()
            mdoc["report"] = {"scaled_from": model.name, "thrust_scale": round(k, 6)}
            model = out.resolve().parent / f"{model.stem}.thrust-x{k:.4f}.json"
            write_text_atomic(model, json.dumps(mdoc, indent=1) + "\n")
        unit["model"] = os.path.relpath(model, out.resolve().parent)
    what = []
    if "friction" in cal.params:
        doc["stand"]["viscous_nms_rad"] = round(v["viscous_nms_rad"], 6)
        doc["stand"]["coulomb_nm"] = round(v["coulomb_nm"], 6)
        what.append("stand friction")
    if "inertia" in cal.params:
        doc["inertia_kgm2"] = {f: round(x * v["inertia_scale"], 8) for f, x in
                               vehicle.spec.inertia_kgm2.model_dump().items()}
        what.append(f"inertia (x{v['inertia_scale']:.4f})")
    if "lag" in cal.params:
        doc["motor_lag"] = {"rise_s": round(v["rise_s"], 5), "fall_s": round(v["fall_s"], 5)}
        what.append("motor lag")
    if "thrust" in cal.params:
        what.append(f"thrust and torque (x{k:.4f})")
    if "noise" in cal.params:
        sensors = doc.setdefault("sensors", {}) or {}
        doc["sensors"] = sensors
        noise = sensors.setdefault("noise", {}) or {}
        sensors["noise"] = noise
        noise["attitude_rad"] = float(f"{v['attitude_rad']:.4g}")
        what.append("sensor noise")
    logs = "".join(f"# log {rr.replay.source.name} sha256 {rr.replay.sha256}\n" for rr in replays)
    text = (f"# {doc.get('name', 'vehicle')}: {src.name} calibrated by rotortune verify "
            f"--calibrate {','.join(cal.params)} (closed loop with its own controller)\n"
            f"# calibrated: {', '.join(what) or 'nothing'}; in-sample on {len(replays)} "
            "recording(s):\n" + logs + "".join(f"# WARNING {w}\n" for w in cal.warnings)
            + yaml.safe_dump(doc, sort_keys=False))
    path = write_vehicle_text(out, text)
    load_vehicle(path)
    return path


__all__ = ["RIG_PARAMS", "FittedParameter", "RigCalibration", "calibrate_rig",
           "plant_values", "rig_comparison", "write_rig_calibrated"]
