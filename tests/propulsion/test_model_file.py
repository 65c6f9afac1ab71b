"""Tests of rotortune.propulsion.model_file: unit-model JSON, exact round trip, clear errors.

Also the validity box (`extrapolated`), whose bounds the file carries.
"""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from rotortune.core.errors import InputError
from rotortune.propulsion.inverse import duty_for_thrust
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.model_file import (
    SCHEMA,
    SCHEMA_VERSION,
    load_model,
    model_from_dict,
    model_to_dict,
    save_model,
)
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

SINGLE_BOX = ValidityBox((0.0, 21.0), (1.0, 25.2))
COAXIAL_BOX = ValidityBox((0.0, 0.0, 21.0), (1.0, 1.0, 25.2))


def hand_polynomial() -> PolynomialModel:
    # awkward floats: round trip must keep every bit
    rng = np.random.default_rng(0)
    coef = {k: rng.normal(0, 1, (4, 2)) / 3.0 for k in ("thrust_n", "torque_nm")}
    return PolynomialModel("single", SINGLE_BOX, {}, (3, 1), coef)


def hand_takagi_sugeno() -> TakagiSugenoModel:
    rng = np.random.default_rng(1)
    return TakagiSugenoModel("coaxial", COAXIAL_BOX, {}, rng.uniform(0, 1, (3, 2)),
                             rng.uniform(0.1, 0.4, (3, 2)), 23.1 / 7 * 7,
                             {"thrust_n": rng.normal(0, 1, (3, 4)) / 7.0})


def grid(kind, n=500, seed=2):
    rng = np.random.default_rng(seed)
    d = rng.uniform(-0.2, 1.2, (n, 1 if kind == "single" else 2))
    return np.column_stack([d, rng.uniform(20.0, 26.0, n)])


def assert_same_parameters(a, b):
    assert type(a) is type(b)
    assert (a.kind, a.family, a.outputs, a.inputs) == (b.kind, b.family, b.outputs, b.inputs)
    assert a.validity == b.validity
    if isinstance(a, PolynomialModel):
        assert a.orders == b.orders
        for k in a.outputs:
            np.testing.assert_array_equal(a.coefficients[k], b.coefficients[k])
            assert a.coefficients[k].shape == b.coefficients[k].shape
    else:
        np.testing.assert_array_equal(a.centres, b.centres)
        np.testing.assert_array_equal(a.widths, b.widths)
        assert a.voltage_ref_v == b.voltage_ref_v
        for k in a.outputs:
            np.testing.assert_array_equal(a.consequents[k], b.consequents[k])


def assert_same_evaluation(a, b):
    x = grid(a.kind)
    for k in a.outputs:
        np.testing.assert_array_equal(a.evaluate(x, k), b.evaluate(x, k))  # bit for bit


# --- document and round trip ---------------------------------------------------------------

def test_file_is_json_with_schema(tmp_path):
    path = save_model(hand_polynomial(), tmp_path / "unit.json")
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["schema"] == SCHEMA == "rotortune.unit-model"
    assert doc["schema_version"] == SCHEMA_VERSION == 1
    assert doc["kind"] == "single" and doc["family"] == "polynomial"
    assert doc["inputs"] == ["duty", "voltage_v"]
    assert doc["outputs"] == ["thrust_n", "torque_nm"]
    assert doc["validity"] == {"lower": [0.0, 21.0], "upper": [1.0, 25.2]}
    assert doc["parameters"]["orders"] == [3, 1]
    assert [p.name for p in tmp_path.iterdir()] == ["unit.json"]  # no temporary left


@pytest.mark.parametrize("make", [hand_polynomial, hand_takagi_sugeno])
def test_hand_made_models_round_trip_exactly(tmp_path, make):
    m = make()
    back = load_model(save_model(m, tmp_path / "m.json"))
    assert_same_parameters(m, back)
    assert_same_evaluation(m, back)
    assert back.report == {}


