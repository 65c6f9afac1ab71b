"""Tests of rotortune.propulsion.compiled: packed models and the inverse thrust model.

The numpy ``evaluate`` of each family is the reference of the compiled evaluation (it is the
oracle the module names); hand-made models with known closed forms check both, and the inverse
is checked by putting its duty back through the thrust and against the closed-form inverse of a
linear model. No timing assertions here: the per-evaluation cost is measured in benchmarks/.
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.propulsion.compiled import (
    HEADER,
    duty_for_thrust_many,
    evaluate_many,
    pack,
    unit_output,
)
from rotortune.propulsion.inverse import duty_for_thrust
from rotortune.propulsion.model import OUTPUTS, UnitModel, ValidityBox
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

SINGLE_BOX = ValidityBox((0.0, 10.0), (1.0, 14.0))
COAXIAL_BOX = ValidityBox((0.0, 0.0, 10.0), (1.0, 1.0, 14.0))


def random_polynomial(kind, orders, seed=0) -> PolynomialModel:
    rng = np.random.default_rng(seed)
    shape = tuple(o + 1 for o in orders)
    coef = {k: rng.uniform(-1, 1, shape) for k in OUTPUTS}
    return PolynomialModel(kind, SINGLE_BOX if kind == "single" else COAXIAL_BOX, {}, orders,
                           coef)


def random_takagi_sugeno(rules=5, seed=0) -> TakagiSugenoModel:
    rng = np.random.default_rng(seed)
    return TakagiSugenoModel("coaxial", COAXIAL_BOX, {}, rng.uniform(0, 1, (rules, 2)),
                             rng.uniform(0.1, 0.5, (rules, 2)), 12.0,
                             {k: rng.uniform(-2, 2, (rules, 4)) for k in OUTPUTS})


def inputs(kind, n=400, seed=1):
    """Points inside the box and well outside it (extrapolation must agree too)."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(-0.5, 1.5, (n, 1 if kind == "single" else 2))
    v = rng.uniform(8.0, 16.0, n)
    return np.column_stack([d, v])


def monotone_single() -> PolynomialModel:
    coef = np.zeros((4, 2))
    coef[1, 1], coef[2, 1], coef[3, 1] = 0.02, 0.05, 0.03  # V (0.02 d + 0.05 d² + 0.03 d³)
    coef[0, 0] = 0.1  # idle thrust 0.1 N at duty 0
    return PolynomialModel("single", SINGLE_BOX, {}, (3, 1), {"thrust_n": coef})


def monotone_coaxial() -> PolynomialModel:
    coef = np.zeros((3, 3, 2))
    # V (0.03 du + 0.02 dl + 0.01 du² + 0.02 dl² + 0.005 du dl)
    coef[1, 0, 1], coef[0, 1, 1], coef[2, 0, 1], coef[0, 2, 1], coef[1, 1, 1] = (
        0.03, 0.02, 0.01, 0.02, 0.005)
    return PolynomialModel("coaxial", COAXIAL_BOX, {}, (2, 2, 1), {"thrust_n": coef})


def close(got, ref, rel=1e-12):
    scale = max(1.0, float(np.max(np.abs(ref))))
    np.testing.assert_allclose(got, ref, rtol=0, atol=rel * scale)


# --- packing and evaluation -----------------------------------------------------------------

def models():
    return {
        "polynomial single (3, 1)": random_polynomial("single", (3, 1)),
        "polynomial single (2, 0)": random_polynomial("single", (2, 0), seed=4),
        "polynomial coaxial (3, 3, 1)": random_polynomial("coaxial", (3, 3, 1), seed=2),
        "polynomial coaxial (1, 2, 2)": random_polynomial("coaxial", (1, 2, 2), seed=5),
        "takagi-sugeno 5 rules": random_takagi_sugeno(),
        "takagi-sugeno 1 rule": random_takagi_sugeno(rules=1, seed=6),
    }


@pytest.mark.parametrize("name", list(models()))
@pytest.mark.parametrize("output", OUTPUTS)
def test_compiled_agrees_with_numpy_evaluate(name, output):
    m = models()[name]
    p = pack(m)
    x = inputs(m.kind)
    ref = m.evaluate(x, output)
    out = OUTPUTS.index(output)
    close(evaluate_many(p, x, out), ref)
    for row, r in zip(x[:20], ref[:20]):
        du, dl, v = (row[0], 0.0, row[1]) if m.kind == "single" else row
        close(unit_output(p, du, dl, v, out), r)


