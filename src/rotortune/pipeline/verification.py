"""``rotortune verify`` as a library call: a log replayed, compared, written to a folder.

The folder gets ``comparison.csv``, ``comparison.png``, ``verify.json`` and ``run.json``
(and the calibrated vehicle file when calibrating a bundled vehicle). The comparison files
are written into a temporary sibling folder and moved in together, so a failure midway
leaves none of them (or the previous complete set untouched).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.files import check_folder_target, staged_folder
from rotortune.core.runs import Run, vehicle_inputs
from rotortune.verify.rig import parse_sets
from rotortune.verify.session import verify


def verify_to_folder(vehicle: str | Path, log: str | Path, *, out: str | Path = "runs/verify",
                     gains: str | Path | None = None, plant: str = "stand",
                     axis: str | Sequence[str] | None = None,
                     window: tuple[float | None, float | None] | None = None,
                     calibrate: Sequence[str] = (), columns: str | None = None,
                     seed: int = 0, logs: Sequence[str | Path] = (),
                     predict: Sequence[str | Path] = (), open_loop: bool = False,
                     sets: Sequence[str] = ()):
    """Replay a stand or flight log in simulation, compare, optionally calibrate, and write
    the comparison and its manifest into `out`.

    Parameters
    ----------
    vehicle : str or Path
        A vehicle file or a bundled name.
    log : str or Path
        The recording: PX4 .ulg, ArduPilot .bin or CSV.
    out : str or Path
        The output folder.
    gains, plant, axis, window, calibrate, columns, seed
        As `rotortune.verify.session.verify` (`window`: (t0, t1) s of the log, either
        None for its start or end).
    logs : further recordings replayed (and calibrated on) with `log`, same columns
    predict : recordings predicted with everything frozen after the calibration
    open_loop : drive the motors with the logs' commands instead of the controller
    sets : ``KEY=VALUE`` or ``LOG:KEY=VALUE`` overrides of a rig controller's gains

    Returns
    -------
    VerifyResult
        Its ``to_dict()`` is ``verify.json``.

    Examples
    --------
    The bundled Kruk stand log (a pitch doublet on the stand) replayed on the stand plant:

    >>> import os, tempfile
    >>> from rotortune.pipeline.reference import stand_log_path
    >>> log, columns = stand_log_path("kruk")
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     d = verify_to_folder("kruk", log, out=tmp, columns=columns).to_dict()
    ...     print(sorted(os.listdir(tmp)))
    ['comparison.csv', 'comparison.png', 'run.json', 'verify.json']
    >>> c = d["comparison"]
    >>> c["stable"], c["steps"], list(d["axes"]), round(d["axes"]["pitch"]["rmse_deg"], 2)
    (True, 3200, ['pitch'], 1.03)
    """

    out, log = Path(out), Path(log)
    logs, predict = [Path(p) for p in logs], [Path(p) for p in predict]
    check_folder_target(out)
    v = load_vehicle(vehicle)
    calibrate = tuple(calibrate)
    result = verify(v, log, gains=gains, plant=plant, axis=axis, window=window,
                    calibrate=calibrate, columns=columns, seed=seed, out=out, logs=logs,
                    predict=predict, open_loop=open_loop, sets=parse_sets(sets))
    run = Run(out, "verify", {"vehicle": vehicle, "log": log, "gains": gains, "plant": plant,
                              "axis": axis if axis is None or isinstance(axis, str)
                              else list(axis), "window": window,
                              "calibrate": list(calibrate),
                              "columns": columns, "seed": seed,
                              "logs": [str(p) for p in logs],
                              "predict": [str(p) for p in predict], "open_loop": open_loop,
                              "set": list(sets)},
              vehicle_inputs(v) + [log] + logs + predict
              + ([gains] if gains is not None else []))
    with run:
        with staged_folder(out) as part:  # the comparison set appears together or not at all
            names = [p.name for p in result.write(part)]
        run.step("verify", outputs=[out / n for n in names])
    d = result.to_dict()
    run.finish({"stable": d["comparison"]["stable"], "axes": d["comparison"]["axes"]})
    return result


__all__ = ["verify_to_folder"]
