"""The bundled reference vehicles' bench data and unit models, and how they are made.

Each reference vehicle folder (``rotortune/data/<name>/``) has a ``synthetic.yaml`` with the
physical parameters of its propulsion; `build_reference` turns it into bench CSV files and
fits the unit models from them, exactly as a user's data would be. Run
``python -m rotortune.reference kruk`` to regenerate a folder.
"""
from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import yaml

from .bench.data import load_bench
from .bench.synthetic import (MotorPropeller, Noise, lag_test, step_test, vibration_test,
                              write_tyto_csv)
from .propulsion.fit import fit_unit
from .propulsion.model_file import save_model
from .vehicle import BUNDLED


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
            written.append(save_model(fit_unit(data, seed=spec["seed"]),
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
    return written


def main(argv: list[str]) -> int:
    names = argv or list(BUNDLED)
    for name in names:
        for p in build_reference(name):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
