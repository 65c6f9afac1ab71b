"""Tests of rotortune.propulsion.fit against the synthetic bench generator and real data.

The reference is the generator's noise-free truth (`unit_truth`) at the inputs the bench
recorded, measured (noisy) voltage included, since those are the inputs the model sees. A good
fit leaves an error against it of the order of the noise level or below.
"""
from __future__ import annotations

import numpy as np
import pytest

from cases import shared_data
from rotortune.bench.data import load_bench
from rotortune.core.errors import InputError
from rotortune.propulsion.fit import fit_unit
from rotortune.propulsion.inverse import duty_for_thrust
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel


def rmse(e) -> float:
    e = np.asarray(e, dtype=float)
    return float(np.sqrt(np.mean(e * e)))


def truth_error(model, bench, output) -> float:
    """RMSE of the model against the generator's noise-free truth at the data's inputs."""
    truth = getattr(bench.truth(), output)
    return rmse(model.evaluate(bench.data.inputs(), output) - truth)


# --- accuracy against the generator ---------------------------------------------------------

def test_single_unit_fit_within_noise_of_the_truth(single_bench, single_fit):
    assert isinstance(single_fit, PolynomialModel) and single_fit.kind == "single"
    assert single_fit.orders == (3, 1)
    noise = single_bench.noise
    assert truth_error(single_fit, single_bench, "thrust_n") <= 1.5 * noise.thrust_n
    assert truth_error(single_fit, single_bench, "torque_nm") <= 1.5 * noise.torque_nm
    assert truth_error(single_fit, single_bench, "current_a") <= 1.5 * noise.current_a


@pytest.mark.parametrize("fixture", ["coaxial_auto_fit", "coaxial_ts_fit", "coaxial_poly_fit"])
def test_coaxial_unit_fits_within_noise_of_the_truth(coaxial_bench, request, fixture):
    model = request.getfixturevalue(fixture)
    assert model.kind == "coaxial"
    noise = coaxial_bench.noise
    assert truth_error(model, coaxial_bench, "thrust_n") <= 1.5 * noise.thrust_n
    assert truth_error(model, coaxial_bench, "torque_nm") <= 1.5 * noise.torque_nm


def test_families_requested(coaxial_ts_fit, coaxial_poly_fit):
    assert isinstance(coaxial_ts_fit, TakagiSugenoModel) and coaxial_ts_fit.rules == 6
    assert isinstance(coaxial_poly_fit, PolynomialModel)
    assert coaxial_poly_fit.orders == (3, 3, 1)
    assert "candidates" not in coaxial_ts_fit.report  # one family asked for: no contest
    assert coaxial_ts_fit.report["rules"] == 6


def test_coaxial_auto_compares_both_families(coaxial_auto_fit, coaxial_ts_fit,
                                             coaxial_poly_fit):
    cands = coaxial_auto_fit.report["candidates"]
    assert sorted(c["family"] for c in cands) == ["polynomial", "takagi-sugeno"]
    assert sum(c["chosen"] for c in cands) == 1
    chosen = next(c for c in cands if c["chosen"])
    other = next(c for c in cands if not c["chosen"])
    # the lower held-out error wins, unless the polynomial is within the spread of the
    # per-fold differences across the Takagi-Sugeno seeds and the folds (recomputed here)
    ts = next(c for c in cands if c["family"] == "takagi-sugeno")
    poly = next(c for c in cands if c["family"] == "polynomial")
    diff = np.array(ts["fold_rmse_n"]) - np.array(poly["fold_rmse_n"])[0]
    gain = poly["heldout_rmse_n"] - ts["heldout_rmse_n"]
    if gain > 0:
        assert ts["seeds"] == 3 and diff.shape == (3, 3)
        assert ts["heldout_rmse_n"] == pytest.approx(
            np.mean([np.sqrt(np.mean(np.square(r))) for r in ts["fold_rmse_n"]]), rel=0.2)
        want = "polynomial" if gain <= np.std(diff, ddof=1) else "takagi-sugeno"
    else:
        want = "polynomial"
    assert chosen["family"] == want, (cands, gain)
    if want == "polynomial" and gain > 0:
        assert any("within the spread" in a for a in coaxial_auto_fit.report["assumptions"])
    else:
        assert chosen["heldout_rmse_n"] <= other["heldout_rmse_n"]
    assert coaxial_auto_fit.family == chosen["family"]
    assert coaxial_auto_fit.report["family"] == chosen["family"]
    # the held-out errors are those of each family fitted on its own
    by_family = {c["family"]: c["heldout_rmse_n"] for c in cands}
    first_seed = [e["rmse_n"] for e in coaxial_ts_fit.report["thrust"]["lovo_by_level"]]
    np.testing.assert_allclose(ts["fold_rmse_n"][0], first_seed, rtol=1e-12)
    assert by_family["polynomial"] == pytest.approx(
        coaxial_poly_fit.report["thrust"]["lovo_rmse_n"], rel=1e-12)
    assert any(a.startswith("model chosen by leave-one-voltage-level-out")
               for a in coaxial_auto_fit.report["assumptions"])


