"""`verify`: a log replayed, compared and optionally calibrated, as ``rotortune verify`` runs it.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from rotortune.airframe.vehicle import Vehicle, load_vehicle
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


@dataclass(frozen=True)
class VerifyResult:
    """What `verify` found: the replay, its comparison, the calibration if asked."""

    vehicle: Vehicle
    replay: Replay
    comparison: Comparison
    calibration: Calibration | None = None
    notes: tuple = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """JSON-ready (never NaN; an unstable simulation is ``stable: false``)."""
        rp = self.replay
        d = {"vehicle": self.vehicle.name, "log": str(rp.source), "log_sha256": rp.sha256,
             "plant": rp.plant, "axes": list(rp.axes),
             "window_s": [round(rp.t0_s, 6),
                          round(rp.t0_s + len(rp.time) / self.vehicle.spec.loop_rate_hz, 6)],
             "comparison": self.comparison.to_dict(), "notes": list(self.notes)}
        if self.calibration is not None:
            d["calibration"] = self.calibration.to_dict()
        return d

    def write(self, folder: str | Path) -> list[Path]:
        """comparison.csv, comparison.png (and comparison-calibrated.png) and verify.json
        into `folder`, each atomically; returns the paths."""
        folder = Path(folder)
        paths = [self.comparison.to_csv(folder / "comparison.csv")]
        self.comparison.plot(folder / "comparison.png")
        paths.append(folder / "comparison.png")
        if self.calibration is not None:
            self.calibration.after.plot(folder / "comparison-calibrated.png")
            paths.append(folder / "comparison-calibrated.png")
        paths.append(write_text_atomic(folder / "verify.json", json.dumps(
            self.to_dict(), indent=1, allow_nan=False) + "\n"))
        return paths


def verify(vehicle, log, *, gains=None, plant: str = "stand", axis: str | None = None,
           window=None, calibrate=(), columns=None, seed: int = 0,
           options: SimOptions = SimOptions(), out: str | Path | None = None) -> VerifyResult:
    """Replay a stand or flight log in simulation, compare, and optionally calibrate.

    Parameters
    ----------
    vehicle : Vehicle, vehicle file or bundled name
    log : Log or a log file (`columns`: the column mapping of a CSV log)
    gains : gains file, Controller or vector; default the log's parameters when the firmware
        import can read them, else the vehicle file's controller
    plant : {"stand", "full"} ; axis : the axis to compare ; window : (t0, t1) s of the log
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
    0.0152
    >>> "viscous_nms_rad" in r.calibration.values
    True
    """
    if isinstance(vehicle, (str, Path)):
        vehicle = load_vehicle(vehicle)
    if not isinstance(log, Log):
        log = read_log(log, columns)
    replay = replay_scenario(log, vehicle, plant=plant, axis=axis, window=window)
    g, gain_notes = flown_gains(vehicle, log, gains)
    tr = run_replay(vehicle, replay, g, options=options, seed=seed, notes=gain_notes)
    n = len(replay.time)
    compared = (axis,) if axis is not None else replay.axes
    comparison = compare(replay.time, {a: replay.setpoint[a] for a in compared},
                         {a: replay.measured[a] for a in compared},
                         {a: simulated_response(tr, a, n)[: tr.steps] for a in compared},
                         stable=tr.stable, notes=tr.notes,
                         label=f"{vehicle.name} on the {replay.plant} plant against "
                               f"{replay.source.name}")
    cal = None
    if calibrate:
        target = default_calibrated_path(vehicle, out)
        cal = _calibrate(vehicle, log, tuple(calibrate), gains=g, plant=plant, axis=axis,
                         options=options, replay=replay, out=target)
    return VerifyResult(vehicle, replay, comparison, cal, tuple(tr.notes))


__all__ = ["VerifyResult", "verify"]
