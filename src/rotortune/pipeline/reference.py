"""The bundled reference vehicles' bench data, unit models and stand log, and how they are made.

Each reference vehicle folder (``rotortune/data/<name>/``) has a ``synthetic.yaml`` with the
physical parameters of its propulsion; `build_reference` turns it into bench CSV files and
fits the unit models from them, exactly as a user's data would be, and records a stand log
of a "true" vehicle that differs from the nominal one (other friction, inertia, lag and
noise; ``logs/README.md`` says so) for the demo to verify and calibrate against. Run
``python -m rotortune.pipeline.reference kruk`` to regenerate a folder.

Examples
--------
>>> spec = reference_spec("kruk")
>>> list(spec["units"]), bench_files(spec, "coaxial")
(['single', 'coaxial'], ['coaxial_25.2v.csv', 'coaxial_23.1v.csv', 'coaxial_21.0v.csv'])
>>> [m.kv_rpm_per_v for m in unit_motors(spec, "coaxial")]  # upper, lower
[400, 400]
>>> sorted(p.name for p in (reference_folder("kruk") / "bench").glob("*.csv"))[:3]
['coaxial_21.0v.csv', 'coaxial_23.1v.csv', 'coaxial_25.2v.csv']
>>> path, columns = stand_log_path("kruk")
>>> path.name, columns.split(",")[:2]
('stand-pitch.csv', ['time=time_s:s', 'pitch_sp=pitch_sp_deg:deg'])
>>> from rotortune.logs import read_log
>>> log = read_log(path, columns)
>>> log.axes(), round(log.duration_s, 2)
({'pitch': ('pitch_sp_rad', 'pitch_rad')}, 8.0)
"""
from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path
from typing import cast, get_args

import yaml

from rotortune.airframe.vehicle import BUNDLED, Vehicle, load_vehicle
from rotortune.bench.data import load_bench
from rotortune.bench.synthetic import (
    MotorPropeller,
    Noise,
    lag_test,
    step_test,
    vibration_test,
    write_tyto_csv,
)
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.propulsion.fit import Family, fit_unit
from rotortune.propulsion.model_file import save_model
from rotortune.sim.run import simulate
from rotortune.sim.signals import Scenario
from rotortune.verify.calibrate import calibrated_vehicle

#: the column mapping of the bundled stand logs (``rotortune verify --columns``)
STAND_LOG_COLUMNS = ("time=time_s:s,{axis}_sp={axis}_sp_deg:deg,{axis}={axis}_deg:deg,"
                     "{axis}_rate={axis}_rate_deg_s:deg/s")


def reference_folder(name: str) -> Path:
    """The package folder of a bundled vehicle."""
    return Path(str(resources.files("rotortune") / "data" / name))


def reference_spec(name: str, folder: Path | None = None) -> dict:
    """The synthetic-data parameters of a bundled vehicle."""
    folder = folder or reference_folder(name)
    return yaml.safe_load((folder / "synthetic.yaml").read_text(encoding="utf-8"))


def unit_motors(spec: dict, unit: str) -> list[MotorPropeller]:
    """The motor-propeller models of one of the reference's units."""
    return [MotorPropeller(**m) for m in spec["units"][unit]["motors"]]


def bench_files(spec: dict, unit: str) -> list[str]:
    """Names of the bench files of one unit, one per battery voltage."""
    return [f"{unit}_{v:.1f}v.csv" for v in spec["units"][unit]["battery_v"]]


def unit_family(spec: dict, unit: str) -> Family:
    """The model family a reference unit is fitted with: the spec's ``family`` (the method's
    Takagi-Sugeno model for the coaxial units), else ``auto``."""
    family = spec["units"][unit].get("family", "auto")
    if family not in get_args(Family):
        raise ValueError(f"synthetic.yaml: unit {unit}: unknown family {family!r}")
    return cast(Family, family)


