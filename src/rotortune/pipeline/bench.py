"""The bench commands as library calls: fit a unit model to files, estimate noise and lag.

Each returns the JSON-able summary ``rotortune bench fit|noise|lag --json`` prints; the
terminal and the report draw it with `rotortune.report.bench_summary`.

Examples
--------
The bundled Kruk's single-rotor model and its ESC step test:

>>> from rotortune.pipeline.reference import reference_folder
>>> from rotortune.propulsion.model_file import load_model
>>> folder = reference_folder("kruk")
>>> s = fit_summary(load_model(folder / "models" / "single.json"), "single.json")
>>> s["kind"], s["family"], s["rows"], round(s["thrust"]["rmse_n"], 4)
('single', 'polynomial', 63, 0.0546)
>>> lag = lag_from_file(folder / "bench" / "lag.csv")
>>> round(lag["rise_s"], 3), round(lag["fall_s"], 3), lag["response"], lag["steps"]
(0.06, 0.09, 'rpm', 4)
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from rotortune.airframe.vehicle import write_vehicle_with_noise
from rotortune.bench.data import load_bench
from rotortune.bench.lag import fit_motor_lag, read_step_file
from rotortune.bench.noise import estimate_noise, write_noise_yaml
from rotortune.bench.table import read_bench_file
from rotortune.core.errors import InputError
from rotortune.pipeline.progress import Progress, quiet
from rotortune.propulsion.figure import residual_figure
from rotortune.propulsion.fit import fit_unit
from rotortune.propulsion.model_file import save_model

if TYPE_CHECKING:
    from rotortune.bench.data import Kind
    from rotortune.propulsion.fit import Family


def fit_summary(model, path: str | Path, figure: str | Path | None = None) -> dict:
    """The ``bench fit --json`` object of a fitted model.

    Parameters
    ----------
    model : UnitModel
        A fitted model (its ``report`` holds the fit's numbers).
    path : str or Path
        Where the model file was written.
    figure : str or Path, optional
        Where its residual figure was drawn.

    Returns
    -------
    dict
        ``kind``, ``family``, ``rows``, ``voltages_v``; per output (``thrust``, ``torque``,
        ``current``) RMSE, R², max error and leave-one-voltage-out RMSE, or None;
        ``validation``, ``monotone``, ``validity``, ``candidates``, ``assumptions``,
        ``model`` and ``figure``.
    """
    r = model.report
    keys = {"thrust": "n", "torque": "nm", "current": "a"}
    summary = {"kind": r["kind"], "family": r["family"], "rows": r["rows"],
               "voltages_v": r["voltages_v"]}
    for name, sfx in keys.items():
        e = r.get(name)
        summary[name] = None if e is None else {
            f"rmse_{sfx}": e[f"rmse_{sfx}"], "r2": e["r2"], f"max_err_{sfx}": e[f"max_err_{sfx}"],
            f"lovo_rmse_{sfx}": e[f"lovo_rmse_{sfx}"]}
    summary.update({"validation": r["validation"], "monotone": r["monotone"],
                    "validity": r["validity"], "candidates": r.get("candidates"),
                    "assumptions": r["assumptions"], "model": str(path),
                    "figure": None if figure is None else str(figure)})
    return summary


def fit_files(files: Sequence[str | Path], out: str | Path | None = None, *,
              kind: Kind | None = None,
              family: Family = "auto", orders: tuple | None = None, rules: int = 6,
              pwm_us: tuple | None = None, columns=None, figure: str | Path | None = None,
              seed: int = 0, progress: Progress | None = None,
              torque_per_thrust: float | None = None,
              motor_poles: int | None = None) -> dict:
    """Fit a unit model to bench files, write it (and its residual figure) and summarise.

    Parameters
    ----------
    files : sequence of path
        Bench files of one unit (one per battery voltage or run).
    out : path, optional
        The model file to write; a relative path is taken from the current folder. None
        (no ``--out``): ``<first file's stem>.model.json`` in the current folder, and the
        summary's ``assumptions`` say where it went.
    kind, family, orders, rules, seed
        As `rotortune.propulsion.fit.fit_unit` (`kind` detected when None).
    pwm_us : (float, float), optional
        ESC signal of duty 0 and 1, us; None: 1000-2000 us, or inferred from data
        consistently beyond 2000 us (`rotortune.bench.data.infer_pwm_range`).
    columns : ColumnMap, optional
        Column mapping of a non-Tyto table.
    torque_per_thrust : float, optional
        Reaction torque per thrust (m) assumed for files without a torque column
        (`rotortune.bench.data.load_bench`).
    motor_poles : int, optional
        The motor's poles where the speed column is electrical rpm (`load_bench`).
    figure : path, optional
        Draw the residual figure (PNG) there.
    progress : callable, optional
        ``progress(step, total, message)`` as each of the 2 steps starts.

    Returns
    -------
    dict
        `fit_summary` of the model; its ``model`` is an absolute path.
    """

    progress = progress or quiet
    progress(1, 2, "reading bench files")
    data = load_bench(list(files), kind=kind, pwm_us=pwm_us, columns=columns,
                      torque_per_thrust=torque_per_thrust, motor_poles=motor_poles)
    progress(2, 2, f"fitting {data.kind} unit ({len(data)} points)")
    model = fit_unit(data, family=family, orders=orders, rules=rules, seed=seed)
    defaulted = out is None
    target = Path(f"{Path(files[0]).stem}.model.json") if out is None else Path(out)
    target = target if target.is_absolute() else Path.cwd() / target  # say where it went
    save_model(model, target)
    if figure is not None:
        residual_figure(model, data, figure)
    summary = fit_summary(model, target, figure)
    if defaulted:
        summary["assumptions"] = [*summary["assumptions"],
                                  f"model written to {target} (no --out given)"]
    return summary


def noise_summary(estimate, file: str | Path, out: str | Path | None = None) -> dict:
    """The ``bench noise --json`` object of a `NoiseEstimate` read from `file`."""
    return {"file": str(file), "sensors": {"noise": estimate.sensor_noise()},
            "std": estimate.std, "by_throttle": [
                {"signal": lv.signal, "samples": lv.samples, "std": lv.std}
                for lv in estimate.by_throttle],
            "notes": list(estimate.notes), "out": None if out is None else str(out)}


def noise_from_file(file: str | Path, *, columns=None, out: str | Path | None = None,
                    vehicle: str | Path | None = None) -> dict:
    """Estimate sensor noise from a file's IMU columns; write it as YAML to `out`, or with
    `vehicle` a copy of that vehicle file with ``sensors.noise`` replaced, to `out`.

    Returns
    -------
    dict
        `noise_summary` of the estimate.

    Raises
    ------
    InputError
        `vehicle` without `out` (the vehicle file is never overwritten), or a file without
        IMU columns.
    """

    if vehicle is not None and out is None:
        raise InputError("--vehicle needs --out: the vehicle file is never overwritten",
                         parameter="out")
    est = estimate_noise(read_bench_file(file, columns, require=()))
    if out is not None and vehicle is not None:
        write_vehicle_with_noise(vehicle, out, est.sensor_noise())
    elif out is not None:
        write_noise_yaml(est, out)
    return noise_summary(est, file, out)


def lag_from_file(file: str | Path, *, columns=None, signal: str = "auto",
                  step_at_s: Sequence[float] | None = None, invert: bool = False,
                  rate_hz: float | None = None) -> dict:
    """Fit first-order motor/ESC rise and fall times and the dead time to a step test file.

    `step_at_s`, `invert` and `rate_hz` are `rotortune.bench.lag.fit_motor_lag`'s, for a
    load-cell recording without the command (`rotortune.bench.lag.read_step_file` reads a
    one-column file).

    Returns
    -------
    dict
        The ``bench lag --json`` object: ``rise_s``, ``fall_s``, ``dead_s``, ``response``,
        ``sample_rate_hz``, ``steps`` (how many), ``step_fits`` (each step's ``t0_s``,
        ``direction``, ``tau_s``, ``dead_s``, signals and levels), ``notes`` and ``file``.
    """

    table = read_step_file(file, columns)
    lag = fit_motor_lag(table, signal=signal, step_at_s=step_at_s, invert=invert,
                        rate_hz=rate_hz)
    return {"file": str(file), **lag.to_dict(), "steps": len(lag.steps),
            "notes": [*table.notes, *lag.notes]}


__all__ = ["fit_files", "fit_summary", "lag_from_file", "noise_from_file",
           "noise_summary"]
