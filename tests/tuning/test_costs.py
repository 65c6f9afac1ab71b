"""Costs against hand-computed values on known signals."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.sim import costs

DT = 0.01


def step_and_first_order(tau=0.1, n=300, k0=50):
    t = np.arange(n) * DT
    r = np.where(np.arange(n) >= k0, 1.0, 0.0)
    y = np.where(np.arange(n) >= k0, 1 - np.exp(-(t - k0 * DT) / tau), 0.0)
    return r, y


def test_integral_costs_of_a_first_order_response():
    r, y = step_and_first_order()
    # sum over samples of exp(-2 k dt / tau) dt  (discrete, rectangle rule)
    k = np.arange(250)
    assert costs.ise(r, y, DT)[0] == pytest.approx(np.sum(np.exp(-2 * k * DT / 0.1)) * DT)
    assert costs.iae(r, y, DT)[0] == pytest.approx(np.sum(np.exp(-k * DT / 0.1)) * DT)
    t = (k + 50) * DT
    assert costs.itae(r, y, DT)[0] == pytest.approx(np.sum(t * np.exp(-k * DT / 0.1)) * DT)


def test_step_measures_of_a_first_order_response():
    r, y = step_and_first_order(tau=0.1)
    assert costs.overshoot(r, y, DT)[0] == 0.0
    # 10 % at tau ln(1/0.9), 90 % at tau ln 10 -> first samples past them
    t10 = np.ceil(0.1 * np.log(1 / 0.9) / DT) * DT
    t90 = np.ceil(0.1 * np.log(10) / DT) * DT
    assert costs.rise_time(r, y, DT)[0] == pytest.approx(t90 - t10)
    ts = np.ceil(0.1 * np.log(20) / DT) * DT  # within 5 %
    assert costs.settling_time(r, y, DT)[0] == pytest.approx(ts)


def test_overshoot_of_a_known_peak_and_downward_steps():
    r = np.r_[np.zeros(10), np.full(40, 2.0)]
    y = np.r_[np.zeros(10), np.linspace(0, 2.5, 20), np.full(20, 2.0)]
    assert costs.overshoot(r, y, DT)[0] == pytest.approx(0.25)
    assert costs.overshoot(-r, -y, DT)[0] == pytest.approx(0.25)
    # a doublet: only the first step's window counts
    r2 = np.r_[np.zeros(10), np.ones(20), -np.ones(20)]
    y2 = np.r_[np.zeros(10), np.full(20, 1.1), np.full(20, -2.0)]
    assert costs.overshoot(r2, y2, DT)[0] == pytest.approx(0.1)


def test_diverged_runs_cost_infinity_and_batches_vectorise():
    r, y = step_and_first_order()
    ys = np.vstack([y, 0.5 * y, y])
    steps = np.array([300, 300, 120])
    out = costs.ise(r, ys, DT, steps)
    assert np.isinf(out[2]) and out[1] > out[0]
    j = costs.composite(r, ys, DT, steps=steps, n_motors=4, effort=np.ones(3),
                        command_noise=np.zeros(3), saturated_steps=np.zeros(3))
    assert np.isinf(j[2]) and j[0] < j[1]
    assert j[0] == pytest.approx(costs.ise(r, y, DT)[0] / (np.sum(r ** 2) * DT))
    assert costs.settling_time(r, np.zeros_like(y), DT)[0] == np.inf  # never settles


def test_run_terms_are_counted_once_per_run():
    """Noise, saturation and effort belong to the run: the composite of one axis is its
    tracking terms plus `run_terms`, and the merged stage adds them once, not per axis."""
    r, y = step_and_first_order()
    w = costs.CostWeights(overshoot=0.05, command_noise=50.0, saturation=0.1, effort=0.2)
    kw = {"effort": np.array([3.0]), "command_noise": np.array([0.4]),
          "saturated_steps": np.array([30])}
    n = len(r)
    j = costs.composite(r, y, DT, steps=None, n_motors=4, weights=w, **kw)[0]
    tracking = costs.ise(r, y, DT)[0] / (np.sum(r ** 2) * DT) + 0.05 * costs.overshoot(r, y, DT)[0]
    run = costs.run_terms(n, 4, weights=w, **kw)[0]
    assert run == pytest.approx(50 * 0.4 / (4 * n) + 0.1 * 30 / n + 0.2 * 3.0 / (4 * n))
    assert j == pytest.approx(tracking + run)
