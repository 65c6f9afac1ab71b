"""`rotortune model eval`: a model at one point, against the model itself and by hand."""
from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.cli import app
from rotortune.pipeline.reference import reference_folder
from rotortune.propulsion.model_file import load_model
from rotortune.propulsion.query import model_point

MODELS = reference_folder("kruk") / "models"
runner = CliRunner()


def run(*args):
    r = runner.invoke(app, ["model", "eval", *map(str, args)])
    return r.exit_code, r.stdout, r.stderr


def test_json_is_the_model_at_that_point():
    code, stdout, _ = run(MODELS / "coaxial.json", "--duty", "0.6,0.4", "--voltage", "23.1",
                          "--json")
    assert code == 0
    p = json.loads(stdout)
    m = load_model(MODELS / "coaxial.json")
    x = np.array([[0.6, 0.4, 23.1]])
    for out in ("thrust_n", "torque_nm", "current_a"):
        assert p[out] == pytest.approx(float(m.evaluate(x, out)[0]), rel=1e-12)
    assert p["extrapolated"] is False and p["reasons"] == []
    assert len(p["rpm"]) == 2 and p["rpm"][0] > 1000


def test_voltage_beyond_the_bench_is_flagged_with_the_rule():
    m = load_model(MODELS / "single.json")
    hi = m.validity.upper[-1]
    p = model_point(m, (0.8,), 27.0)
    assert p["extrapolated"] and "above the bench's" in p["reasons"][0]
    # by hand: the model at its highest voltage, times (27 / V_edge)^2
    assert p["thrust_n"] == pytest.approx(float(m.thrust(0.8, hi)[0]) * (27.0 / hi) ** 2,
                                          rel=1e-12)


def test_diagonal_only_coaxial_says_the_split_is_extrapolated(tmp_path):
    from rotortune.propulsion.model import ValidityBox
    from rotortune.propulsion.model_file import save_model

    m = load_model(MODELS / "coaxial.json")
    d = np.linspace(0, 1, 11)
    diag = ValidityBox.of(np.column_stack([d, d, np.full(11, 23.0)]))
    path = save_model(type(m)(m.kind, diag, {}, m.centres, m.widths, m.voltage_ref_v,
                              m.consequents), tmp_path / "diag.json")
    code, stdout, _ = run(path, "--duty", "0.7,0.5", "--voltage", "23", "--json")
    p = json.loads(stdout)
    assert code == 0 and p["extrapolated"]
    assert "0.141 from the measured pairs" in p["reasons"][0]  # |0.7 - 0.5| / sqrt(2)
    assert "along one line only" in p["reasons"][0]
    code, stdout, _ = run(path, "--duty", "0.5,0.5", "--voltage", "23")
    assert code == 0 and "no extrapolation" in stdout


@pytest.mark.parametrize("args, message", [
    (("--duty", "0.5", "--voltage", "23"), "a coaxial unit takes 2 duties"),
    (("--duty", "0.5,1.5", "--voltage", "23"), "duties must lie in [0, 1]"),
    (("--duty", "0.5,x", "--voltage", "23"), "is not 2 comma-separated numbers"),
    (("--duty", "0.5,0.5", "--voltage", "-3"), "positive number of volts"),
])
def test_bad_points_are_refused_by_name(args, message):
    code, _, stderr = run(MODELS / "coaxial.json", *args)
    assert code == 1 and message in stderr


def test_a_file_that_is_not_a_model(tmp_path):
    bad = tmp_path / "m.json"
    bad.write_text('{"schema": "other"}', encoding="utf-8")
    code, _, stderr = run(bad, "--duty", "0.5", "--voltage", "23")
    assert code == 1 and "m.json" in stderr and "schema" in stderr
