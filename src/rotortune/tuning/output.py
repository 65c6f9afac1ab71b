"""What a tuning leaves behind: the gains file with its provenance, and the tuning report.

The gains file is a vehicle-file ``controller:`` section plus ``provenance:`` (hashes of the
vehicle and model files, seed, budget, robust set, scenarios, costs, margins, version, time),
so a gains file always says what it was tuned for. The report folder holds, per stage, the
reference against the tuned response with the squared error below (PNG) and its trajectory
CSV, the optimiser's cost history, and ``tuning.json`` with every number.
"""
from __future__ import annotations

import hashlib
import json
import re
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import yaml

from rotortune._version import __version__
from rotortune.airframe.vehicle import Controller, Vehicle
from rotortune.control.layout import G_I, G_P, LOOPS, N_GAIN
from rotortune.control.structures import AP_LOOPS, PX4_LOOPS, firmware_gains
from rotortune.core.errors import InputError
from rotortune.core.files import staged_folder, write_text_atomic
from rotortune.core.firmware_params import check, check_names
from rotortune.core.yamlfile import validate
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.figures import history_figure
from rotortune.sim.run import simulate
from rotortune.tuning.margins import REQUIRED_GM_DB, REQUIRED_PM_DEG, corners
from rotortune.tuning.procedure import TuneResult, axis_stages, merged_stage
from rotortune.tuning.robust import robust_set


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items() if k != "trajectory"}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def _loop_gains(controller: Controller, loop: str) -> dict | None:
    """One loop's gains: its cascade section, or its firmware parameters by name."""
    if controller.structure == "cascade":
        section = getattr(controller, loop)
        return None if section is None else section.model_dump(exclude_none=True)

    names = (PX4_LOOPS if controller.structure == "px4" else AP_LOOPS)[loop].values()
    params = controller.params or {}
    return {n: params[n] for n in names if n in params}


def integrator_ratios(g, structure: str) -> dict[str, dict]:
    """Each loop's inner I/P (1/s) in gains vector `g`, beside the firmware default's (PX4's
    for the cascade, whose law is PX4's): how much steady disturbance the tuning rejects.

    Examples
    --------
    >>> from rotortune.control.structures import firmware_gains
    >>> r = integrator_ratios(firmware_gains("px4", {}), "px4")  # PX4's defaults themselves
    >>> round(r["roll"]["i_over_p"], 3), round(r["roll"]["default"], 3), r["roll"]["default_of"]
    (1.333, 1.333, 'px4')
    """

    of = "px4" if structure == "cascade" else structure
    default = firmware_gains(of, {})
    out = {}
    for k, loop in enumerate(LOOPS):
        b = k * N_GAIN

        def ratio(v, b=b):
            return float(v[b + G_I] / v[b + G_P]) if v[b + G_P] > 0 else None

        out[loop] = {"i_over_p": ratio(g), "default": ratio(default), "default_of": of}
    return out


def margin_requirements(result: TuneResult) -> dict:
    """What every loop's margins are held to and over which plant corners: GM, PM and the
    delay margin required (`tuning.margins`), each loop's worst over the robust set's corners
    at full, mid and empty battery (each margin's own corner is in its ``corners``).

    Examples
    --------
    >>> r = TuneResult(gains=None, start=None, controller=None, robust=["nominal"])
    >>> req = margin_requirements(r)
    >>> req["gain_margin_db"], req["phase_margin_deg"], req["delay_margin_s"]
    (6.0, 45.0, None)
    >>> req["corners"]
    ['nominal, full battery', 'nominal, mid battery', 'nominal, empty battery']
    """

    delay = next((m[part]["delay_margin_required_s"] for m in result.margins.values()
                  for part in ("inner", "outer") if m and m.get(part)), None)
    rotor = tuple(result.robust_ranges.get("rotor_scale", (1.0, 1.0)))  # as it was tuned
    perts = [p for p in robust_set(rotor=rotor) if p.name in result.robust]
    return {"gain_margin_db": REQUIRED_GM_DB, "phase_margin_deg": REQUIRED_PM_DEG,
            "delay_margin_s": delay, "corners": [c.name for c in corners(perts)]}


