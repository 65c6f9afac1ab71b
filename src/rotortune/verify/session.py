"""`verify`: a log replayed, compared and optionally calibrated, as ``rotortune verify`` runs it.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

from rotortune.airframe.vehicle import Vehicle, load_vehicle
from rotortune.control.gains import resolve_controller
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.dynamics.compile import SimOptions
from rotortune.logs import Log, read_log
from rotortune.verify.calibrate import Calibration, default_calibrated_path
from rotortune.verify.calibrate import calibrate as _calibrate
from rotortune.verify.compare import Comparison, compare
from rotortune.verify.replay import (
    Replay,
    flown_gains,
    replay_scenario,
    run_replay,
    simulated_response,
)
from rotortune.verify.rig import is_rig, override, rig_replay, sets_for
from rotortune.verify.rig_fit import (
    RigCalibration,
    calibrate_rig,
    plant_values,
    rig_comparison,
    write_rig_calibrated,
)


@dataclass(frozen=True)
class VerifyResult:
    """What `verify` found: the replay, its comparison, the calibration if asked; for a rig
    with its own controller also every further log's comparison (`logs`, in-sample when
    calibrated on them) and the frozen predictions of the `--predict` logs (`predictions`,
    the held-out numbers)."""

    vehicle: Vehicle
    replay: Replay
    comparison: Comparison
    calibration: Calibration | RigCalibration | None = None
    notes: tuple = field(default_factory=tuple)
    mode: str = "closed-loop"
    logs: tuple = field(default_factory=tuple)
    predictions: tuple = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """JSON-ready (never NaN; an unstable simulation is ``stable: false``). Predictions
        come first: they are the honest numbers."""
        rp = self.replay
        d: dict = {}
        if self.predictions:
            d["predictions"] = [_log_entry(c, "frozen prediction (held out)")
                                for c in self.predictions]
        d.update({"vehicle": self.vehicle.name, "log": str(rp.source), "log_sha256": rp.sha256,
                  "plant": rp.plant, "mode": self.mode,
                  "window_s": [round(rp.t0_s, 6), round(
                      rp.t0_s + len(rp.time) / self.vehicle.spec.loop_rate_hz, 6)],
                  "axes": self.comparison.to_dict()["axes"],
                  "comparison": self.comparison.to_dict(), "notes": list(self.notes)})
        if self.logs:
            d["logs"] = [_log_entry(c, "in-sample" if self.calibration is not None else
                                    "replay") for c in self.logs]
        if self.calibration is not None:
            d["calibration"] = self.calibration.to_dict()
        return d

    def write(self, folder: str | Path) -> list[Path]:
        """comparison.csv, comparison.png (and comparison-calibrated.png), a
        prediction-<k>.csv/png per predicted log, and verify.json into `folder`, each
        atomically; returns the paths."""
        folder = Path(folder)
        paths = [self.comparison.to_csv(folder / "comparison.csv")]
        self.comparison.plot(folder / "comparison.png")
        paths.append(folder / "comparison.png")
        if self.calibration is not None:
            after = self.calibration.after
            (after[0] if isinstance(after, tuple) else after).plot(
                folder / "comparison-calibrated.png")
            paths.append(folder / "comparison-calibrated.png")
        for k, c in enumerate(self.predictions, 1):
            paths.append(c.to_csv(folder / f"prediction-{k}.csv"))
            c.plot(folder / f"prediction-{k}.png")
            paths.append(folder / f"prediction-{k}.png")
        paths.append(write_text_atomic(folder / "verify.json", json.dumps(
            self.to_dict(), indent=1, allow_nan=False) + "\n"))
        return paths


def _log_entry(c: Comparison, kind: str) -> dict:
    d = c.to_dict()
    return {"log": c.label.rpartition(" against ")[2], "kind": kind, "stable": d["stable"],
            "axes": d["axes"]}


def verify(vehicle, log, *, gains=None, plant: str = "stand", axis=None,
           window=None, calibrate=(), columns=None, seed: int = 0,
           options: SimOptions = SimOptions(), out: str | Path | None = None,
           logs=(), predict=(), open_loop: bool = False, sets=None) -> VerifyResult:
    """Replay a stand or flight log in simulation, compare, and optionally calibrate.

    Parameters
    ----------
    vehicle : Vehicle, vehicle file or bundled name
    log : Log or a log file (`columns`: the column mapping of a CSV log)
    gains : gains file, Controller or vector; default the log's parameters when the firmware
        import can read them, else the vehicle file's controller
    plant : {"stand", "full"} ; window : (t0, t1) s of the log
    axis : the axis (or a sequence of axes) to compare; default every replayed axis
    calibrate : names from ("noise", "friction", "inertia", "lag"); the calibrated vehicle
        file goes beside the vehicle file (into `out` for a bundled vehicle)
    seed, options : of the simulation (the controller sees the vehicle's noise)
    out : where a bundled vehicle's calibrated file goes (the output folder)

    Examples
    --------
    >>> import tempfile
    >>> from rotortune.pipeline.reference import stand_log_path
    >>> path, columns = stand_log_path("kruk")  # the bundled (synthetic) stand log
    >>> with tempfile.TemporaryDirectory() as out:
    ...     r = verify("kruk", path, columns=columns, calibrate=("friction",), window=(0, 3),
    ...                out=out)
    >>> round(float(r.comparison.metrics["pitch"].rmse), 4)  # rad, before calibration
    0.0153
    >>> "viscous_nms_rad" in r.calibration.values
    True
    """
    if isinstance(vehicle, (str, Path)):
        vehicle = load_vehicle(vehicle)
    if not isinstance(log, Log):
        log = read_log(log, columns)
    chosen = (axis,) if isinstance(axis, str) else tuple(axis or ())
    axis = chosen[0] if len(chosen) == 1 else None
    replay = replay_scenario(log, vehicle, plant=plant, axis=axis, window=window)
    missing = [a for a in chosen if a not in replay.axes]
    if missing:
        raise InputError(f"--axis {', '.join(missing)}: not replayed from this log (its axes "
                         f"with setpoint and measurement: {', '.join(replay.axes)})",
                         file=log.source, parameter="axis")
    ctl = resolve_controller(vehicle, gains) if gains is not None or \
        vehicle.spec.controller is not None else None
    if is_rig(ctl):
        return _verify_rig(vehicle, replay, ctl, logs=logs, predict=predict, columns=columns,
                           window=window, calibrate=calibrate, open_loop=open_loop,
                           sets=sets or {}, out=out)
    if logs or open_loop or sets:
        raise InputError("several --log, --open-loop and --set need a rig controller "
                         "(structure pid or discrete) on the stand; a flight structure's "
                         "replay calibrates on one log (and --predict others)",
                         parameter="logs" if logs else "open_loop" if open_loop else "sets")
    g, gain_notes = flown_gains(vehicle, log, gains)
    comparison, tr_notes = _kernel_comparison(vehicle, replay, g, chosen, options, seed,
                                              gain_notes, "")
    cal = None
    predictions: tuple = ()
    if calibrate:
        target = default_calibrated_path(vehicle, out)
        cal = _calibrate(vehicle, log, tuple(calibrate), gains=g, plant=plant, axis=axis,
                         options=options, replay=replay, out=target)
    if predict:
        # frozen: the calibrated vehicle where there is one, each log's own gains as it flew
        frozen = cal.vehicle if cal is not None else vehicle
        out_list = []
        for item in predict:
            lg = item if isinstance(item, Log) else read_log(item, columns)
            rp = replay_scenario(lg, frozen, plant=plant, axis=axis, window=window)
            g_p, notes_p = flown_gains(frozen, lg, gains)
            c, _ = _kernel_comparison(frozen, rp, g_p, tuple(a for a in chosen
                                                             if a in rp.axes),
                                      options, seed, notes_p, " (frozen prediction)")
            out_list.append(c)
        predictions = tuple(out_list)
    notes = tr_notes + (("calibration numbers are in-sample (fitted on this log); the "
                         "predictions are the held-out numbers",) if cal and predict else ())
    return VerifyResult(vehicle, replay, comparison, cal, notes, predictions=predictions)


def _kernel_comparison(vehicle: Vehicle, replay: Replay, gains, chosen: tuple,
                       options: SimOptions, seed: int, notes: tuple, what: str):
    """A replay flown in the kernel and compared on the `chosen` axes (default all)."""
    tr = run_replay(vehicle, replay, gains, options=options, seed=seed, notes=notes)
    n = len(replay.time)
    compared = chosen or replay.axes
    comparison = compare(replay.time, {a: replay.setpoint[a] for a in compared},
                         {a: replay.measured[a] for a in compared},
                         {a: simulated_response(tr, a, n)[: tr.steps] for a in compared},
                         stable=tr.stable, notes=tr.notes, mask=replay.mask,
                         label=f"{vehicle.name}{what} on the {replay.plant} plant against "
                               f"{replay.source.name}")
    return comparison, tuple(tr.notes)


def _verify_rig(vehicle: Vehicle, replay: Replay, ctl, *, logs, predict, columns, window,
                calibrate, open_loop: bool, sets: dict, out) -> VerifyResult:
    """A rig with its own controller: every log replayed (closed loop, or open loop with
    its commands), calibrated on all of them together if asked, then each `predict` log
    with everything frozen."""

    def bind(v: Vehicle, rp: Replay):
        return rig_replay(v, rp, override(ctl, sets_for(sets, rp.source.name)),
                          open_loop=open_loop)

    def replay_of(item) -> Replay:
        lg = item if isinstance(item, Log) else read_log(item, columns)
        return replay_scenario(lg, vehicle, plant="stand", window=window)

    fitted = [bind(vehicle, replay)] + [bind(vehicle, replay_of(x)) for x in logs]
    nominal = plant_values(vehicle)
    comparisons = tuple(rig_comparison(rr, nominal, "as the file has it") for rr in fitted)
    cal = None
    current = vehicle
    if calibrate:
        cal = calibrate_rig(fitted, tuple(calibrate))
        path = write_rig_calibrated(vehicle, cal, fitted, default_calibrated_path(vehicle, out))
        cal = replace(cal, path=path)
        current = load_vehicle(path)
        comparisons = cal.after
    predictions = tuple(rig_comparison(bind(current, replay_of(x)), plant_values(current),
                                       "frozen prediction") for x in predict)
    first = fitted[0]
    notes = tuple(first.replay.notes) + first.notes  # the calibration carries its warnings
    if cal is not None:
        notes += ("calibration numbers are in-sample (fitted on these logs); the "
                  "predictions are the held-out numbers",)
    return VerifyResult(vehicle, first.replay, rig_comparison(first, nominal, "as the file "
                                                              "has it"),
                        cal, notes, "open-loop" if open_loop else "closed-loop",
                        comparisons, predictions)


__all__ = ["VerifyResult", "verify"]