@pytest.mark.parametrize("fixture", ["single_fit", "coaxial_ts_fit", "coaxial_poly_fit"])
def test_fitted_models_round_trip_with_report(tmp_path, request, fixture):
    m = request.getfixturevalue(fixture)
    path = save_model(m, tmp_path / "m.json")
    back = load_model(path)
    assert_same_parameters(m, back)
    assert_same_evaluation(m, back)
    assert back.report == json.loads(json.dumps(m.report))
    assert back.report["thrust"]["rmse_n"] == m.report["thrust"]["rmse_n"]
    assert back.report["assumptions"] == m.report["assumptions"]
    np.testing.assert_array_equal(duty_for_thrust(back, [1.0, 5.0], 23.0),
                                  duty_for_thrust(m, [1.0, 5.0], 23.0))
    # saving the loaded model writes the same file
    assert save_model(back, tmp_path / "again.json").read_text() == path.read_text()


def test_report_is_made_json_safe(tmp_path):
    m = hand_polynomial()
    object.__setattr__(m, "report", {"nan": float("nan"), "inf": np.float64(np.inf),
                                     "f": np.float64(1.25), "i": np.int64(3),
                                     "a": np.array([1.5, 2.0]), "t": (1, "x")})
    text = save_model(m, tmp_path / "m.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert load_model(tmp_path / "m.json").report == {"nan": None, "inf": None, "f": 1.25,
                                                      "i": 3, "a": [1.5, 2.0], "t": [1, "x"]}


# --- errors --------------------------------------------------------------------------------

def doc_of(model):
    return json.loads(json.dumps(model_to_dict(model)))


def load_doc(tmp_path, doc):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc, indent=1), encoding="utf-8")  # NaN/Infinity allowed
    return load_model(path)


def _set(doc, keys, value):
    """Set the field at `keys` to `value`; None deletes it."""
    d = doc
    for k in keys[:-1]:
        d = d[k]
    if value is None:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value
    return doc


POLY_CASES = {
    "wrong schema": (("schema",), "rotortune.vehicle", "schema"),
    "newer schema_version": (("schema_version",), 2, "schema_version"),
    "schema_version not an integer": (("schema_version",), "1", "schema_version"),
    "wrong kind": (("kind",), "triple", "kind"),
    "wrong family": (("family",), "spline", "family"),
    "validity not an object": (("validity",), [0, 1], "validity"),
    "validity lower too short": (("validity", "lower"), [0.0], "validity.lower"),
    "validity upper not numbers": (("validity", "upper"), ["a", "b"], "validity.upper"),
    "validity lower NaN": (("validity", "lower"), [float("nan"), 21.0], "validity.lower"),
    "validity upper infinite": (("validity", "upper"), [1.0, float("inf")], "validity.upper"),
    "parameters not an object": (("parameters",), [1, 2], "parameters"),
    "coefficients wrong size": (("parameters", "coefficients", "thrust_n"), [[1.0, 2.0]],
                                "parameters"),
    "coefficients not numbers": (("parameters", "coefficients", "thrust_n"), "abc",
                                 "parameters"),
    "orders not a list": (("parameters", "orders"), None, "parameters"),
    "orders of a coaxial unit": (("parameters", "orders"), [1, 1, 1], "parameters.orders"),
    "no thrust": (("parameters", "coefficients"), {}, "parameters"),
    "coefficient NaN": (("parameters", "coefficients", "torque_nm", 2, 1), float("nan"),
                        "parameters"),
    "coefficient infinite": (("parameters", "coefficients", "thrust_n", 0, 0), float("-inf"),
                             "parameters"),
}

TS_CASES = {
    "centres wrong size": (("parameters", "centres"), [[0.1, 0.2]], "parameters"),
    "no widths": (("parameters", "widths"), None, "parameters"),
    "centre NaN": (("parameters", "centres", 0, 1), float("nan"), "parameters"),
    "consequent NaN": (("parameters", "consequents", "thrust_n", 1, 2), float("nan"),
                       "parameters"),
    "voltage_ref infinite": (("parameters", "voltage_ref_v"), float("inf"), "parameters"),
    "voltage_ref not a number": (("parameters", "voltage_ref_v"), "x", "parameters"),
}


@pytest.mark.parametrize("case", list(POLY_CASES))
def test_polynomial_document_errors_name_the_field(tmp_path, case):
    keys, value, field = POLY_CASES[case]
    doc = _set(doc_of(hand_polynomial()), keys, value)
    with pytest.raises(InputError) as exc:
        load_doc(tmp_path, doc)
    assert exc.value.field == field
    assert exc.value.file == str(tmp_path / "bad.json")
    assert f"field '{field}'" in str(exc.value)