def test_single_unit_has_no_family_contest(single_fit):
    assert "candidates" not in single_fit.report
    assert single_fit.report["family"] == "polynomial"


# --- the report ------------------------------------------------------------------------------

@pytest.mark.parametrize("bench_name, fit_name", [("single_bench", "single_fit"),
                                                  ("coaxial_bench", "coaxial_auto_fit")])
def test_report_fields(request, bench_name, fit_name):
    bench, model = request.getfixturevalue(bench_name), request.getfixturevalue(fit_name)
    r = model.report
    data = bench.data
    assert r["kind"] == data.kind and r["rows"] == len(data)
    assert r["validation"] == "leave-one-voltage-level-out"
    np.testing.assert_allclose(r["voltages_v"], [21.0, 23.1, 25.2], atol=0.6)  # sagged
    x = data.inputs()
    assert r["validity"]["lower"] == pytest.approx(list(x.min(axis=0)), abs=0)
    assert r["validity"]["upper"] == pytest.approx(list(x.max(axis=0)), abs=0)
    assert r["validity"]["inputs"] == list(model.inputs)
    assert r["monotone"] is True
    for short, sfx, y in (("thrust", "n", data.thrust_n), ("torque", "nm", data.torque_nm),
                          ("current", "a", data.current_a)):
        entry = r[short]
        e = model.evaluate(x, f"{short}_{sfx}") - y
        assert entry[f"rmse_{sfx}"] == pytest.approx(rmse(e), rel=1e-12)
        assert entry[f"max_err_{sfx}"] == pytest.approx(np.abs(e).max(), rel=1e-12)
        assert entry["r2"] == pytest.approx(1 - np.sum(e**2) / np.sum((y - y.mean())**2),
                                            rel=1e-12)
        assert entry["r2"] > 0.99
        lovo = entry[f"lovo_rmse_{sfx}"]
        assert lovo is not None and lovo >= entry[f"rmse_{sfx}"]
        levels = entry["lovo_by_level"]
        assert [lv["voltage_v"] for lv in levels] == r["voltages_v"]
        per_level = np.array([lv[f"rmse_{sfx}"] for lv in levels])
        # the pooled held-out RMSE is the row-weighted mean square of the per-level ones
        level, _ = data.voltage_levels()
        counts = np.bincount(level)
        assert lovo == pytest.approx(np.sqrt(np.sum(counts * per_level**2) / counts.sum()),
                                     rel=1e-12)
    assert [s["file"] for s in r["sources"]] == [p.name for p in bench.files]
    assert all(len(s["sha256"]) == 64 for s in r["sources"])


