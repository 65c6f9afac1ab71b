"""Vehicle files: validation with located errors, loading of models, geometry."""
from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml

from cases import quad_x_doc, square_law_coaxial, square_law_single, write_vehicle
from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError


@pytest.fixture
def quad(tmp_path):
    return tmp_path, quad_x_doc(), {"single": square_law_single(20.0, 0.4)}


def _error(tmp_path, doc, models) -> InputError:
    path = write_vehicle(tmp_path, doc, models)
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert str(path) in str(info.value)
    return info.value


def test_quad_loads_with_arms_relative_to_centre_of_mass(quad):
    folder, doc, models = quad
    doc["center_of_mass_m"] = [0.01, -0.02, 0.03]
    v = load_vehicle(write_vehicle(folder, doc, models))
    assert v.n_motors == 4 and v.mass_kg == 2.0
    np.testing.assert_allclose(v.units[0].arm_m, [0.19, 0.22, -0.03])
    np.testing.assert_allclose(v.units[0].axis, [0, 0, -1])
    assert [u.spin_sign[0] for u in v.units] == [-1, -1, 1, 1]


def test_thrust_axis_is_normalised(quad):
    folder, doc, models = quad
    doc["units"][0]["axis"] = [0.0, 3.0, -4.0]
    v = load_vehicle(write_vehicle(folder, doc, models))
    np.testing.assert_allclose(v.units[0].axis, [0, 0.6, -0.8])


@pytest.mark.parametrize("mutate, field, words", [
    (lambda d: d.update(mass_kg=0), "mass_kg", "greater than 0"),
    (lambda d: d["inertia_kgm2"].update(xy=0.03), "inertia_kgm2", "positive definite"),
    (lambda d: d["inertia_kgm2"].update(zz=0.05), "inertia_kgm2", "triangle inequality"),
    (lambda d: d["units"][2].update(motors=[5]), "(top)", "contiguous from 0"),
    (lambda d: d["units"][1].update(name="m0"), "(top)", "unique"),
    (lambda d: d["units"][1].update(spin=["cw", "ccw"]), "units[1]", "spin"),
    (lambda d: d["units"][3].update(axis=[0, 0, 0]), "units[3].axis", "non-zero"),
    (lambda d: d["units"][0].update(position_m=[0.1, 0.2]), "units[0].position_m", ""),
    (lambda d: d.update(pwm_us={"min": 1900, "max": 1100}), "pwm_us", "must exceed"),
    (lambda d: d["battery"].update(voltage_empty_v=17.5), "battery", "below voltage_full_v"),
    (lambda d: d["battery"].update(cells=6), "battery", "per cell"),
    (lambda d: d.update(loop_rat_hz=400), "loop_rat_hz", "unknown field"),
    (lambda d: d.pop("battery"), "battery", "required field is missing"),
    (lambda d: d["units"][0].update(kind="quad"), "units[0].kind", "single"),
])
def test_invalid_fields_are_named(quad, mutate, field, words):
    folder, doc, models = quad
    doc = copy.deepcopy(doc)
    mutate(doc)
    exc = _error(folder, doc, models)
    assert exc.field == field
    assert words in str(exc)
    assert exc.line is not None


def test_error_line_points_at_the_field(quad):
    folder, doc, models = quad
    doc["units"][2]["axis"] = [0, 0, 0]
    path = write_vehicle(folder, doc, models)
    lines = path.read_text().splitlines()
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert "axis" in lines[info.value.line - 1]


def test_model_file_problems_are_located(quad):
    folder, doc, models = quad
    doc["units"][1]["model"] = "models/missing.json"
    exc = _error(folder, doc, models)
    assert exc.field == "units[1].model" and "not found" in str(exc)
    doc["units"][1]["model"] = "models/coax.json"
    models = dict(models, coax=square_law_coaxial(20.0, 0.4))
    exc = _error(folder, doc, models)
    assert "single but its model" in str(exc)


def test_bad_yaml_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_vehicle(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nunits: [\n  {a: 1\n")
    with pytest.raises(InputError) as info:
        load_vehicle(bad)
    assert "not valid YAML" in str(info.value) and info.value.line is not None
    bad.write_text("- just\n- a list\n")
    with pytest.raises(InputError, match="mapping"):
        load_vehicle(bad)


@pytest.mark.parametrize("name", ["kruk", "falcon-v5"])
def test_bundled_vehicles_load(name):
    v = load_vehicle(name)
    assert v.n_motors == 8
    assert sorted(m for u in v.units for m in u.spec.motors) == list(range(8))


def test_bundled_vehicles_match_their_description():
    falcon, kruk = load_vehicle("falcon-v5"), load_vehicle("kruk")
    assert falcon.mass_kg == 2.7 and all(u.kind == "coaxial" for u in falcon.units)
    arms = np.array([u.arm_m[:2] for u in falcon.units])
    np.testing.assert_allclose(np.abs(arms), np.broadcast_to(np.abs(arms[0]), arms.shape))
    kinds = [u.kind for u in kruk.units]
    assert kinds.count("single") == 4 and kinds.count("coaxial") == 2
    arms = np.array([u.arm_m for u in kruk.units])
    assert not np.allclose(arms[:, 0], -arms[::-1, 0])  # front/rear asymmetric


def test_controller_gains_are_typed(quad):
    folder, doc, models = quad
    doc["controller"] = {"roll": {"angle": {"p": 6.0}, "rate": {"p": 0.1, "dd": 0.1}}}
    exc = _error(folder, doc, models)
    assert exc.field == "controller.roll.rate.dd"
    doc["controller"] = yaml.safe_load("{roll: {angle: {p: 6}, rate: {p: 0.1, d: 0.002}}}")
    v = load_vehicle(write_vehicle(folder, doc, models))
    assert v.spec.controller.roll.rate.d == 0.002 and v.spec.controller.roll.rate.i == 0.0
