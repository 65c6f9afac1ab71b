"""``rotortune sweep`` as a library call: every variant of a sweep file tuned (the full
procedure) and checked, ranked; an interrupted sweep resumes where it stopped.

The folder gets, per variant, ``VARIANT/vehicle.yaml`` (the variant's vehicle file),
``VARIANT/gains.yaml`` with its tuning report ``VARIANT/tuning/`` and its check
``VARIANT/check/``; then ``sweep.json`` (the ranked table with every variant's gains) and
``run.json``. The manifest records each variant's tuning and check as a step: a rerun into
the same folder reuses every step whose inputs (the variant's vehicle and model files, its
gains) and outputs are unchanged, so a sweep stopped by Ctrl-C or a crash goes on from the
step it was in.

Examples
--------
A variant's tuning reports as its step of the sweep:

>>> seen = []
>>> report = _within(lambda *a: seen.append(a), 3, 7, "prop-16in")
>>> report(1, 2, "roll.rate: generation 1")
>>> seen
[(3, 7, 'prop-16in: roll.rate: generation 1')]
"""
from __future__ import annotations

import json
from contextlib import ExitStack
from pathlib import Path

from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.sweep import design_numbers, load_sweep, rank, variant_row, write_variant
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.runs import Run, vehicle_inputs
from rotortune.pipeline.check import check_to_folder
from rotortune.pipeline.progress import Progress, quiet
from rotortune.pipeline.tuning import tune_to_folder


def _within(progress: Progress, step: int, total: int, name: str) -> Progress:
    """A step's own progress reported as step `step` of the sweep, prefixed with `name`."""
    def report(_step: int, _total: int, message: str) -> None:
        progress(step, total, f"{name}: {message}")

    return report


def sweep_to_folder(sweep_file: str | Path, *, out: str | Path | None = None,
                    scheduler: str | None = None, workers: int | None = None,
                    budget: int | None = None, samples: int | None = None,
                    progress: Progress | None = None, executor=None) -> dict:
    """Tune and check every variant of a sweep file; write and rank them.

    Parameters
    ----------
    sweep_file : path
        The sweep file (`rotortune.campaign.sweep`).
    out : path, optional
        The folder [default: ``runs/sweep-<name>``].
    scheduler, workers
        Where the checks run (`rotortune.pipeline.check.check_to_folder`); one cluster
        serves the whole sweep.
    budget, samples : int, optional
        Override the file's tuning budget and check samples (a quick look).
    progress : callable, optional
        ``progress(step, total, message)``: two steps a variant (tune, check), one to rank.
    executor : concurrent.futures.Executor, optional
        Run the checks' chunks here.

    Returns
    -------
    dict
        ``name``, ``vehicle``, ``folder``, ``ranking`` (rows best first: rank, variant,
        stable_fraction_lower_95, margins, tracking, hover duty, thrust-to-weight, hover
        current, gains), ``reused`` (the steps taken from a previous run).
    """

    sweep = load_sweep(sweep_file)
    spec = sweep.spec
    if budget is not None and budget < 0:
        raise InputError("expected 0 or more generations", parameter="budget")
    if samples is not None and samples < 1:
        raise InputError("expected at least 1 sample", parameter="samples")
    budget = spec.tune.budget if budget is None else budget
    samples = spec.check.samples if samples is None else samples
    out = Path(out) if out is not None else Path("runs") / f"sweep-{spec.name}"
    progress = progress or quiet
    total = 2 * len(spec.variants) + 1
    run = Run(out, "sweep", {"sweep": sweep.path, "budget": budget, "samples": samples,
                             "scheduler": scheduler, "workers": workers},
              [sweep.path, sweep.vehicle_path])
    rows, reused = [], []
    with run, ExitStack() as stack:
        def checks_executor():
            nonlocal executor
            if executor is None and not (workers == 0 and scheduler is None):
                from rotortune.campaign.cluster import dask_executor  # deferred: Dask

                executor = stack.enter_context(dask_executor(scheduler, workers))
            return executor

        for k, v in enumerate(spec.variants):
            folder = out / v.name
            vfile = folder / "vehicle.yaml"
            folder.mkdir(parents=True, exist_ok=True)
            write_variant(sweep, v, vfile)  # the same text again: its steps stay reusable
            vehicle = load_vehicle(vfile)
            inputs = vehicle_inputs(vehicle)
            gains = folder / "gains.yaml"
            step = f"{v.name}: tune"
            rec = run.step_done(step, inputs)
            if rec is not None:
                run.reuse(step, rec)
                reused.append(step)
                tuning = rec["summary"]
            else:
                progress(2 * k + 1, total, f"{v.name}: tuning")
                s = tune_to_folder(vfile, out=gains, report=folder / "tuning", budget=budget,
                                   seed=spec.tune.seed, robust=spec.tune.robust,
                                   structure=spec.tune.structure,
                                   progress=_within(progress, 2 * k + 1, total, v.name))
                tuning = {"loops": s["loops"], "wall_s": s.get("wall_s")}
                run.step(step, inputs=inputs, outputs=[gains], summary=tuning)
            step = f"{v.name}: check"
            check_json = folder / "check" / "check.json"
            rec = run.step_done(step, [*inputs, gains])
            if rec is not None:
                run.reuse(step, rec)
                reused.append(step)
                cert = json.loads(check_json.read_text(encoding="utf-8"))
            else:
                progress(2 * k + 2, total, f"{v.name}: checking")
                cert = check_to_folder(
                    vfile, gains, samples=samples, scenario=spec.check.scenario,
                    seed=spec.check.seed, margins=spec.check.margins, out=folder / "check",
                    workers=workers, scheduler=scheduler, executor=checks_executor(),
                    progress=_within(progress, 2 * k + 2, total, f"{v.name}: check"))
                run.step(step, inputs=[*inputs, gains], outputs=[check_json],
                         summary={key: cert[key] for key in (
                             "samples", "stable", "stable_fraction_lower_95")})
            rows.append(variant_row(v.name, design_numbers(vehicle), tuning, cert))
        progress(total, total, "ranking")
        ranked = rank(rows)
        result = {"name": spec.name, "description": spec.description,
                  "vehicle": str(sweep.vehicle_path), "folder": str(out), "budget": budget,
                  "samples": samples, "scenario": spec.check.scenario, "ranking": ranked,
                  "reused": reused}
        text = json.dumps(result, indent=1, allow_nan=False, default=str) + "\n"
        run.step("ranking", outputs=[write_text_atomic(out / "sweep.json", text)])
    run.finish({"ranking": [{"rank": r["rank"], "variant": r["variant"],
                             "stable_fraction_lower_95": r["stable_fraction_lower_95"]}
                            for r in ranked]})
    return result


__all__ = ["sweep_to_folder"]
