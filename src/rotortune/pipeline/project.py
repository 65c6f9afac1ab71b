"""A project folder a user fills in: vehicle file, bench data, logs, models and the steps.

`init_project` writes ``vehicle.yaml`` (a bundled vehicle's, or a blank template whose
placeholders fail validation, naming the field, until filled), ``bench/``, ``logs/``,
``models/`` and a ``README.md`` of the method's steps and the command of each. The folder is
built beside the target and renamed into place, so it appears whole or not at all.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from rotortune.core.errors import InputError
from rotortune.core.files import umask
from rotortune.pipeline.reference import reference_folder

SOURCES = ("kruk", "falcon-v5", "blank")

_HEADER = """\
# rotortune project vehicle file (from the bundled '{source}' vehicle).
# Edit it to describe your airframe; `rotortune vehicle show vehicle.yaml` validates it and
# names the field and line of any problem. Fields: docs/file-formats.md of rotortune.
# Model paths are relative to this file: models/ holds the unit models the bench fits write.
"""

BLANK_VEHICLE = """\
# rotortune project vehicle file: fill in every value marked FILL IN.
# `rotortune vehicle show vehicle.yaml` validates the file and names the field and line of the
# first value still to fill. Units: SI (kg, m, s, V); frames: body FRD, x forward, y right,
# z down (docs/frames-and-units.md of rotortune). Unknown fields are errors.
name: my-vehicle                  # any name; shown in reports
description: >-
  What the vehicle is (free text).
# Total take-off mass, battery and payload included [kg].
mass_kg: "FILL IN: total mass in kg"
# Inertia tensor about the centre of mass, body axes [kg·m²], from CAD. xx, yy, zz > 0.
inertia_kgm2:
  xx: "FILL IN: roll inertia in kg·m²"
  yy: "FILL IN: pitch inertia in kg·m²"
  zz: "FILL IN: yaw inertia in kg·m²"
  xy: 0.0
  xz: 0.0
  yz: 0.0
# Centre of mass in the CAD frame the unit positions below use [m] (all zeros: positions are
# already relative to the centre of mass).
center_of_mass_m: [0.0, 0.0, 0.0]
loop_rate_hz: 400                 # the flight controller's attitude loop rate [Hz]
pwm_us: {min: 1000, max: 2000}    # ESC pulse width of duty 0 and duty 1 [us]
battery:
  cells: "FILL IN: number of cells in series, e.g. 6"
  voltage_full_v: "FILL IN: full battery voltage in V, e.g. 25.2 for 6S"
  voltage_empty_v: "FILL IN: empty battery voltage in V, e.g. 21.0 for 6S"
  internal_resistance_ohm: 0.02   # whole pack [ohm]; voltage sag under load
# One entry per propulsion unit. kind: single (one motor) or coaxial (two, upper and lower).
# model: the unit-model file `rotortune bench fit ... --out models/NAME.json` writes.
# position_m: where the unit is, CAD frame [m]. motors: the flight controller's outputs
# (from 0, each once; coaxial [upper, lower]). spin: cw or ccw seen from above
# (coaxial: [upper, lower]). axis: thrust direction (default [0, 0, -1], straight up).
units:
  - name: front
    kind: single
    model: models/front.json
    position_m: ["FILL IN: x forward in m", "FILL IN: y right in m", "FILL IN: z down in m"]
    motors: [0]
    spin: cw
  # - {name: rear, kind: coaxial, model: models/rear.json, position_m: [-0.4, 0.0, -0.05],
  #    motors: [1, 2], spin: [ccw, cw]}
# Standard deviations of measurement noise; `rotortune bench noise bench/vibration.csv`
# estimates attitude and rate noise from a bench recording with IMU columns.
sensors:
  noise: {attitude_rad: 0.003, rate_rad_s: 0.03, altitude_m: 0.05, vertical_speed_m_s: 0.08}
# Optional: motor/ESC lag from a step test (`rotortune bench lag bench/lag.csv`).
# motor_lag: {rise_s: 0.05, fall_s: 0.08}
# Optional: starting gains (cascade: angle P -> rate PID per axis). Without them
# `rotortune tune` starts from its own defaults.
# controller:
#   structure: cascade
#   roll:  {angle: {p: 5.0}, rate: {p: 4.0, i: 2.0, d: 0.08, d_cutoff_hz: 30, i_limit: 2.0}}
# Optional: a rotary test stand (one rotational degree of freedom about a pivot).
# stand: {axis: pitch, pivot_offset_m: [0, 0, 0.04], viscous_nms_rad: 0.05, coulomb_nm: 0.05}
"""

_README = """\
# {name}: a rotortune project

Made by `rotortune init {folder} --from {source}`. The method, step by step, and the command
that carries out each (run them from this folder):

