"""``rotortune sim`` as a library call: one simulation written to a folder with its manifest.

The folder gets ``trajectory.csv``, ``trajectory.png`` and ``run.json``; the summary is what
``rotortune sim --json`` prints. The two files are written into a temporary sibling folder
and moved in together: a failure midway (a full disk) leaves no folder, or the previous
complete one untouched.
"""
from __future__ import annotations

import math
from pathlib import Path

from rotortune.airframe.effectiveness import require_flyable
from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.check import Campaign, replay
from rotortune.core.errors import InputError
from rotortune.core.files import check_folder_target, staged_folder
from rotortune.core.runs import Run, vehicle_inputs
from rotortune.dynamics.compile import SimOptions
from rotortune.pipeline.check import load_sample
from rotortune.sim.run import simulate

VOLTAGES = ("constant", "sag", "linear")


def simulate_to_folder(vehicle: str | Path, scenario: str | Path, gains=None, *,
                       out: str | Path = "runs/sim", plant: str | None = None,
                       axis: str | None = None, seed: int = 0, noise: bool = True,
                       substeps: int = 4, motor_lag: tuple[float, float] | None = None,
                       voltage: str = "constant", sample: str | Path | None = None) -> dict:
    """Simulate a vehicle with its gains on a scenario; write the trajectory and its figure.

    Parameters
    ----------
    vehicle : str or Path
        A vehicle file or a bundled name.
    scenario : str or Path
        A builtin scenario or a scenario file.
    gains : path or Controller, optional
        Gains file, parameter file or log; default the vehicle file's.
    out : str or Path
        Folder for ``trajectory.csv``, ``trajectory.png`` and ``run.json``.
    plant, axis, seed
        As `rotortune.sim.run.simulate`.
    noise, substeps, motor_lag, voltage
        As `rotortune.dynamics.compile.SimOptions` (`motor_lag`: rise and fall, s).
    sample : path, optional
        A sample file of ``rotortune check`` (``worst-NNNNN.json``): fly that sample's
        plant (full plant, its noise seed, lag, battery, delay and noise level) instead,
        as the check flew it (`rotortune.campaign.check.replay`).

    Returns
    -------
    dict
        ``vehicle``, ``scenario``, ``plant``, ``seed``, ``stable``, ``steps``,
        ``duration_s``, ``ise`` (per axis; None where the run diverged),
        ``saturated_steps``, ``min_duty`` (the lowest duty each motor was given over the
        run) beside ``idle_duty`` (each motor's idle), ``notes`` and ``files``.

    Examples
    --------
    The Kruk's roll loop alone, on a step, without sensor noise:

    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     s = simulate_to_folder("kruk", "roll-step", out=tmp, plant="axis", axis="roll",
    ...                            noise=False)
    ...     print(sorted(os.listdir(tmp)))
    ['run.json', 'trajectory.csv', 'trajectory.png']
    >>> s["plant"], s["stable"], s["steps"], s["saturated_steps"], round(s["ise"]["roll"], 5)
    ('roll', True, 1600, 0, 0.00507)
    >>> all(low >= idle for low, idle in zip(s["min_duty"], s["idle_duty"]))
    True
    """

    if voltage not in VOLTAGES:
        raise InputError("expected constant, sag or linear", parameter="voltage")
    out = Path(out)
    check_folder_target(out)
    opts = SimOptions(substeps=substeps, motor_lag_s=motor_lag, voltage=voltage, noise=noise)
    v = load_vehicle(vehicle)
    require_flyable(v)
    inputs = vehicle_inputs(v) + [p for p in (Path(scenario), gains)
                                  if isinstance(p, (str, Path)) and Path(p).is_file()]
    run = Run(out, "sim", {"vehicle": vehicle, "scenario": scenario, "gains": gains,
                           "plant": plant, "axis": axis, "seed": seed, "noise": noise,
                           "substeps": substeps, "motor_lag": motor_lag, "voltage": voltage},
              inputs)
    if sample is None:
        tr = simulate(v, scenario, gains, plant=plant, axis=axis, seed=seed, options=opts)
    else:
        tr = _replay_sample(v, scenario, gains, sample, plant)
        run.add_input(sample)
        run.doc["arguments"]["sample"] = str(sample)
    csv_path, fig_path = out / "trajectory.csv", out / "trajectory.png"
    with run:
        with staged_folder(out) as part:  # the trajectory and its figure appear together
            tr.to_csv(part / csv_path.name)
            tr.plot(part / fig_path.name)
        run.step("simulate", outputs=[csv_path, fig_path])
    verdict = tr.verdict
    summary = {"vehicle": tr.vehicle, "scenario": tr.scenario, "plant": tr.plant,
               "seed": seed, "stable": verdict.ok, "status": verdict.status,
               "reasons": list(verdict.reasons), "steps": tr.steps,
               "duration_s": float(tr.time[-1]) if tr.steps else 0.0,
               # a diverged run's ISE is infinite: null in JSON (its status says why)
               "ise": {a: (x if math.isfinite(x) else None)
                       for a, x in ((a, tr.ise(a)) for a in tr.axes())},
               "saturated_steps": int(tr.saturated.sum()),
               "min_duty": [float(d) for d in tr.duty.min(axis=0)] if tr.steps else [],
               "idle_duty": [float(d) for d in v.idle_duty], "notes": list(tr.notes),
               "files": {"trajectory": str(csv_path), "figure": str(fig_path)}}
    run.finish({k: summary[k] for k in ("stable", "status", "steps", "ise",
                                        "saturated_steps", "min_duty", "idle_duty")})
    return summary


def _replay_sample(v, scenario, gains, sample, plant):
    doc = load_sample(sample)
    if doc.get("vehicle_name") not in (None, v.name):
        raise InputError(f"the sample was drawn for {doc['vehicle_name']}, not {v.name}",
                         file=sample, field="vehicle_name")
    if plant not in (None, "full"):
        raise InputError("a check's sample flies the full plant: leave --plant out",
                         parameter="plant")
    c = Campaign.of(v, gains, scenario, seed=int(doc.get("seed", 0)),
                    duration_s=doc.get("duration_s"), margins=False)
    return replay(c, doc["plant"])


__all__ = ["VOLTAGES", "simulate_to_folder"]