def test_compiled_fitted_models_agree(single_fit, coaxial_ts_fit, coaxial_poly_fit):
    for m in (single_fit, coaxial_ts_fit, coaxial_poly_fit):
        p = pack(m)
        x = inputs(m.kind, seed=8)
        for k in m.outputs:
            close(evaluate_many(p, x, OUTPUTS.index(k)), m.evaluate(x, k))


def test_compiled_hand_made_values():
    coef = np.zeros((2, 2))
    coef[1, 1] = 0.1  # thrust = 0.1 duty V
    p = pack(PolynomialModel("single", SINGLE_BOX, {}, (1, 1), {"thrust_n": coef}))
    assert unit_output(p, 0.5, 0.9, 12.0, 0) == pytest.approx(0.6, rel=1e-15)  # dl ignored
    ts = TakagiSugenoModel("coaxial", COAXIAL_BOX, {}, np.array([[0.0, 0.0], [1.0, 1.0]]),
                           np.full((2, 2), 0.3), 12.0,
                           {"thrust_n": np.array([[0, 0, 0, 1.0], [0, 0, 0, 3.0]])})
    # equidistant from both rules: the mean of the two constant consequents
    assert unit_output(pack(ts), 0.5, 0.5, 12.0, 0) == pytest.approx(2.0, rel=1e-14)
    # far outside: all weight on the nearer rule, no NaN from underflow
    assert unit_output(pack(ts), 40.0, 40.0, 12.0, 0) == pytest.approx(3.0, rel=1e-14)
    assert unit_output(pack(ts), -40.0, -40.0, 12.0, 0) == pytest.approx(1.0, rel=1e-14)


def test_packed_layout():
    m = random_polynomial("single", (3, 1))
    p = pack(m)
    assert p.dtype == np.float64 and p.ndim == 1
    assert len(p) == HEADER + 3 + 3 * 8
    np.testing.assert_array_equal(p[:HEADER], [0, 1, 1, 1, 1, 0, 0, 10, 1, 0, 14])
    np.testing.assert_array_equal(p[HEADER:HEADER + 3], [3, 0, 1])
    np.testing.assert_array_equal(p[HEADER + 3 + 8:HEADER + 3 + 16],
                                  m.coefficients["torque_nm"].ravel())
    ts = random_takagi_sugeno(rules=5)
    q = pack(ts)
    assert len(q) == HEADER + 2 + 10 + 10 + 3 * 20
    np.testing.assert_array_equal(q[:2], [1, 2])
    np.testing.assert_array_equal(q[HEADER:HEADER + 2], [5, 12.0])
    np.testing.assert_array_equal(q[HEADER + 2:HEADER + 12], ts.centres.ravel())

    class Other(UnitModel):  # a unit model of no packable family
        family = "other"
        outputs = ("thrust_n",)

        def _evaluate(self, x, output):
            return np.zeros(len(x))

        def to_dict(self):
            return {}

    with pytest.raises(TypeError, match="cannot pack a Other"):
        pack(Other("single", SINGLE_BOX))


def test_missing_outputs_are_flagged_in_the_packed_model():
    m = monotone_single()  # thrust only
    p = pack(m)
    np.testing.assert_array_equal(p[2:5], [1, 0, 0])
    x = inputs("single")
    close(evaluate_many(p, x, 0), m.evaluate(x))
    np.testing.assert_array_equal(evaluate_many(p, x, 1), 0.0)
    np.testing.assert_array_equal(evaluate_many(p, x, 2), 0.0)
    ts = random_takagi_sugeno()
    ts = TakagiSugenoModel("coaxial", COAXIAL_BOX, {}, ts.centres, ts.widths, 12.0,
                           {"thrust_n": ts.consequents["thrust_n"],
                            "current_a": ts.consequents["current_a"]})
    q = pack(ts)
    np.testing.assert_array_equal(q[2:5], [1, 0, 1])
    xc = inputs("coaxial")
    close(evaluate_many(q, xc, 2), ts.evaluate(xc, "current_a"))
    np.testing.assert_array_equal(evaluate_many(q, xc, 1), 0.0)


# --- inverse -------------------------------------------------------------------------------