def summary(result: TuneResult) -> dict:
    """Plain, JSON-ready summary: per loop gains, cost, margins, stability and integrator
    ratio (`integrator_ratios`); stages."""
    loops = {}
    ratios = integrator_ratios(result.gains, result.controller.structure)
    for loop in ("roll", "pitch", "yaw", "vertical"):
        stages = [s for s in result.stages if s.name.startswith(loop + ".")]
        loops[loop] = {"gains": _loop_gains(result.controller, loop),
                       "margins": result.margins.get(loop),
                       "cost": stages[-1].cost if stages else None,
                       "stable": all(s.stable_everywhere for s in stages) if stages else None,
                       "integrator": ratios[loop]}
    return _clean({
        "structure": result.controller.structure, "loops": loops,
        "stages": [{"name": s.name, "scenario": s.scenario, "parameters": s.params,
                    "cost_start": s.cost_start, "cost": s.cost, "ise_start": s.ise_start,
                    "ise": s.ise, "stable_everywhere": s.stable_everywhere,
                    "unstable_on": s.unstable_variations, "evaluations": s.evaluations,
                    "seconds": s.seconds, "margins_recovered": s.margins_recovered}
                   for s in result.stages],
        "comparison": result.comparison, "margin_requirements": margin_requirements(result),
        "idle": result.idle,
        "stand": result.stand, "robust_set": result.robust,
        "robust_ranges": result.robust_ranges, "notes": result.notes,
        "wall_s": result.seconds})


def write_gains(result: TuneResult, vehicle: Vehicle, path: str | Path, *, seed: int,
                budget: int, robust: str) -> Path:
    """The gains file: ``controller:`` (paste into a vehicle file) and ``provenance:``."""
    models = {u.spec.model: _sha256(vehicle.path.parent / u.spec.model) for u in vehicle.units}
    doc = {
        "controller": result.controller.model_dump(exclude_none=True),
        "provenance": _clean({
            "rotortune": __version__,
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "vehicle": {"name": vehicle.name, "file": str(vehicle.path),
                        "sha256": _sha256(vehicle.path)},
            "models": models, "seed": seed, "budget": budget, "robust": robust,
            "robust_set": result.robust, "robust_ranges": result.robust_ranges,
            "stages": {s.name: {"scenario": s.scenario, "cost": s.cost, "ise": s.ise,
                                "stable_everywhere": s.stable_everywhere} for s in result.stages},
            "margins": result.margins, "margin_requirements": margin_requirements(result),
            "notes": result.notes, "wall_s": result.seconds}),
    }
    text = ("# rotortune tuning result: the controller section can be pasted into the vehicle "
            "file\n" + yaml.safe_dump(doc, sort_keys=False))
    return write_text_atomic(path, text)


def write_report(result: TuneResult, vehicle: Vehicle, folder: str | Path) -> list[Path]:
    """Figures of every stage (tuned gains, nominal plant) with its trajectory CSV (what
    the HTML report draws), the cost history and ``tuning.json``.

    All of them are written into a temporary sibling folder and moved into `folder` only
    once every one is whole: a failure midway (a full disk) leaves none of the new files
    there (the previous complete report, if any, untouched).
    """

    folder = Path(folder)
    names: list[str] = []
    traces: dict[str, dict] = {}
    g = result.gains
    with staged_folder(folder) as part:
        for s in result.stages:
            if s.name == "merged":
                stage = merged_stage(g, vehicle=vehicle)
            else:
                loop, piece = s.name.split(".")
                stage = axis_stages(vehicle, loop, g)[0 if piece in ("rate", "velocity") else 1]
            plant = "full" if stage.plant == "full" else "axis"
            axis = None if plant == "full" else stage.plant
            tr = simulate(vehicle, stage.scenario, g, plant=plant, axis=axis, seed=0,
                          options=SimOptions(inner_only=stage.inner_only,
                                             noise_scale=stage.noise_scale))
            stem = f"stage-{s.name.replace('.', '-')}"
            tr.plot(part / f"{stem}.png")
            traces[s.name] = _trace(tr, tr.to_csv(part / f"{stem}.csv").name, vehicle)
            names += [f"{stem}.png", f"{stem}.csv"]
        if result.stand is not None:
            tr = result.stand["trajectory"]
            tr.plot(part / "stage-stand.png")
            traces["stand"] = _trace(tr, tr.to_csv(part / "stage-stand.csv").name, vehicle)
            names += ["stage-stand.png", "stage-stand.csv"]
        names.append(history_figure({s.name: s.history for s in result.stages},
                                    part / "cost-history.png").name)
        doc = {**summary(result), "traces": traces}
        names.append(write_text_atomic(part / "tuning.json",
                                       json.dumps(doc, indent=1) + "\n").name)
    return [folder / n for n in names]