def build_reference(name: str, out: Path | None = None, *, fit: bool = True) -> list[Path]:
    """Write a reference vehicle's bench files (and fitted models) into `out`.

    Parameters
    ----------
    name : str
        ``kruk`` or ``falcon-v5``.
    out : Path, optional
        Folder to write ``bench/`` and ``models/`` into; default the package folder.
    fit : bool
        Also fit and save the unit models.
    """
    src = reference_folder(name)
    out = Path(out) if out is not None else src
    spec = reference_spec(name, src)
    pwm = tuple(spec.get("pwm_us", (1000, 2000)))
    written = []
    for k, (unit, u) in enumerate(spec["units"].items()):
        motors = unit_motors(spec, unit)
        for j, (v, fname) in enumerate(zip(u["battery_v"], bench_files(spec, unit))):
            rec = step_test(motors, v, internal_resistance_ohm=u["internal_resistance_ohm"],
                            noise=Noise(**u["noise"]), seed=spec["seed"] * 100 + k * 10 + j)
            rec = {key: val for key, val in rec.items() if not key.startswith("truth_")}
            written.append(write_tyto_csv(out / "bench" / fname, rec, pwm_us=pwm,
                                          thrust_unit=u.get("thrust_unit", "N")))
        if fit:
            data = load_bench([out / "bench" / f for f in bench_files(spec, unit)],
                              kind="single" if len(motors) == 1 else "coaxial", pwm_us=pwm)
            written.append(save_model(fit_unit(data, family=unit_family(spec, unit),
                                               seed=spec["seed"]),
                                      out / "models" / f"{unit}.json"))
    vib = spec["vibration"]
    rec = vibration_test(vib["levels"], acc_sd_g=tuple(vib["acc_sd_g"]),
                         gyro_sd_deg_s=tuple(vib["gyro_sd_deg_s"]), rate_hz=250.0,
                         seed=spec["seed"])
    written.append(write_tyto_csv(out / "bench" / "vibration.csv", rec, pwm_us=pwm))
    lag = spec["lag"]
    rec = lag_test(unit_motors(spec, lag["unit"])[0], lag["battery_v"], rise_s=lag["rise_s"],
                   fall_s=lag["fall_s"], seed=spec["seed"])
    written.append(write_tyto_csv(out / "bench" / "lag.csv", rec, pwm_us=pwm))
    if "stand_log" in spec:
        written += build_stand_log(name, out)
    return written


def _stand_axis(vehicle: Vehicle) -> str:
    if vehicle.spec.stand is None:
        raise InputError("a stand log needs a 'stand' section in the vehicle file",
                         file=vehicle.path, field="stand")
    return vehicle.spec.stand.axis


def stand_log_path(name: str, folder: Path | None = None) -> tuple[Path, str]:
    """The bundled stand log of a reference vehicle and its column mapping."""
    folder = folder or reference_folder(name)
    axis = _stand_axis(load_vehicle(folder / "vehicle.yaml"))
    return folder / "logs" / f"stand-{axis}.csv", STAND_LOG_COLUMNS.format(axis=axis)


def build_stand_log(name: str, out: Path | None = None) -> list[Path]:
    """Record the stand log of the "true" vehicle of ``synthetic.yaml``'s ``stand_log``: the
    nominal vehicle with other friction, inertia, lag and noise, flying the vehicle file's
    gains on its stand, its setpoint and measured angle and rate written as a CSV log."""
    import numpy as np

    src = reference_folder(name)
    out = Path(out) if out is not None else src
    log = reference_spec(name, src)["stand_log"]
    nominal = load_vehicle(src / "vehicle.yaml")
    axis = _stand_axis(nominal)
    true = calibrated_vehicle(nominal, log["true_vehicle"],
                              ("noise", "friction", "inertia", "lag"))
    sc = Scenario.from_dict({"name": "stand recording", "duration_s": log["duration_s"],
                             "signals": {axis: log["signal"]}})
    tr = simulate(true, sc, plant="stand", seed=log["seed"])
    rows = [f"time_s,{axis}_sp_deg,{axis}_deg,{axis}_rate_deg_s"]
    ref, meas = tr.reference[f"{axis}_rad"], tr.measured[f"{axis}_rad"]
    rate = tr.measured[f"{axis}_rate_rad_s"]
    for k in range(len(tr.time)):
        rows.append(f"{tr.time[k]:.4f},{np.rad2deg(ref[k]):.5f},{np.rad2deg(meas[k]):.5f},"
                    f"{np.rad2deg(rate[k]):.4f}")
    path, _ = stand_log_path(name, src)
    target = out / "logs" / path.name
    true_text = ", ".join(f"{k} {v:g}" for k, v in log["true_vehicle"].items())
    readme = (f"# {nominal.name}: stand log (synthetic)\n\n"
              f"`{path.name}` is **not a recording of real hardware**. It was simulated by "
              f"`python -m rotortune.pipeline.reference {name}` from a \"true\" "
              f"{nominal.name} that "
              f"differs from the nominal vehicle file on purpose ({true_text}), flying the "
              f"vehicle file's gains on its {axis} stand with seed {log['seed']}, so that "
              "`rotortune verify --calibrate` has something to find. Columns: time (s), "
              f"{axis} setpoint, measured {axis} angle (deg) and rate (deg/s); the mapping is "
              f"`{STAND_LOG_COLUMNS.format(axis=axis)}`.\n")
    return [write_text_atomic(target, "\n".join(rows) + "\n"),
            write_text_atomic(target.parent / "README.md", readme)]


def main(argv: list[str]) -> int:
    names = argv or list(BUNDLED)
    for name in names:
        for p in build_reference(name):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