def test_inverse_of_linear_model_is_closed_form():
    coef = np.zeros((2, 2))
    coef[1, 1] = 0.1  # thrust = 0.1 duty V  =>  duty = thrust / (0.1 V)
    m = PolynomialModel("single", SINGLE_BOX, {}, (1, 1), {"thrust_n": coef})
    for v in (10.0, 12.0, 14.0):
        t = np.linspace(0.001, 0.999, 25) * 0.1 * v
        np.testing.assert_allclose(duty_for_thrust(m, t, v), t / (0.1 * v), rtol=1e-9)


@pytest.mark.parametrize("volts", [10.0, 12.0, 14.0])
def test_single_inverse_puts_thrust_back(volts):
    m = monotone_single()
    t_min, t_max = m.thrust([0.0, 1.0], volts)
    t = np.linspace(t_min, t_max, 203)[1:-1]
    d = duty_for_thrust(m, t, volts)
    assert d.shape == t.shape
    assert np.all((d > 0) & (d < 1))
    np.testing.assert_allclose(m.thrust(d, volts), t, rtol=1e-8, atol=0)
    assert np.all(np.diff(d) >= 0)  # monotone model: duty does not fall as thrust rises


def test_inverse_with_a_voltage_per_point():
    m = monotone_single()
    rng = np.random.default_rng(5)
    v = rng.uniform(10.0, 14.0, 300)
    t = rng.uniform(0.12, 0.99, 300) * m.thrust([1.0], 10.0)
    d = duty_for_thrust(m, t, v)
    np.testing.assert_allclose(m.thrust(d, v), t, rtol=1e-8, atol=0)
    p = pack(m)
    np.testing.assert_array_equal(duty_for_thrust_many(p, t, v), d)


def test_inverse_saturates_at_the_path_ends():
    m = monotone_single()  # 0.1 N at duty 0, 0.1 + 0.1 V at full
    d = duty_for_thrust(m, [0.0, 0.05, 0.1, 1.3, 2.0, 50.0], 12.0)
    np.testing.assert_array_equal(d, [0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    c = monotone_coaxial()
    for ratio, full in ((1.0, [1.0, 1.0]), (0.5, [1.0, 0.5]), (2.0, [0.5, 1.0]),
                        (0.0, [1.0, 0.0])):
        got = duty_for_thrust(c, [-1.0, 0.0, 1e3], 12.0, lower_ratio=ratio)
        assert got.shape == (3, 2)
        np.testing.assert_array_equal(got, [[0.0, 0.0], [0.0, 0.0], full])


@pytest.mark.parametrize("ratio", [1.0, 0.5, 2.0, 0.0, 0.8])
def test_coaxial_inverse_follows_the_lower_ratio(ratio):
    m = monotone_coaxial()
    for v in (10.0, 12.0, 14.0):
        au, al = (1.0, ratio) if ratio <= 1 else (1 / ratio, 1.0)
        t_max = float(m.thrust(np.array([[au, al]]), v)[0])
        t = np.linspace(0.0, t_max, 102)[1:-1]
        d = duty_for_thrust(m, t, v, lower_ratio=ratio)
        assert d.shape == (100, 2)
        assert np.all(d >= 0) and np.all(d <= 1)
        if ratio <= 1:
            np.testing.assert_allclose(d[:, 1], ratio * d[:, 0], rtol=1e-14, atol=0)
        else:
            np.testing.assert_allclose(d[:, 0], d[:, 1] / ratio, rtol=1e-14, atol=0)
        np.testing.assert_allclose(m.thrust(d, v), t, rtol=1e-8, atol=0)
        assert np.all(np.diff(d, axis=0) >= 0)


def test_negative_lower_ratio_is_rejected():
    with pytest.raises(ValueError, match="lower_ratio"):
        duty_for_thrust(monotone_coaxial(), [1.0], 12.0, lower_ratio=-0.5)


def test_inverse_of_fitted_models(single_fit, coaxial_ts_fit):
    for m in (single_fit, coaxial_ts_fit):
        lo, hi = m.validity.lower[-1], m.validity.upper[-1]
        for v in (lo, 0.5 * (lo + hi), hi):
            ends = np.array([[0.0], [1.0]]) if m.kind == "single" else np.array(
                [[0.0, 0.0], [1.0, 1.0]])
            t0, t1 = m.thrust(ends, v)
            t = np.linspace(max(t0, 0.0), t1, 60)[1:-1]
            d = duty_for_thrust(m, t, v)
            np.testing.assert_allclose(m.thrust(d, v), t, rtol=1e-8, atol=0)
