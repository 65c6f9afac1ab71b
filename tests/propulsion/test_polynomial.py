"""Tests of rotortune.propulsion.polynomial and the polynomial fit in propulsion.fit.

References: design-matrix rows computed by hand, and noise-free data generated from known
polynomials (written out term by term here, not through `design_matrix`).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.bench.data import BenchData
from rotortune.core.errors import InputError
from rotortune.propulsion.fit import fit_polynomial, fit_unit
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.polynomial import PolynomialModel, design_matrix, exponents

VOLTS = (14.0, 15.4, 16.8)


def bench(duty, voltage_v, thrust_n, torque_nm=None, current_a=None) -> BenchData:
    duty = np.asarray(duty, dtype=float)
    duty = duty.reshape(len(duty), -1)
    n = len(duty)
    return BenchData(kind="single" if duty.shape[1] == 1 else "coaxial", duty=duty,
                     voltage_v=np.asarray(voltage_v, dtype=float),
                     thrust_n=np.asarray(thrust_n, dtype=float), torque_nm=torque_nm,
                     current_a=current_a, run=np.zeros(n, dtype=int),
                     lines=np.arange(2, n + 2), sources=("hand-made.csv",), assumptions=())


def single_grid(n_duty=11, volts=VOLTS):
    d = np.tile(np.linspace(0.0, 1.0, n_duty), len(volts))
    v = np.repeat(volts, n_duty)
    return d, v


def coaxial_grid(n_duty=6, volts=VOLTS):
    g = np.linspace(0.0, 1.0, n_duty)
    du, dl, v = (a.ravel() for a in np.meshgrid(g, g, volts, indexing="ij"))
    return du, dl, v


# known polynomials, coefficient [i, j(, k)] of duty^i (duty_lower^j) voltage^k
SINGLE_COEF = np.array([[0.3, -0.02], [1.5, 0.4], [-2.0, 0.25], [0.7, 0.05]])


def single_truth(d, v):
    c = SINGLE_COEF
    return (c[0, 0] + c[0, 1] * v + c[1, 0] * d + c[1, 1] * d * v + c[2, 0] * d**2
            + c[2, 1] * d**2 * v + c[3, 0] * d**3 + c[3, 1] * d**3 * v)


def coaxial_coef() -> np.ndarray:
    return np.random.default_rng(7).uniform(-1.0, 1.0, (4, 4, 2))


def coaxial_truth(du, dl, v, c):
    y = np.zeros_like(du)
    for i in range(4):
        for j in range(4):
            for k in range(2):
                y += c[i, j, k] * du**i * dl**j * v**k
    return y


# --- design matrix ------------------------------------------------------------------------

def test_exponents_are_the_tensor_product_in_c_order():
    np.testing.assert_array_equal(exponents((2, 1)),
                                  [[0, 0], [0, 1], [1, 0], [1, 1], [2, 0], [2, 1]])
    assert exponents((3, 3, 1)).shape == (32, 3)


def test_design_matrix_single_hand_computed():
    a = design_matrix(np.array([[2.0, 3.0], [0.5, 10.0]]), (2, 1))
    # columns 1, v, d, d v, d², d² v
    np.testing.assert_array_equal(a, [[1, 3, 2, 6, 4, 12], [1, 10, 0.5, 5, 0.25, 2.5]])


def test_design_matrix_coaxial_hand_computed():
    a = design_matrix(np.array([[2.0, 3.0, 5.0]]), (1, 1, 1))
    # 1, v, dl, dl v, du, du v, du dl, du dl v
    np.testing.assert_array_equal(a, [[1, 5, 3, 15, 2, 10, 6, 30]])


def test_evaluate_hand_made_model():
    coef = np.zeros((4, 2))
    coef[1, 1] = 0.1  # thrust = 0.1 duty V
    coef[2, 0] = 2.0  # + 2 duty²
    m = PolynomialModel("single", ValidityBox((0.0, 10.0), (1.0, 20.0)), {}, (3, 1),
                        {"thrust_n": coef})
    np.testing.assert_allclose(m.thrust([0.5, 1.0], 10.0), [0.5 + 0.5, 1.0 + 2.0], rtol=1e-15)
    with pytest.raises(KeyError, match="torque_nm"):
        m.torque([0.5], 10.0)


# --- fitting noise-free data --------------------------------------------------------------

def test_single_fit_recovers_known_coefficients():
    d, v = single_grid()
    y = single_truth(d, v)
    m = fit_polynomial(bench(d, v, y, torque_nm=2 * y, current_a=-y))
    assert m.orders == (3, 1)
    tol = 1e-9 * np.abs(SINGLE_COEF).max()
    np.testing.assert_allclose(m.coefficients["thrust_n"], SINGLE_COEF, rtol=0, atol=tol)
    np.testing.assert_allclose(m.coefficients["torque_nm"], 2 * SINGLE_COEF, rtol=0, atol=2 * tol)
    np.testing.assert_allclose(m.coefficients["current_a"], -SINGLE_COEF, rtol=0, atol=tol)
    # and between the bench points
    dd, vv = np.array([0.13, 0.57, 0.91]), np.array([14.3, 15.0, 16.5])
    np.testing.assert_allclose(m.thrust(dd, vv), single_truth(dd, vv), rtol=1e-10)


def test_coaxial_fit_recovers_known_coefficients():
    c = coaxial_coef()
    du, dl, v = coaxial_grid()
    m = fit_polynomial(bench(np.column_stack([du, dl]), v, coaxial_truth(du, dl, v, c)))
    assert m.kind == "coaxial" and m.orders == (3, 3, 1)
    np.testing.assert_allclose(m.coefficients["thrust_n"], c, rtol=0, atol=1e-9)
    x = np.array([[0.21, 0.77, 14.9], [0.95, 0.05, 16.1]])
    np.testing.assert_allclose(m.evaluate(x), coaxial_truth(*x.T, c), rtol=1e-10)


def test_default_orders_through_fit_unit():
    d, v = single_grid()
    assert fit_unit(bench(d, v, single_truth(d, v))).orders == (3, 1)
    c = coaxial_coef()
    du, dl, vc = coaxial_grid()
    m = fit_unit(bench(np.column_stack([du, dl]), vc, coaxial_truth(du, dl, vc, c)),
                 family="polynomial")
    assert m.orders == (3, 3, 1)
    assert m.report["orders"] == [3, 3, 1]


def test_orders_are_configurable():
    d, v = single_grid()
    y = 0.5 + 2.0 * d * v - 0.3 * d**2  # exactly of orders (2, 1)
    m = fit_unit(bench(d, v, y), orders=(2, 1))
    assert m.orders == (2, 1)
    assert m.coefficients["thrust_n"].shape == (3, 2)
    np.testing.assert_allclose(m.coefficients["thrust_n"], [[0.5, 0], [0, 2.0], [-0.3, 0]],
                               rtol=0, atol=1e-10)
    m5 = fit_polynomial(bench(d, v, y), orders=(5, 1))
    assert m5.orders == (5, 1)
    du, dl, vc = coaxial_grid()
    mc = fit_polynomial(bench(np.column_stack([du, dl]), vc, du + dl * vc), orders=(2, 1, 1))
    assert mc.orders == (2, 1, 1)
    assert mc.coefficients["thrust_n"].shape == (3, 2, 2)


@pytest.mark.parametrize("orders, field", [((3,), "orders"), ((3, 1, 1), "orders"),
                                           ((-1, 1), "orders")])
def test_bad_orders_are_input_errors(orders, field):
    d, v = single_grid()
    with pytest.raises(InputError) as exc:
        fit_polynomial(bench(d, v, d), orders=orders)
    assert exc.value.field == field


def test_one_battery_voltage_lowers_voltage_order_and_says_so():
    d, v = single_grid(volts=(16.0,))
    v = v + np.linspace(-0.4, 0.0, len(v))  # sag within the run: still one level
    poly = lambda d: 0.2 + 3.0 * d + 1.5 * d**2 - 0.8 * d**3  # noqa: E731
    y = poly(d) * (v / 16.0) ** 2  # a unit that follows the voltage rule
    m = fit_unit(bench(d, v, y))
    assert m.orders == (3, 0)
    notes = m.report["assumptions"]
    assert any("voltage order 1 cannot be identified, fitted order 0" in a for a in notes)
    assert any("normalised to" in a and "by the voltage rule" in a for a in notes)
    assert not any("ill-conditioned" in a or "condition" in a for a in notes)
    # the sag is taken out by the rule (the data normalised to their median voltage) ...
    v_ref = float(np.median(v))
    assert m.validity.fitted_v == (v_ref, v_ref)
    np.testing.assert_allclose(m.coefficients["thrust_n"].ravel(),
                               np.array([0.2, 3.0, 1.5, -0.8]) * (v_ref / 16.0) ** 2,
                               rtol=0, atol=1e-9)
    # ... and gives every other voltage: inside the run's sag, and beyond it
    for volts in (v, np.full(len(d), 12.0), np.full(len(d), 18.0)):
        np.testing.assert_allclose(m.thrust(d, volts), poly(d) * (volts / 16.0) ** 2,
                                   rtol=0, atol=1e-9)
    assert m.report["validation"] == "5-fold cross-validation"
    assert m.report["thrust"]["lovo_rmse_n"] is None


def test_two_levels_cap_a_higher_voltage_order():
    d, v = single_grid(volts=(14.0, 16.8))
    notes: list[str] = []
    m = fit_polynomial(bench(d, v, d * v), orders=(3, 2), notes=notes)
    assert m.orders == (3, 1)
    assert any("2 voltage level(s)" in n and "fitted order 1" in n for n in notes)


def test_few_distinct_duties_lower_the_duty_order():
    d, v = single_grid(n_duty=3)  # 0, 0.5, 1: at most a quadratic
    notes: list[str] = []
    m = fit_polynomial(bench(d, v, d * v + d**2), notes=notes)
    assert m.orders == (2, 1)
    assert any("only 3 distinct duty values" in n for n in notes)


def test_too_few_points_for_the_coefficients():
    d = np.array([0.2, 0.4, 0.6, 0.8, 0.2, 0.4, 0.6])  # 7 points, (3, 1) has 8 coefficients
    v = np.array([14.0] * 4 + [16.8] * 3)
    with pytest.raises(InputError, match="7 bench points cannot fit 8") as exc:
        fit_polynomial(bench(d, v, d * v))
    assert exc.value.file == "hand-made.csv"
    with pytest.raises(InputError):
        fit_unit(bench(d, v, d * v))


def test_fit_of_a_dipping_thrust_is_flagged_not_monotone():
    d, v = single_grid()
    y = (4.0 * d - 9.0 * d**2 + 6.0 * d**3) * v / 15  # dips between d = 1/3 and d = 2/3
    m = fit_unit(bench(d, v, y))
    assert m.report["monotone"] is False
    assert any("not increasing with duty" in a for a in m.report["assumptions"])
    rising = fit_unit(bench(d, v, (d + d**3) * v / 15))
    assert rising.report["monotone"] is True