@pytest.mark.parametrize("case", list(TS_CASES))
def test_takagi_sugeno_document_errors_name_the_field(tmp_path, case):
    keys, value, field = TS_CASES[case]
    doc = _set(doc_of(hand_takagi_sugeno()), keys, value)
    with pytest.raises(InputError) as exc:
        load_doc(tmp_path, doc)
    assert exc.value.field == field


def test_newer_schema_version_says_so(tmp_path):
    with pytest.raises(InputError, match="newer rotortune"):
        load_doc(tmp_path, _set(doc_of(hand_polynomial()), ("schema_version",), 7))


def test_missing_validity_names_the_field(tmp_path):
    doc = _set(doc_of(hand_polynomial()), ("validity",), None)
    with pytest.raises(InputError) as exc:
        load_doc(tmp_path, doc)
    assert exc.value.field == "validity"


def test_takagi_sugeno_file_of_a_single_unit_is_rejected(tmp_path):
    doc = doc_of(hand_takagi_sugeno())
    doc["kind"] = "single"
    doc["validity"] = {"lower": [0.0, 21.0], "upper": [1.0, 25.2]}
    with pytest.raises(InputError) as exc:
        load_doc(tmp_path, doc)
    assert exc.value.field == "kind"


def test_top_level_not_an_object(tmp_path):
    with pytest.raises(InputError) as exc:
        load_doc(tmp_path, [1, 2, 3])
    assert exc.value.field == "(top)"
    with pytest.raises(InputError) as exc:
        model_from_dict("text")
    assert exc.value.field == "(top)" and exc.value.file is None


def test_model_from_dict_does_not_touch_its_input():
    doc = doc_of(hand_takagi_sugeno())
    before = copy.deepcopy(doc)
    model_from_dict(doc)
    assert doc == before


def test_invalid_json_gives_the_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n "schema": "rotortune.unit-model",\n "schema_version": 1,\n'
                    ' "kind": "single"\n "family": "polynomial"\n}\n', encoding="utf-8")
    with pytest.raises(InputError, match="not valid JSON") as exc:
        load_model(path)
    assert exc.value.line == 5
    assert str(exc.value).startswith(f"{path}:5: ")


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found") as exc:
        load_model(tmp_path / "nowhere.json")
    assert exc.value.file == str(tmp_path / "nowhere.json")


def test_save_does_not_write_non_finite_parameters(tmp_path):
    m = hand_polynomial()
    m.coefficients["thrust_n"][0, 0] = np.nan
    with pytest.raises(ValueError):
        save_model(m, tmp_path / "m.json")
    assert list(tmp_path.iterdir()) == []  # nothing half-written


# --- validity box ----------------------------------------------------------------------------

def test_extrapolated_outside_the_validity_box():
    m = hand_polynomial()  # box duty 0..1, 21..25.2 V
    duty = [0.0, 0.5, 1.0, 1.01, -0.01, 0.5, 0.5, 0.5]
    volts = [21.0, 23.0, 25.2, 23.0, 23.0, 20.9, 25.3, 21.0]
    np.testing.assert_array_equal(m.extrapolated(duty, volts),
                                  [False, False, False, True, True, True, True, False])
    c = hand_takagi_sugeno()
    duty = np.array([[0.5, 0.5], [1.0, 0.0], [0.5, 1.2], [-0.1, 0.5], [0.5, 0.5]])
    np.testing.assert_array_equal(c.extrapolated(duty, [23.0, 25.2, 23.0, 23.0, 26.0]),
                                  [False, False, True, True, True])


def test_validity_box_of_points_and_from_fit(single_bench, single_fit):
    x = np.array([[0.2, 11.0], [0.7, 12.5], [0.4, 10.5]])
    box = ValidityBox.of(x)
    assert box == ValidityBox((0.2, 10.5), (0.7, 12.5))
    assert not box.outside(x).any()
    x_data = single_bench.data.inputs()
    assert single_fit.validity == ValidityBox(tuple(x_data.min(axis=0)),
                                              tuple(x_data.max(axis=0)))
    assert not single_fit.extrapolated(single_bench.data.duty[:, 0],
                                       single_bench.data.voltage_v).any()
    assert single_fit.extrapolated([0.5], [single_fit.validity.upper[1] + 0.5]).all()