def test_lovo_refits_without_each_level(single_bench, single_fit):
    """Each level's held-out error, redone with an independent least-squares fit."""
    data = single_bench.data
    level, level_v = data.voltage_levels()
    assert len(level_v) == 3
    x = data.inputs()
    d, v = x[:, 0], x[:, 1]
    design = np.column_stack([d**i * v**j for i in range(4) for j in range(2)])
    entries = single_fit.report["thrust"]["lovo_by_level"]
    linear = []
    for k, entry in enumerate(entries):
        train, test = level != k, level == k
        coef = np.linalg.lstsq(design[train], data.thrust_n[train], rcond=None)[0]
        # beyond the training voltages: evaluated at the nearest, scaled by (V / V_edge)^2
        vc = np.clip(v[test], v[train].min(), v[train].max())
        dt = d[test]
        near = np.column_stack([dt**i * vc**j for i in range(4) for j in range(2)])
        held = rmse(near @ coef * (v[test] / vc) ** 2 - data.thrust_n[test])
        assert entry["rmse_n"] == pytest.approx(held, rel=1e-6)
        linear.append(rmse(design[test] @ coef - data.thrust_n[test]))
    # leaving out an end level extrapolates in voltage: the voltage rule does so better than
    # the polynomial's own (linear) voltage term would
    for k in (0, 2):
        assert entries[k]["rmse_n"] < 0.8 * linear[k], (entries, linear)


def test_one_battery_falls_back_to_cross_validation(tmp_path, make_bench, single_bench):
    bench = make_bench(tmp_path, single_bench.motors, single_bench.noise, (23.1,), seed=7)
    model = fit_unit(bench.data)
    r = model.report
    assert model.orders == (3, 0)
    assert any("voltage order 1 cannot be identified, fitted order 0" in a
               for a in r["assumptions"])
    assert r["validation"] == "5-fold cross-validation"
    assert r["thrust"]["lovo_rmse_n"] is None and "lovo_by_level" not in r["thrust"]
    assert r["thrust"]["cv_rmse_n"] >= r["thrust"]["rmse_n"]
    assert truth_error(model, bench, "thrust_n") <= 1.5 * bench.noise.thrust_n


def test_fit_unit_rejects_takagi_sugeno_for_single_units(single_bench):
    with pytest.raises(InputError) as exc:
        fit_unit(single_bench.data, family="takagi-sugeno")
    assert exc.value.field == "family"


# --- real bench data ------------------------------------------------------------------------

@pytest.mark.parametrize("unit", ["a1", "c3", "k6"])
def test_rcbenchmark_1520_real_data(unit):
    real_bench = shared_data("bench", "rcbenchmark-1520")
    files = [real_bench / f"{unit}_7.csv", real_bench / f"{unit}_11.csv"]
    data = load_bench(files)
    assert data.kind == "single"
    model = fit_unit(data)
    r = model.report
    assert len(r["voltages_v"]) == 2
    assert r["validation"] == "leave-one-voltage-level-out"
    assert model.orders == (3, 1)
    assert r["thrust"]["r2"] >= 0.98
    assert r["torque"] is None  # this stand has no torque cell
    assert r["current"]["r2"] >= 0.95
    assert len(r["thrust"]["lovo_by_level"]) == 2
    # the model is usable as an inverse across the box
    v = 0.5 * (model.validity.lower[1] + model.validity.upper[1])
    t = model.thrust([0.3, 0.6, 0.9], v)
    np.testing.assert_allclose(model.thrust(duty_for_thrust(model, t, v), v), t, rtol=1e-8)


def test_auto_falls_back_to_the_polynomial_on_few_coaxial_points(make_bench, coaxial_bench,
                                                                 tmp_path):
    g = np.linspace(0.0, 1.0, 4)
    few = make_bench(tmp_path, coaxial_bench.motors, coaxial_bench.noise, (25.2, 21.0),
                     duties=np.array([(a, b) for a in g for b in g]))  # 32 points < 48
    model = fit_unit(few.data, orders=(2, 2, 1))
    assert model.family == "polynomial" and "candidates" not in model.report
    assert any("takagi-sugeno model not fitted" in a for a in model.report["assumptions"])
    assert any("two voltage levels" in a for a in model.report["assumptions"])
    with pytest.raises(InputError, match="too few"):
        fit_unit(few.data, family="takagi-sugeno")
