"""``rotortune tune`` as a library call: tune, write the gains file and the report folder.

The report folder gets a figure per stage, the cost history, ``tuning.json`` and ``run.json``;
the summary is what ``rotortune tune --json`` prints.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Literal, cast

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control.gains import load_gains
from rotortune.core.errors import InputError
from rotortune.core.runs import Run, vehicle_inputs
from rotortune.pipeline.progress import Progress, quiet, tuning_progress
from rotortune.tuning.output import apply_overrides, summary, write_gains, write_report
from rotortune.tuning.procedure import tune

LOOPS = ("roll", "pitch", "yaw", "vertical")
STRUCTURES = ("cascade", "px4", "ardupilot")
Structure = Literal["cascade", "px4", "ardupilot"]


def starting_controller(vehicle, gains: str | Path | None, overrides: Sequence[str],
                        structure: str | None):
    """The gains a tuning starts from: a gains file or the vehicle file's, with ``--set``
    overrides; None to start from the vehicle file's gains as they are.

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> kruk = load_vehicle("kruk")
    >>> print(starting_controller(kruk, None, [], None))
    None
    >>> ctl = starting_controller(kruk, None, ["roll.rate.p=0.12"], None)
    >>> ctl.structure, ctl.roll.rate.p, ctl.roll.rate.d
    ('cascade', 0.12, 0.08)
    >>> starting_controller(kruk, None, ["MC_ROLLRATE_P=0.2"], "px4").params
    {'MC_ROLLRATE_P': 0.2}
    """

    if gains is None and not overrides:
        return None
    ctl = load_gains(gains) if gains is not None else vehicle.spec.controller
    if ctl is None or (structure and ctl.structure != structure):
        ctl = Controller(structure=cast(Structure, structure or "cascade"),
                         params={} if structure not in (None, "cascade") else None)
    return apply_overrides(ctl, list(overrides))


def tune_to_folder(vehicle: str | Path, *, out: str | Path = "gains.yaml",
                   report: str | Path | None = None, stage: str = "all",
                   loops: Sequence[str] = LOOPS, budget: int = 8, seed: int = 0,
                   robust: str = "cautious", quantile: float = 1.0,
                   gains: str | Path | None = None, overrides: Sequence[str] = (),
                   structure: str | None = None, progress: Progress | None = None) -> dict:
    """Tune a vehicle's gains; write the gains file and the tuning report folder.

    Parameters
    ----------
    vehicle : str or Path
        A vehicle file or a bundled name.
    out : str or Path
        The gains file to write.
    report : str or Path, optional
        Folder for the tuning report [default: ``<out>-report/`` beside `out`].
    stage, loops, budget, seed, robust, quantile, structure
        As `rotortune.tuning.procedure.tune`.
    gains : path, optional
        Start from these gains instead of the vehicle file's.
    overrides : sequence of str
        Starting gains to set, ``roll.rate.p=0.12`` or a firmware parameter
        ``MC_ROLLRATE_P=0.12``.
    progress : callable, optional
        ``progress(step, total, message)``: step 1 (tuning) reports each generation of the
        search, step 2 writes the report.

    Returns
    -------
    dict
        `rotortune.tuning.output.summary` of the result, with ``out`` and ``report``.
    """

    if robust not in ("cautious", "nominal"):
        raise InputError("expected cautious or nominal", parameter="robust")
    loops = tuple(loops)
    for lp in loops:
        if lp not in LOOPS:
            raise InputError(f"unknown loop '{lp}' (roll, pitch, yaw, vertical)",
                             parameter="loops")
    if structure not in (None, *STRUCTURES):
        raise InputError("expected cascade, px4 or ardupilot", parameter="structure")
    progress = progress or quiet
    out = Path(out)
    v = load_vehicle(vehicle)
    start = starting_controller(v, gains, overrides, structure)
    progress(1, 2, "tuning")
    result = tune(v, stages=stage, loops=loops, budget=budget, seed=seed, robust=robust,
                  start=start, quantile=quantile, structure=structure,
                  progress=tuning_progress(progress, 1, 2))
    folder = Path(report) if report is not None else out.with_name(out.stem + "-report")
    run = Run(folder, "tune", {"vehicle": vehicle, "stage": stage, "axis": list(loops),
                               "budget": budget, "seed": seed, "robust": robust,
                               "quantile": quantile, "gains": gains, "set": list(overrides),
                               "out": out},
              vehicle_inputs(v) + ([gains] if gains is not None else []))
    with run:
        run.step("gains", outputs=[write_gains(result, v, out, seed=seed, budget=budget,
                                               robust=robust)])
        progress(2, 2, "writing the tuning report")
        run.step("report", outputs=write_report(result, v, folder))
    s = summary(result)
    s.update({"out": str(out), "report": str(folder)})
    run.finish({"stages": {st["name"]: {"cost": st["cost"], "ise": st["ise"],
                                        "stable_everywhere": st["stable_everywhere"]}
                           for st in s["stages"]}, "wall_s": s["wall_s"]})
    return s


__all__ = ["LOOPS", "STRUCTURES", "starting_controller", "tune_to_folder"]
