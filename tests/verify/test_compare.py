"""Comparison metrics against hand-computed cases."""
import math

import numpy as np
import pytest

from rotortune.verify.compare import compare, correlation, estimate_delay, overshoot, rmse


def test_rmse_of_known_arrays():
    assert rmse([0, 0, 0, 0], [1, -1, 1, -1]) == pytest.approx(1.0)
    assert rmse([1, 2, 3], [1, 2, 6]) == pytest.approx(math.sqrt(3.0))


def test_correlation_and_constant():
    x = np.arange(10.0)
    assert correlation(x, 2 * x + 1) == pytest.approx(1.0)
    assert correlation(x, -x) == pytest.approx(-1.0)
    assert math.isnan(correlation(x, np.ones(10)))


@pytest.mark.parametrize("shift", [0, 10, -7, 23])
def test_known_delay_is_recovered(shift):
    dt = 1 / 400
    t = np.arange(1600) * dt
    s = np.sin(2 * np.pi * 0.7 * t) * np.exp(-t) + (t > 0.5)
    real = np.interp(t - shift * dt, t, s)  # real lags simulated by `shift` samples
    assert estimate_delay(real, s, dt) == pytest.approx(shift * dt, abs=0.5 * dt)
    noisy = real + 0.02 * np.random.default_rng(0).standard_normal(len(t))
    assert estimate_delay(noisy, s, dt) == pytest.approx(shift * dt, abs=1.0 * dt)


def test_overshoot_by_hand():
    sp = np.full(6, 1.0)
    y = np.array([0, 0, 0, 0, 0, 0.5, 1.2, 1.1, 1.0, 1.0])
    assert overshoot(np.full(10, 1.0), y) == pytest.approx(0.2)
    assert overshoot(sp, np.array([0, 0.5, 0.9, 1.0, 1.0, 1.0])) == 0.0
    assert math.isnan(overshoot(np.zeros(5), np.zeros(5)))  # no step


def test_comparison_of_an_unstable_run_is_numbers_not_nan(tmp_path):
    import json

    t = np.arange(100) * 0.01
    c = compare(t, {"pitch": np.ones(100)}, {"pitch": np.ones(100)},
                {"pitch": np.ones(40)}, stable=False)
    d = c.to_dict()
    assert d["stable"] is False and d["steps"] == 40
    json.dumps(d, allow_nan=False)
    assert np.isnan(c.squared_error("pitch")[50])
    c.to_csv(tmp_path / "c.csv")
    c.plot(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000
