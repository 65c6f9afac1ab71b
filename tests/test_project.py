"""rotortune init: a project folder from a bundled vehicle or the blank template."""
from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from rotortune.airframe.vehicle import load_vehicle
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.pipeline.project import init_project

runner = CliRunner()


def test_init_from_kruk_loads_and_its_bench_files_fit(tmp_path):
    folder = tmp_path / "my-uav"
    r = runner.invoke(app, ["init", str(folder), "--from", "kruk", "--json"])
    assert r.exit_code == 0, r.output
    files = json.loads(r.stdout)["files"]
    assert {"vehicle.yaml", "README.md", "models/coaxial.json", "bench/single_21.0v.csv",
            "logs/README.md"} <= set(files)
    v = load_vehicle(folder / "vehicle.yaml")
    assert v.name == "Kruk" and v.path.parent == folder and len(v.units) == 6
    assert "rotortune tune" in (folder / "README.md").read_text()
    bench = sorted(str(p) for p in (folder / "bench").glob("single_*.csv"))
    r = runner.invoke(app, ["bench", "fit", *bench, "--out", str(folder / "models" / "s.json"),
                            "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["thrust"]["r2"] > 0.99
    assert not [p for p in tmp_path.iterdir() if p.name != "my-uav"]  # no temporaries


def test_init_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    r = runner.invoke(app, ["init", str(tmp_path), "--from", "falcon-v5"])
    assert r.exit_code == 1 and "not an empty folder" in r.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert load_vehicle(init_project(empty, "falcon-v5") / "vehicle.yaml").name == "Falcon V5"
    with pytest.raises(InputError, match="unknown source"):
        init_project(tmp_path / "x", "nope")


def test_blank_template_fails_validation_until_filled(tmp_path):
    folder = init_project(tmp_path / "blank", "blank")
    with pytest.raises(InputError) as e:
        load_vehicle(folder / "vehicle.yaml")
    assert "mass_kg" in str(e.value) and "FILL IN" in str(e.value)
    r = runner.invoke(app, ["vehicle", "show", str(folder / "vehicle.yaml")])
    assert r.exit_code == 1 and "FILL IN" in r.stderr and "Traceback" not in r.output
    text = (folder / "vehicle.yaml").read_text()
    filled = (text.replace('"FILL IN: total mass in kg"', "2.0")
              .replace('"FILL IN: roll inertia in kg·m²"', "0.02")
              .replace('"FILL IN: pitch inertia in kg·m²"', "0.02")
              .replace('"FILL IN: yaw inertia in kg·m²"', "0.03"))
    (folder / "vehicle.yaml").write_text(filled)
    with pytest.raises(InputError, match="battery.cells"):  # the next one to fill
        load_vehicle(folder / "vehicle.yaml")
