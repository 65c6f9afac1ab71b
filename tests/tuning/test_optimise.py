"""The global search reaches the optimum a brute-force grid finds, reproducibly."""
from __future__ import annotations

import numpy as np
import pytest

from cases import quad_x_doc, square_law_single, write_vehicle
from rotortune.airframe.vehicle import load_vehicle
from rotortune.control.layout import G_D, G_P
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.costs import CostWeights
from rotortune.tuning.optimise import search
from rotortune.tuning.procedure import Stage, StageEvaluator, _scenario, _set, starting_gains
from rotortune.tuning.robust import robust_set


@pytest.fixture(scope="module")
def linear_axis(tmp_path_factory):
    """A linear single axis: square-law units (exact inverse), no noise, no lag."""
    folder = tmp_path_factory.mktemp("linear")
    v = load_vehicle(write_vehicle(folder, quad_x_doc(), {"single": square_law_single(40.0, 0.8)}))
    g = starting_gains(v)
    inertia = v.inertia[0, 0]
    stage = Stage("roll.rate", "roll", "roll",
                  _scenario("rate doublet", 1.5, {"roll": {"type": "doublet", "t0_s": 0.2,
                                                           "width_s": 0.4, "amplitude_deg": 30}},
                            axis="roll"),
                  True, ("roll",), ("p", "d"), ((2 * inertia, 40 * inertia), (0.0, 0.5 * inertia)),
                  _set((G_P, G_D)), g[[G_P, G_D]])
    # the ISE alone (normalised by the reference's energy): the ISE-optimal gains
    ev = StageEvaluator(v, stage, g, robust_set("nominal"), margins=False,
                        weights=CostWeights(overshoot=0.0, command_noise=0.0, saturation=0.0),
                        options=SimOptions(noise=False, motor_lag=False))
    return ev, stage


def test_search_reaches_the_grid_optimum(linear_axis):
    ev, stage = linear_axis
    (p0, p1), (d0, d1) = stage.bounds
    p, d = np.meshgrid(np.linspace(p0, p1, 41), np.linspace(d0, d1, 41))
    grid = np.column_stack([p.ravel(), d.ravel()])
    costs = ev(grid)
    best_grid = float(np.min(costs))
    res = search(ev, stage.bounds, seed=1, maxiter=25, popsize=8)
    assert res.cost <= best_grid * 1.03  # within a few percent of the grid's optimum
    assert np.isfinite(res.cost) and len(res.history) >= 2
    assert all(b <= a + 1e-12 for a, b in zip(res.history, res.history[1:]))  # never worse
    again = search(ev, stage.bounds, seed=1, maxiter=25, popsize=8)
    np.testing.assert_array_equal(res.x, again.x)  # seeded: reproducible


def test_population_evaluation_is_a_pure_function_of_arrays(linear_axis):
    ev, stage = linear_axis
    x = np.array([[0.5, 0.01], [0.8, 0.0], [0.3, 0.02]])
    a, b = ev(x), ev(x[::-1])
    np.testing.assert_array_equal(a, b[::-1])
    np.testing.assert_array_equal(ev(x[1:2]), a[1:2])  # alone or in a batch: the same


def test_robust_aggregation_worst_case_or_quantile():
    from types import SimpleNamespace

    m = np.array([[1.0, 2.0, 3.0, 10.0], [2.0, 2.0, 2.0, 2.0], [1.0, np.inf, 1.0, 1.0]])
    worst = StageEvaluator.aggregate(SimpleNamespace(quantile=1.0), m)
    np.testing.assert_array_equal(worst, [10.0, 2.0, np.inf])  # unstable anywhere: inf
    q = StageEvaluator.aggregate(SimpleNamespace(quantile=0.5), m)
    np.testing.assert_array_equal(q, [2.5, 2.0, np.inf])  # a quantile never hides instability


def test_tracking_constraint_ranks_worse_tracking_below_the_start(linear_axis):
    """A candidate that tracks worse than the start on the nominal run costs more than any
    that does not; the start itself and better-tracking candidates are not penalised."""
    from rotortune.tuning.procedure import TRACKING_PENALTY

    ev, stage = linear_axis
    start = np.array([[8 * ev.vehicle.inertia[0, 0], 0.0]])
    free = ev(start)[0]
    ev.ise_limit = {"roll": ev.score(stage.to_gains(start, ev.base))[0]["ise"]["roll"]}
    try:
        assert ev(start)[0] == free  # the start keeps within its own limit
        slow, fast = np.array([[3 * ev.vehicle.inertia[0, 0], 0.0]]), 2 * start
        assert ev(slow)[0] >= TRACKING_PENALTY > ev(fast)[0]
        slower = np.array([[2 * ev.vehicle.inertia[0, 0], 0.0]])
        assert ev(slower)[0] > ev(slow)[0]  # the further beyond, the costlier
    finally:
        ev.ise_limit = {}


def test_a_start_on_a_bound_is_accepted():
    """differential_evolution rescales the start to [0, 1]; one exactly on a bound (the
    tuner widens bounds to hold the starting gains) must not be refused for rounding."""
    from rotortune.tuning.optimise import search

    bounds = [(0.18, 2.5), (0.01, 1.0)]
    res = search(lambda x: np.sum((np.atleast_2d(x) - 0.5) ** 2, axis=1), bounds, seed=0,
                 maxiter=2, x0=np.array([0.18, 0.018]))
    assert (np.all(res.x >= [0.18, 0.01])
            and res.cost < np.sum((np.array([0.18, 0.018]) - 0.5) ** 2))