def _trace(tr, csv: str, vehicle: Vehicle) -> dict:
    """What the report's chart of a stage's trajectory CSV needs beside the CSV (the
    ``traces`` of ``tuning.json``): the axes drawn, whether they are the inner loop's rates,
    the idle line under the duties."""
    return {"csv": csv, "plant": tr.plant, "axes": list(tr.axes()),
            "inner_only": bool(tr.inner_only), "idle_duty": float(min(vehicle.idle_duty))}


_SET = re.compile(r"^(roll|pitch|yaw|vertical)\.(angle|rate|altitude|velocity)\."
                  r"(p|i|d|ff|d_cutoff_hz|i_limit|output_limit)=(.+)$")


def apply_overrides(controller: Controller | None, overrides: list[str]) -> Controller:
    """A controller with ``loop.part.gain=value`` overrides (e.g. ``roll.rate.p=0.12``), or
    for a firmware structure ``NAME=value`` parameter overrides (``MC_ROLLRATE_P=0.12``).

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> stock = load_vehicle("kruk").spec.controller
    >>> tuned = apply_overrides(stock, ["roll.rate.p=0.12"])
    >>> tuned.roll.rate.p, stock.roll.rate.p  # a new controller; the vehicle's is unchanged
    (0.12, 4.0)
    >>> apply_overrides(Controller(structure="px4", params={}), ["mc_rollrate_p=0.2"]).params
    {'MC_ROLLRATE_P': 0.2}
    >>> apply_overrides(stock, ["roll.altitude.p=1"])
    Traceback (most recent call last):
    ...
    rotortune.core.errors.InputError: parameter 'overrides': ...: roll has parts angle, rate
    """
    doc = {} if controller is None else controller.model_dump(exclude_none=True)
    if controller is not None and controller.structure != "cascade":
        return _set_params(controller, overrides)
    for item in overrides:
        m = _SET.match(item.strip())
        if not m:
            raise InputError(f"'{item}' is not LOOP.PART.GAIN=VALUE (e.g. roll.rate.p=0.12; "
                             "loops roll, pitch, yaw, vertical; parts angle/rate or "
                             "altitude/velocity)", parameter="overrides")
        loop, part, gain, value = m.groups()
        if (loop == "vertical") != (part in ("altitude", "velocity")):
            raise InputError(f"'{item}': {loop} has parts "
                             f"{'altitude, velocity' if loop == 'vertical' else 'angle, rate'}",
                             parameter="overrides")
        try:
            number = float(value)
        except ValueError:
            raise InputError(f"'{value}' is not a number",
                             parameter="overrides", field=f"{loop}.{part}.{gain}") from None
        doc.setdefault(loop, {}).setdefault(part, {})[gain] = number

    return validate(Controller, doc, parameter="overrides")


def _set_params(controller: Controller, overrides: list[str]) -> Controller:
    """``NAME=value`` firmware parameter overrides: each name must be one of the firmware's
    (a misspelt one would be ignored: the default would fly), each value a finite number."""

    params = dict(controller.params or {})
    given = []
    for item in overrides:
        name, sep, value = item.strip().partition("=")
        if not sep or not name.strip():
            raise InputError(f"'{item}' is not NAME=VALUE", parameter="overrides")
        name = name.strip().upper()
        try:
            params[name] = float(value)
        except ValueError:
            raise InputError(f"'{item}' is not NAME=VALUE with a number (e.g. "
                             "MC_ROLLRATE_P=0.12)", parameter="overrides") from None
        given.append(name)
    check_names(controller.structure, given, parameter="overrides")
    params, _ = check(controller.structure, params, parameter="overrides")
    return Controller(structure=controller.structure, params=params)
