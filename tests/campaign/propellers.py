"""Three propellers for Kruk's single units, as fitted unit models from synthetic bench data.

Kruk's single units are a 400 kV motor with a 15-inch propeller (its synthetic.yaml). The
other two choices keep the motor and swap the propeller, its thrust coefficient scaled with
the diameter to the fourth power and its torque coefficient to the fifth (same blade shape
and pitch ratio; momentum theory's scaling at a fixed rotor speed): 14 inch (thrust x 0.76,
torque x 0.71) and 16 inch (x 1.29, x 1.38). Each is "benched" by
`rotortune.bench.synthetic` at Kruk's three battery voltages and fitted like the bundled
models (`rotortune.propulsion.fit.fit_unit`).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from rotortune.bench.data import load_bench
from rotortune.bench.synthetic import Noise, step_test, write_tyto_csv
from rotortune.pipeline.reference import reference_spec, unit_motors
from rotortune.propulsion.fit import fit_unit
from rotortune.propulsion.model_file import save_model

INCHES = (14, 15, 16)


def propeller_models(folder: Path) -> dict[int, Path]:
    """The single-unit model of each propeller diameter (inch), fitted, in `folder`."""
    spec = reference_spec("kruk")
    u = spec["units"]["single"]
    base = unit_motors(spec, "single")[0]
    out = {}
    for inch in INCHES:
        s = inch / 15.0
        motor = replace(base, thrust_coeff=base.thrust_coeff * s ** 4,
                        torque_coeff=base.torque_coeff * s ** 5)
        files = []
        for j, v in enumerate(u["battery_v"]):
            rec = step_test([motor], v, internal_resistance_ohm=u["internal_resistance_ohm"],
                            noise=Noise(**u["noise"]), seed=1100 + 10 * inch + j)
            rec = {k: x for k, x in rec.items() if not k.startswith("truth_")}
            files.append(write_tyto_csv(folder / f"single-{inch}in_{v:.1f}v.csv", rec,
                                        thrust_unit=u.get("thrust_unit", "N")))
        data = load_bench(files, kind="single")
        out[inch] = save_model(fit_unit(data, seed=spec["seed"]),
                               folder / f"single-{inch}in.json")
    return out


def write_sweep(folder: Path, *, budget: int = 8, samples: int = 200) -> Path:
    """A sweep file of the three propellers on Kruk's four single units."""
    models = propeller_models(folder)
    lines = ["name: kruk-propellers",
             "description: Kruk's single units with a 14, 15 or 16 inch propeller",
             "vehicle: kruk", f"tune: {{budget: {budget}, seed: 0}}",
             f"check: {{samples: {samples}, seed: 0}}", "variants:"]
    for inch, path in models.items():
        diameter = 0.0254 * inch
        lines.append(f"  - name: prop-{inch}in")
        lines.append(f"    kinds: {{single: {{model: {path.name}, rotor: "
                     f"{{propeller_diameter_m: {diameter:.4f}}}}}}}")
    path = folder / "sweep.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