| step | what | command |
|---|---|---|
| 1 | Describe the airframe from CAD: mass, inertia, centre of mass, where each unit is, its motor outputs and spin | edit `vehicle.yaml`, then `rotortune vehicle show vehicle.yaml` |
| 2 | Record every propulsion unit on the thrust bench at two or three battery voltages (full, nominal, empty) | put the CSV files in `bench/` |
| 3 | Fit a model of each unit (thrust, torque, current against duty and voltage) | `rotortune bench fit bench/UNIT_*.csv --out models/UNIT.json --report models/UNIT.png` (`--kind coaxial` for a coaxial pair) |
| 3b | Sensor noise and motor lag from bench recordings | `rotortune bench noise bench/vibration.csv --out noise.yaml`, `rotortune bench lag bench/lag.csv` |
| 4 | Check what the vehicle can do: maximum thrust, hover duty, authority per axis | `rotortune vehicle show vehicle.yaml` |
| 5 | Simulate the vehicle file's gains | `rotortune sim vehicle.yaml --scenario full-manoeuvre --out runs/sim` |
| 6-9 | Tune: per axis, on the stand, merged with inflated noise, over a robust set of plant variations, margins checked, in your flight stack's own controller structure | `rotortune tune vehicle.yaml --structure px4 --out gains.yaml` (or `--structure ardupilot`; report in `gains-report/`) |
| 10 | Stand and flight logs | put them in `logs/`; `rotortune log info logs/FILE` |
| 10-11 | Replay the logs, compare, calibrate, tune again | `rotortune verify vehicle.yaml --log logs/FILE --gains gains.yaml --calibrate noise,friction,inertia,lag --out runs/verify`, then `rotortune tune vehicle.calibrated.yaml --structure px4 --out gains.yaml` |
| 12 | Parameters for the flight controller | `rotortune export gains.yaml --format px4 --out gains.params` (ArduPilot: `--format ardupilot --out gains.param`) |
| - | Everything in one HTML file | `rotortune report . --out report.html` |

Every command has `--help` with examples and `--json`. Output folders carry a `run.json`
saying which inputs (with their sha256) made them.

## What is here

- `vehicle.yaml`: the airframe{vehicle_note}
- `bench/`: thrust-bench recordings{bench_note}
- `models/`: unit models the bench fits write (`vehicle.yaml` points at them)
- `logs/`: stand and flight logs (PX4 `.ulg`, ArduPilot `.bin`, CSV)
"""


def init_project(folder: str | Path, source: str = "blank") -> Path:
    """Create the project folder `folder` from a bundled vehicle or the blank template.

    Parameters
    ----------
    folder : path
        Must not exist, or be an empty folder.
    source : str
        ``kruk`` or ``falcon-v5`` (their vehicle file, bench files and models) or ``blank``.

    Raises
    ------
    InputError
        An unknown source, or `folder` exists and is not empty (nothing is written).

    Examples
    --------
    >>> import tempfile
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     folder = init_project(Path(tmp) / "my-kruk", "kruk")
    ...     print(sorted(p.name for p in folder.iterdir()), len(list(folder.glob("bench/*"))))
    ...     print(load_vehicle(folder / "vehicle.yaml").n_motors)
    ...     try:
    ...         init_project(folder, "kruk")
    ...     except InputError as exc:
    ...         print(exc.message)
    ['README.md', 'bench', 'logs', 'models', 'vehicle.yaml'] 8
    8
    exists and is not an empty folder: give a new folder (init never writes into existing files)

    The blank template fails validation at the first value still to fill in:

    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     blank = init_project(Path(tmp) / "new", "blank")
    ...     try:
    ...         load_vehicle(blank / "vehicle.yaml")
    ...     except InputError as exc:
    ...         print(exc.line, exc.field, exc.message)
    9 mass_kg Input should be a valid number, unable to parse string as a number
    (got 'FILL IN: total mass in kg')
    """

    folder = Path(folder)
    if source not in SOURCES:
        raise InputError(f"unknown source '{source}' (one of: {', '.join(SOURCES)})",
                         parameter="source")
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise InputError("exists and is not an empty folder: give a new folder (init never "
                         "writes into existing files)", file=folder)
    parent = folder.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part", dir=parent))
    try:
        for sub in ("bench", "logs", "models"):
            (tmp / sub).mkdir()
        if source == "blank":
            (tmp / "vehicle.yaml").write_text(BLANK_VEHICLE, encoding="utf-8")
            name, vnote = "my-vehicle", ": a template; fill in every FILL IN"
            bnote = ": empty, for yours"
        else:
            src = reference_folder(source)
            text = (src / "vehicle.yaml").read_text(encoding="utf-8")
            (tmp / "vehicle.yaml").write_text(_HEADER.format(source=source) + text,
                                              encoding="utf-8")
            bench = sorted(p for p in (src / "bench").iterdir() if p.suffix == ".csv")
            for p in bench:
                shutil.copyfile(p, tmp / "bench" / p.name)
            for p in sorted((src / "models").glob("*.json")):
                shutil.copyfile(p, tmp / "models" / p.name)
            for p in sorted((src / "logs").iterdir()):
                shutil.copyfile(p, tmp / "logs" / p.name)  # the stand log and what it is
            name = source
            vnote = f" (the bundled {source}'s; its models are in models/)"
            bnote = (" of the bundled vehicle (synthetic, illustrative): "
                     + ", ".join(f"`{p.name}`" for p in bench))
        logs_readme = ("Stand and flight logs of this vehicle: PX4 `.ulg`, ArduPilot `.bin`, or "
                       "CSV with a column mapping (`rotortune log info FILE`).\n")
        bundled = tmp / "logs" / "README.md"
        if bundled.exists():  # the bundled vehicle's: say what its synthetic log is, too
            logs_readme += "\n" + bundled.read_text(encoding="utf-8")
        bundled.write_text(logs_readme, encoding="utf-8")
        (tmp / "README.md").write_text(_README.format(
            name=name, folder=folder.name, source=source, vehicle_note=vnote,
            bench_note=bnote), encoding="utf-8")
        for p in tmp.rglob("*"):
            os.chmod(p, 0o777 & ~umask() if p.is_dir() else 0o666 & ~umask())
        os.chmod(tmp, 0o777 & ~umask())
        if folder.exists():
            folder.rmdir()  # empty, checked above; the rename below replaces it
        os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder
