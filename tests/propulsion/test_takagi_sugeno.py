"""Tests of rotortune.propulsion.takagi_sugeno.

References: firing strengths computed by hand for two rules, clusters drawn around known
centres, and a known smooth function of (duty_upper, duty_lower, voltage) with added noise.
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.bench.data import BenchData
from rotortune.core.errors import InputError
from rotortune.propulsion.fit import fit_takagi_sugeno, fit_unit
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel, firing, fuzzy_c_means, regressors

CENTRES = np.array([[0.1, 0.2], [0.5, 0.5], [0.9, 0.3], [0.3, 0.9]])
WIDTHS = np.array([[0.1, 0.2], [0.15, 0.15], [0.05, 0.3], [0.2, 0.1]])


def smooth_thrust(x):
    du, dl, v = x.T
    return (du**2 + 0.8 * dl**2 + 0.3 * du * dl) * (v / 15.0) ** 2 * 8.0 + 0.5 * np.sin(2 * du)


def smooth_torque(x):
    du, dl, v = x.T
    return 0.1 * np.tanh(2 * du - 1) - 0.08 * dl**2 * v / 15.0


def grid_inputs(n=9, volts=(14.0, 15.4, 16.8)):
    g = np.linspace(0.0, 1.0, n)
    du, dl, v = (a.ravel() for a in np.meshgrid(g, g, volts, indexing="ij"))
    return np.column_stack([du, dl, v])


def test_firing_matches_hand_computation():
    c = np.array([[0.0, 0.0], [1.0, 0.0]])
    w = np.array([[0.5, 1.0], [0.5, 1.0]])
    z = np.array([[0.25, 0.3], [0.5, -2.0]])
    # rule memberships exp(-(dx/0.5)²/2) (dy is the same for both rules and cancels)
    mu0 = np.exp(-0.5 * (0.25 / 0.5) ** 2)
    mu1 = np.exp(-0.5 * (0.75 / 0.5) ** 2)
    got = firing(z, c, w)
    np.testing.assert_allclose(got[0], [mu0 / (mu0 + mu1), mu1 / (mu0 + mu1)], rtol=1e-14)
    np.testing.assert_allclose(got[1], [0.5, 0.5], rtol=1e-14)


@pytest.mark.parametrize("scale", [1.0, 1e2, 1e4, 1e8])
def test_firing_normalised_far_outside_the_data(scale):
    rng = np.random.default_rng(3)
    z = rng.normal(0.0, scale, (500, 2))
    w = firing(z, CENTRES, WIDTHS)
    assert np.all(np.isfinite(w))
    assert np.all(w >= 0.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-12)


def test_far_point_is_ruled_by_the_nearest_rule_in_width_units():
    # at (50, 0.3) every plain Gaussian underflows to 0; the rule with the widest duty_upper
    # width relative to its distance must take all the weight
    w = firing(np.array([[50.0, 0.3]]), CENTRES, WIDTHS)
    d2 = (((50.0 - CENTRES[:, 0]) / WIDTHS[:, 0]) ** 2
          + ((0.3 - CENTRES[:, 1]) / WIDTHS[:, 1]) ** 2)
    assert np.argmax(w[0]) == np.argmin(d2)
    assert w[0].max() == pytest.approx(1.0)


def test_single_rule_model_is_its_linear_consequent():
    q = np.array([[2.0, -1.0, 0.5, 0.25]])
    m = TakagiSugenoModel("coaxial", ValidityBox((0, 0, 10.0), (1, 1, 20.0)), {},
                          np.array([[0.5, 0.5]]), np.array([[0.2, 0.2]]), 15.0,
                          {"thrust_n": q})
    x = np.array([[0.1, 0.7, 12.0], [3.0, -2.0, 30.0]])
    # 30 V lies beyond the model's 10-20 V: evaluated at 20 V, scaled by (30 / 20)^2
    vc = np.array([12.0, 20.0])
    expect = (2.0 * x[:, 0] - 1.0 * x[:, 1] + 0.5 * (vc - 15.0) + 0.25) * (x[:, 2] / vc) ** 2
    np.testing.assert_allclose(m.evaluate(x), expect, rtol=1e-14)
    assert regressors(x, m.centres, m.widths, 15.0).shape == (2, 4)


def test_fuzzy_c_means_finds_separated_cluster_centres():
    truth = np.array([[0.15, 0.2], [0.8, 0.25], [0.5, 0.85]])
    rng = np.random.default_rng(11)
    z = np.concatenate([c + rng.normal(0, 0.02, (60, 2)) for c in truth])
    centres, u = fuzzy_c_means(z, 3, seed=4)
    assert u.shape == (180, 3)
    np.testing.assert_allclose(u.sum(axis=1), 1.0, atol=1e-12)
    # match found centres to the true ones (order is arbitrary)
    order = [int(np.argmin(np.linalg.norm(centres - c, axis=1))) for c in truth]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(centres[order], truth, atol=0.01)
    # each point belongs mostly to its own cluster
    labels = np.repeat(np.arange(3), 60)
    assert np.all(np.argmax(u[:, order], axis=1) == labels)


def test_fit_to_smooth_function_within_noise():
    x = grid_inputs()
    sigma_t, sigma_q = 0.05, 0.005
    rng = np.random.default_rng(1)
    y = smooth_thrust(x) + rng.normal(0, sigma_t, len(x))
    q = smooth_torque(x) + rng.normal(0, sigma_q, len(x))
    m = TakagiSugenoModel.fit(x, {"thrust_n": y, "torque_nm": q}, ValidityBox.of(x), rules=6)
    assert m.rules == 6 and m.outputs == ("thrust_n", "torque_nm")
    et = m.evaluate(x) - smooth_thrust(x)
    eq = m.evaluate(x, "torque_nm") - smooth_torque(x)
    assert np.sqrt(np.mean(et**2)) <= 1.5 * sigma_t
    assert np.sqrt(np.mean(eq**2)) <= 1.5 * sigma_q
    # also between the grid points, at an untried voltage inside the box
    g = np.linspace(0.03, 0.97, 8)
    du, dl = (a.ravel() for a in np.meshgrid(g, g))
    xm = np.column_stack([du, dl, np.full_like(du, 15.0)])
    assert np.sqrt(np.mean((m.evaluate(xm) - smooth_thrust(xm)) ** 2)) <= 1.5 * sigma_t
    assert np.all(m.widths > 0)


def test_fit_is_deterministic_given_the_seed():
    x = grid_inputs(n=7, volts=(14.0, 16.8))
    y = smooth_thrust(x) + np.random.default_rng(2).normal(0, 0.05, len(x))
    a = TakagiSugenoModel.fit(x, {"thrust_n": y}, ValidityBox.of(x), rules=4, seed=3)
    b = TakagiSugenoModel.fit(x, {"thrust_n": y}, ValidityBox.of(x), rules=4, seed=3)
    np.testing.assert_array_equal(a.centres, b.centres)
    np.testing.assert_array_equal(a.widths, b.widths)
    np.testing.assert_array_equal(a.consequents["thrust_n"], b.consequents["thrust_n"])
    assert a.voltage_ref_v == b.voltage_ref_v == pytest.approx(15.4)
    ca, ua = fuzzy_c_means(x[:, :2], 4, seed=3)
    cb, ub = fuzzy_c_means(x[:, :2], 4, seed=3)
    np.testing.assert_array_equal(ua, ub)


def test_jacobian_gives_the_gradient_of_the_fit_error():
    # reference: scipy's central differences of the variable-projection residual; Kaufman's
    # Jacobian drops a term orthogonal to the residual, so J.T r is the exact gradient
    from scipy.optimize._numdiff import approx_derivative

    from rotortune.propulsion.takagi_sugeno import _jacobian, _solve

    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(0, 1, 80), rng.uniform(0, 1, 80), rng.uniform(20, 25, 80)])
    y = np.column_stack([smooth_thrust(x), smooth_torque(x)])
    scale = y.std(axis=0)
    theta = np.concatenate([CENTRES[:3].ravel(), np.log(WIDTHS[:3]).ravel()])

    def residual(th):
        phi = regressors(x, th[:6].reshape(3, 2), np.exp(th[6:]).reshape(3, 2), 22.0)
        return ((phi @ _solve(phi, y) - y) / scale).ravel()

    r = residual(theta)
    numeric = approx_derivative(residual, theta, method="3-point").T @ r
    jac = _jacobian(x, CENTRES[:3], WIDTHS[:3], 22.0, y, scale, 0.0)[: r.size]
    np.testing.assert_allclose(jac.T @ r, numeric, atol=1e-5 * np.abs(numeric).max())


@pytest.mark.parametrize("name", ["falcon-v5", "kruk"])
def test_predictions_do_not_move_with_rounding(name):
    # another CPU's BLAS rounds differently; one ulp on every measured output stands in for
    # it here. The flat directions of centres and widths once turned such rounding into 23 %
    # of the fit RMSE (Kruk); the pulled, converged fit keeps it at rounding level
    from rotortune.bench.data import load_bench
    from rotortune.pipeline.reference import reference_folder

    data = load_bench(sorted((reference_folder(name) / "bench").glob("coaxial_*.csv")),
                      kind="coaxial")
    x = data.inputs()
    ys = {"thrust_n": data.thrust_n, "current_a": data.current_a}
    box = ValidityBox.of(x)
    a = TakagiSugenoModel.fit(x, ys, box)
    b = TakagiSugenoModel.fit(x, {k: np.nextafter(v, np.inf) for k, v in ys.items()}, box)
    grid = np.random.default_rng(0).uniform(box.lower, box.upper, (4000, 3))
    for k, y in ys.items():
        rmse = np.sqrt(np.mean((a.evaluate(x, k) - y) ** 2))
        assert np.abs(a.evaluate(grid, k) - b.evaluate(grid, k)).max() < 1e-6 * rmse, k


def _coaxial_bench(x, y) -> BenchData:
    n = len(x)
    return BenchData("coaxial", x[:, :2], x[:, 2], y, None, None, np.zeros(n, dtype=int),
                     np.arange(2, n + 2), ("hand-made.csv",), ())


def test_takagi_sugeno_only_for_coaxial_units(single_bench):
    with pytest.raises(InputError, match="coaxial"):
        fit_takagi_sugeno(single_bench.data)
    with pytest.raises(InputError) as exc:
        fit_unit(single_bench.data, family="takagi-sugeno")
    assert exc.value.field == "family"


def test_too_few_points_for_the_rules():
    x = grid_inputs(n=4, volts=(14.0, 16.8))  # 32 points, 6 rules need 48
    with pytest.raises(InputError, match="too few for 6 fuzzy rules"):
        fit_takagi_sugeno(_coaxial_bench(x, smooth_thrust(x)), rules=6)
    m = fit_takagi_sugeno(_coaxial_bench(x, smooth_thrust(x)), rules=3)
    assert m.rules == 3
