"""A vehicle that cannot hover, or has an axis without authority, is refused by `sim` and
`tune` with the numbers (issue "'Stable' means it flies")."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.airframe.effectiveness import (
    MIN_ANGULAR_ACCELERATION,
    control_effectiveness,
    effectiveness_matrix,
    flight_problems,
    summarize,
)
from rotortune.airframe.vehicle import bundled_vehicle_path, load_vehicle
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.core.units import G0
from rotortune.tuning.procedure import tune

runner = CliRunner()


def kruk_copy(tmp_path: Path, edit) -> Path:
    folder = tmp_path / "kruk"
    shutil.copytree(bundled_vehicle_path("kruk").parent, folder)
    path = folder / "vehicle.yaml"
    path.write_text(edit(path.read_text(encoding="utf-8")), encoding="utf-8")
    return path


def at_the_centre(text: str) -> str:
    """Every unit at the centre of mass (0.015, 0, 0.02): no arm for roll or pitch."""
    return re.sub(r"position_m: \[[^\]]*\]", "position_m: [0.015, 0.0, 0.02]", text)


def test_units_at_the_centre_of_mass_have_no_roll_or_pitch_authority(tmp_path):
    v = load_vehicle(kruk_copy(tmp_path, at_the_centre))
    b = control_effectiveness(effectiveness_matrix(v))
    assert np.allclose(b[:2], 0.0, atol=1e-12)  # by hand: r x F = 0 for r = 0
    problems = flight_problems(summarize(v))
    assert [p.split(" at ")[0] for p in problems] == ["no usable roll authority",
                                                       "no usable pitch authority"]
    assert "0 N·m" in problems[0] and "I = 0.31 kg·m²" in problems[0]
    with pytest.raises(InputError, match="cannot fly: no usable roll authority"):
        tune(v, budget=0)


def test_too_heavy_to_hover_names_thrust_and_weight(tmp_path):
    path = kruk_copy(tmp_path, lambda t: re.sub(r"mass_kg: [0-9.]+", "mass_kg: 25.0", t))
    v = load_vehicle(path)
    full = v.spec.battery.voltage_full_v
    most = sum(float(u.model.thrust(np.ones(u.model.n_motors), full)[0]) for u in v.units)
    assert most < 25.0 * G0  # the independent sum of the unit models at full duty
    (problem,) = flight_problems(summarize(v))
    assert problem.startswith(f"cannot hover at full battery ({full:g} V)")
    assert f"{most:.1f} N against a weight of {25.0 * G0:.1f} N" in problem


@pytest.mark.parametrize("edit", [at_the_centre,
                                  lambda t: re.sub(r"mass_kg: [0-9.]+", "mass_kg: 25.0", t)])
@pytest.mark.parametrize("command", [["sim", "--scenario", "roll-step"],
                                     ["tune", "--budget", "0"]])
def test_sim_and_tune_refuse_it(tmp_path, edit, command):
    path = kruk_copy(tmp_path, edit)
    out = tmp_path / "out"
    r = runner.invoke(app, [command[0], str(path), *command[1:], "--out",
                            str(out / "g.yaml" if command[0] == "tune" else out)])
    assert r.exit_code == 1, r.output
    assert "cannot fly" in r.stderr and str(path) in r.stderr.replace("\n", "")
    assert "Traceback" not in r.output
    assert not out.exists()  # nothing written


def test_the_bundled_vehicles_fly():
    for name in ("kruk", "falcon-v5"):
        s = summarize(load_vehicle(name))
        assert flight_problems(s) == []
        inertia = s.vehicle.inertia.diagonal()
        for k, axis in enumerate(("roll", "pitch", "yaw")):
            least = min(abs(x) for x in s.empty.authority_nm[axis])
            assert least > 2 * MIN_ANGULAR_ACCELERATION * inertia[k], (name, axis)
