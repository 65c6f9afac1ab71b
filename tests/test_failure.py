"""Unit out (`rotortune vehicle failure`): each single-motor failure against hand-derivable
facts: a quadrotor that loses a motor cannot hold yaw but can hover spinning on the opposite
pair; a coaxial unit's survivor lifts what its model says alone."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.airframe.failure import failure_cases
from rotortune.airframe.vehicle import bundled_vehicle_path, load_vehicle
from rotortune.cli import app
from rotortune.core.units import G0

runner = CliRunner()


def quad(tmp_path, mass_kg: float):
    """An X quadrotor of Kruk's single units, arms 0.3 m, alternate spins."""
    src = bundled_vehicle_path("kruk").parent
    (tmp_path / "models").mkdir(parents=True)
    shutil.copy(src / "models" / "single.json", tmp_path / "models" / "single.json")
    units = []
    for k, (x, y, spin) in enumerate([(0.3, 0.3, "ccw"), (-0.3, -0.3, "ccw"),
                                      (0.3, -0.3, "cw"), (-0.3, 0.3, "cw")]):
        units.append(f"  - {{name: m{k}, kind: single, model: models/single.json, "
                     f"position_m: [{x}, {y}, 0.0], motors: [{k}], spin: {spin}}}")
    text = (f"name: quad\nmass_kg: {mass_kg}\n"
            "inertia_kgm2: {xx: 0.05, yy: 0.05, zz: 0.09}\n"
            "battery: {cells: 6, voltage_full_v: 25.2, voltage_empty_v: 21.0}\n"
            "units:\n" + "\n".join(units) + "\n")
    path = tmp_path / "quad.yaml"
    path.write_text(text, encoding="utf-8")
    return load_vehicle(path)


def test_a_quad_without_one_motor_cannot_hold_yaw_but_hovers_spinning(tmp_path):
    probe = quad(tmp_path / "probe", 1.0)
    t_max = float(probe.units[0].model.thrust(np.ones(1), 21.0)[0])  # one rotor, empty
    # two rotors lift 1.4 x the weight at empty battery: the opposite pair can carry it
    v = quad(tmp_path / "q", 2 * t_max / (1.4 * G0))
    cases = failure_cases(v)
    assert [c.motor for c in cases] == [0, 1, 2, 3]
    for c in cases:
        for p in (c.full, c.empty):
            assert not p.hover  # three rotors cannot balance roll, pitch and yaw at once
            assert p.hover_yawing  # the opposite rotor idles, the other pair lifts, it spins
            assert p.authority_nm["roll"] == (None, None)
    # too heavy for two rotors: not even spinning
    heavy = quad(tmp_path / "h", 2 * t_max / (0.9 * G0))
    assert not any(c.empty.hover_yawing for c in failure_cases(heavy))


def test_a_coaxial_survivor_lifts_what_its_model_gives_alone():
    kruk = load_vehicle("kruk")
    full = kruk.spec.battery.voltage_full_v
    front = next(u for u in kruk.units if u.name == "front")
    pair = float(front.model.thrust(np.ones((1, 2)), full)[0])
    nominal = sum(float(u.model.thrust(np.ones((1, u.model.n_motors)), full)[0])
                  for u in kruk.units)
    for case in failure_cases(kruk, unit="front"):
        alone = np.array([[0.0, 1.0]]) if case.rotor == "upper" else np.array([[1.0, 0.0]])
        survivor = float(front.model.thrust(alone, full)[0])
        assert 0.3 * pair < survivor < 0.8 * pair  # one rotor of a pair: less than the pair
        assert case.full.max_thrust_n == pytest.approx(nominal - pair + survivor, rel=1e-9)
        assert case.full.hover and case.empty.hover


def test_losing_a_side_unit_halves_the_roll_authority_towards_it():
    kruk = load_vehicle("kruk")
    (case,) = failure_cases(kruk, unit="front-right")
    nominal = 20.64
    neg, pos = case.full.authority_nm["roll"]
    # the lost unit sat on the right (y > 0): rolling right needs it less, left more
    assert abs(neg) < 0.6 * nominal and pos == pytest.approx(nominal, rel=0.01)


def test_cli_table_json_and_bad_options():
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert len(s["cases"]) == 8 and s["assumptions"]
    assert {"hover", "hover_yawing", "authority_nm", "thrust_to_weight"} <= set(
        s["cases"][0]["battery_empty"])
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "front", "--motor", "lower"])
    assert r.exit_code == 0 and "front" in r.stdout and "lower" in r.stdout
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "nose"])
    assert r.exit_code == 1 and "front-right" in r.stderr  # names the units
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "rear-left", "--motor",
                            "upper"])
    assert r.exit_code == 1 and "single" in r.stderr
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--motor", "middle"])
    assert r.exit_code == 2
