"""The whole method on a bundled reference vehicle, in ten steps, into one folder.

`run_demo` is what ``rotortune demo`` runs; each step is recorded in the folder's ``run.json``,
so a rerun into the folder reuses the unit fits whose inputs are unchanged.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, cast

from rotortune.airframe.effectiveness import summarize
from rotortune.airframe.vehicle import BUNDLED, Controller, load_vehicle
from rotortune.bench.data import load_bench
from rotortune.bench.lag import fit_motor_lag
from rotortune.bench.noise import estimate_noise, write_noise_yaml
from rotortune.bench.table import read_bench_file
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.runs import Run
from rotortune.export import export
from rotortune.pipeline.bench import fit_summary
from rotortune.pipeline.progress import Progress, quiet, tuning_progress
from rotortune.pipeline.reference import (
    bench_files,
    reference_folder,
    reference_spec,
    stand_log_path,
    unit_family,
)
from rotortune.propulsion.figure import residual_figure
from rotortune.propulsion.fit import fit_unit
from rotortune.propulsion.model_file import save_model
from rotortune.report.html import collect, render
from rotortune.sim.failure import failure_counts, failure_report
from rotortune.sim.run import simulate
from rotortune.tuning.filters import propose_filters
from rotortune.tuning.output import summary as tune_summary
from rotortune.tuning.output import write_gains, write_report
from rotortune.tuning.procedure import tune
from rotortune.verify.session import verify

STEPS = 10
FIRMWARES = ("px4", "ardupilot")
AXES = ("roll", "pitch", "yaw", "vertical")


@dataclass
class DemoResult:
    """What a demo run found and wrote.

    Attributes
    ----------
    folder : Path
        The output folder.
    report : Path
        Its ``report.html``.
    summary : dict
        ``demo.json`` (fits, noise, lag, vehicle summary, verification, full-manoeuvre ISE
        with stock and tuned gains, both tunings, export) with ``report`` added: what
        ``rotortune demo --json`` prints.
    """

    folder: Path
    report: Path
    summary: dict

    def to_dict(self) -> dict:
        """The JSON-ready summary."""
        return self.summary


def _fit_units(run, spec: dict, src: Path, out_dir: Path, progress: Progress) -> dict:
    """Step 1: a model per unit from its bench files, reusing a previous run's when its
    inputs and outputs are unchanged."""

    fits = {}
    for unit in spec["units"]:
        paths = [src / "bench" / f for f in bench_files(spec, unit)]
        inputs = [*paths, src / "synthetic.yaml"]
        done = run.step_done(f"fit-{unit}", inputs)
        if done is not None:  # a rerun: same bench files, model and figure still there
            progress(1, STEPS, f"unit model '{unit}': unchanged since the last run")
            run.reuse(f"fit-{unit}", done)
            fits[unit] = done["summary"]
            continue
        progress(1, STEPS, f"fitting unit model '{unit}' from {len(paths)} bench files")
        data = load_bench(paths)
        model = fit_unit(data, family=unit_family(spec, unit),
                         seed=spec["seed"])
        target = save_model(model, out_dir / "models" / f"{unit}.json")
        fig = residual_figure(model, data, out_dir / "figures" / f"fit-{unit}.png")
        fits[unit] = fit_summary(model, target, fig)
        run.step(f"fit-{unit}", inputs, [target, fig], fits[unit])
    return fits


def run_demo(vehicle: str = "kruk", out_dir: str | Path = "rotortune-demo",
             firmware: str = "px4", budget: int = 8,
             progress: Progress | None = None) -> DemoResult:
    """Run the whole method on a bundled reference vehicle, writing everything to `out_dir`.

    Parameters
    ----------
    vehicle : {"kruk", "falcon-v5"}
        The bundled vehicle.
    out_dir : str or Path
        The output folder (rerun into it after an interruption: unchanged unit fits are
        reused).
    firmware : {"px4", "ardupilot"}
        The flight stack to tune for and export to.
    budget : int
        Generations of the global search per tuning stage (0: score the starting gains).
    progress : callable, optional
        ``progress(step, total, message)`` as each of the 10 steps starts (step 1 once per
        unit).

    Returns
    -------
    DemoResult

    Raises
    ------
    InputError
        An unknown vehicle or firmware.

    Examples
    --------
    >>> result = run_demo("falcon-v5", "falcon-demo", budget=1)  # doctest: +SKIP
    >>> result.summary["full_manoeuvre_ise"]["stable"]  # doctest: +SKIP
    [True, True]

    Only the bundled vehicles have the bench data and stand log it needs:

    >>> run_demo("hexa", "hexa-demo")
    Traceback (most recent call last):
    ...
    rotortune.core.errors.InputError: parameter 'vehicle': no bundled vehicle 'hexa' (bundled: ...)
    """

    if vehicle not in BUNDLED:
        raise InputError(f"no bundled vehicle '{vehicle}' (bundled: {', '.join(BUNDLED)})",
                         parameter="vehicle")
    if firmware not in FIRMWARES:
        raise InputError("expected px4 or ardupilot", parameter="firmware")

    progress = progress or quiet
    out_dir = Path(out_dir)
    src = reference_folder(vehicle)
    spec = reference_spec(vehicle)
    bench = src / "bench"
    log_path, log_columns = stand_log_path(vehicle)
    run = Run(out_dir, "demo", {"vehicle": vehicle, "firmware": firmware, "budget": budget},
              [src / "vehicle.yaml", src / "synthetic.yaml", log_path])
    with run:
        fits = _fit_units(run, spec, src, out_dir, progress)
        progress(2, STEPS, "estimating sensor noise from bench/vibration.csv")
        noise = estimate_noise(read_bench_file(bench / "vibration.csv", require=()))
        run.step("noise", [bench / "vibration.csv"],
                 [write_noise_yaml(noise, out_dir / "noise.yaml")], noise.sensor_noise())
        progress(3, STEPS, "fitting motor lag from bench/lag.csv")
        lag = fit_motor_lag(read_bench_file(bench / "lag.csv", require=("time",)))
        run.step("lag", [bench / "lag.csv"], [], {"rise_s": lag.rise_s, "fall_s": lag.fall_s})
        progress(4, STEPS, "loading the vehicle with the new models")
        write_text_atomic(out_dir / "vehicle.yaml",
                          (src / "vehicle.yaml").read_text(encoding="utf-8"))
        demo_vehicle = load_vehicle(out_dir / "vehicle.yaml")
        summary = summarize(demo_vehicle)
        write_text_atomic(out_dir / "vehicle-summary.json",
                          json.dumps(summary.to_dict(), indent=1) + "\n")
        run.step("vehicle", [src / "vehicle.yaml"],
                 [out_dir / "vehicle.yaml", out_dir / "vehicle-summary.json"])

        progress(5, STEPS, f"simulating the full manoeuvre with {firmware}'s stock gains")
        stock = Controller(structure=cast(Literal["px4", "ardupilot"], firmware), params={})
        before = simulate(demo_vehicle, "full-manoeuvre", stock, seed=1)
        before_fig = out_dir / "figures" / "full-manoeuvre-stock-gains.png"
        before.plot(before_fig)
        run.step("simulate-stock-gains", outputs=[
            before_fig, before.to_csv(out_dir / "full-manoeuvre-stock.csv")])

        progress(6, STEPS, f"tuning in {firmware}'s structure: per axis, stand, merged "
                 f"(budget {budget})")
        tuned = tune(demo_vehicle, budget=budget, seed=0, structure=firmware,
                     progress=tuning_progress(progress, 6, STEPS))
        first = write_gains(tuned, demo_vehicle, out_dir / "gains-nominal.yaml", seed=0,
                            budget=budget, robust="cautious")
        run.step("tune", outputs=[first, *write_report(tuned, demo_vehicle,
                                                       out_dir / "tuning-report")])

        progress(7, STEPS, f"verifying against the bundled stand log ({log_path.name}, "
                 "synthetic: a \"true\" vehicle other than the nominal one) and calibrating")
        checked = verify(demo_vehicle, log_path, columns=log_columns,
                         calibrate=("noise", "friction", "inertia", "lag"), seed=0)
        cal = checked.calibration
        assert cal is not None and cal.path is not None  # asked for, so made and written
        run.step("verify", [log_path], checked.write(out_dir / "verify"), cal.to_dict())
        calibrated = load_vehicle(cal.path)

        progress(8, STEPS, "re-tuning the calibrated vehicle: merged refinement of the first "
                 f"result (budget {budget})")
        retuned = tune(calibrated, stages="full", budget=budget, seed=0, structure=firmware,
                       start=tuned.controller, progress=tuning_progress(progress, 8, STEPS))
        gains_file = write_gains(retuned, calibrated, out_dir / "gains.yaml", seed=0,
                                 budget=budget, robust="cautious")
        run.step("re-tune", [cal.path],
                 [gains_file, *write_report(retuned, calibrated,
                                            out_dir / "tuning-report-calibrated")])

        progress(9, STEPS, f"exporting the {firmware} parameter file")
        exported = export(gains_file, firmware, vehicle=calibrated)
        run.step("export", [gains_file], [p for p in (exported.path, exported.script) if p],
                 {"warnings": exported.warnings})

        progress(10, STEPS, "simulating the full manoeuvre with the tuned gains, and each "
                 "motor failing in hover; writing the report")
        after = simulate(calibrated, "full-manoeuvre", retuned.controller, seed=1)
        failure = failure_report(calibrated, retuned.controller)
        failure["gains"] = str(gains_file)
        write_text_atomic(out_dir / "failure.json", json.dumps(failure, indent=1) + "\n")
        # the gyro filters proposed for the tuned gains, with what each costs in margins
        filters = propose_filters(calibrated, retuned.controller)
        filters["gains"] = str(gains_file)
        write_text_atomic(out_dir / "filters.json", json.dumps(filters, indent=1) + "\n")
        # the stock gains again, on the calibrated vehicle: the comparison the demo reports
        stock_cal = simulate(calibrated, "full-manoeuvre", stock, seed=1)
        after_fig = out_dir / "figures" / "full-manoeuvre-tuned-gains.png"
        after.plot(after_fig)
        run.step("simulate-tuned-gains", outputs=[
            after_fig, after.to_csv(out_dir / "full-manoeuvre-tuned.csv"),
            out_dir / "failure.json", out_dir / "filters.json"])
        result = {"vehicle": vehicle, "firmware": firmware, "out": str(out_dir),
                  "fits": fits, "noise": noise.sensor_noise(),
                  "lag": {"rise_s": lag.rise_s, "fall_s": lag.fall_s},
                  "summary": summary.to_dict(),
                  "verify": checked.to_dict(),
                  "full_manoeuvre_ise": {
                      "stock_gains": {a: stock_cal.ise(a) for a in AXES},
                      # the stock-gains figure's own run, on the nominal vehicle
                      "stock_gains_nominal": {a: before.ise(a) for a in AXES},
                      "tuned_gains": {a: after.ise(a) for a in AXES},
                      "stable": [stock_cal.verdict.ok, after.verdict.ok],
                      "status": [stock_cal.verdict.status, after.verdict.status]},
                  "tuning": tune_summary(tuned), "retuning": tune_summary(retuned),
                  "failure": failure_counts(failure),
                  "export": {"path": str(exported.path), "warnings": exported.warnings}}
        write_text_atomic(out_dir / "demo.json", json.dumps(result, indent=1) + "\n")
        run.add_output(out_dir / "demo.json")
        run.finish({"full_manoeuvre_ise": result["full_manoeuvre_ise"],
                    "margins_ok": all(m["inner"]["ok"] and m["outer"]["ok"]
                                      for m in retuned.margins.values())})
    report = write_text_atomic(out_dir / "report.html", render(collect(out_dir)))
    result["report"] = str(report)
    return DemoResult(folder=out_dir, report=report, summary=result)


__all__ = ["DemoResult", "FIRMWARES", "STEPS", "run_demo"]
