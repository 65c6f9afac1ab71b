"""Bounded global search over gains, a whole population per kernel call, then a polish.

`search` runs scipy's differential evolution with ``vectorized=True`` (each generation is one
call of the population evaluator, a pure function of arrays: (candidates, parameters) ->
costs), stops early when the population has converged, and polishes the best point with
Powell's bounded local search. Seeded, so reproducible.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, minimize

Evaluator = Callable[[np.ndarray], np.ndarray]
_BIG = 1e6  # stands for an unstable candidate inside the optimisers (they need finite costs)


@dataclass
class SearchResult:
    """Best parameters, their cost, and the cost history per generation."""

    x: np.ndarray
    cost: float
    history: list = field(default_factory=list)
    evaluations: int = 0
    converged: bool = False
    message: str = ""


def search(evaluate: Evaluator, bounds, *, seed: int = 0, popsize: int = 6,
           maxiter: int = 20, tol: float = 0.01, polish: bool = True,
           polish_evaluations: int = 40, x0=None,
           progress: Callable[[int, float], None] | None = None) -> SearchResult:
    """Minimise `evaluate` over the box `bounds` [(lo, hi), ...].

    Parameters
    ----------
    evaluate : (candidates, parameters) -> (candidates,) costs, infinity for unstable
    popsize : population per parameter (scipy's multiplier)
    maxiter : generations at most (the budget); early stop at relative spread `tol`
    x0 : a starting point put in the initial population (e.g. the current gains)
    progress : called with (generation, best cost) after every generation

    Examples
    --------
    >>> def bowl(x):  # one call scores the whole population, shape (candidates, 2)
    ...     return np.sum((x - [0.3, -1.2]) ** 2, axis=1)
    >>> res = search(bowl, [(-2, 2), (-2, 2)], seed=1)
    >>> res.x.round(3), round(res.cost, 8), res.evaluations, len(res.history)
    (array([ 0.3, -1.2]), 0.0, 362, 21)
    """
    history: list[float] = []
    count = [0]

    def batch(x_t: np.ndarray) -> np.ndarray:
        x = np.atleast_2d(x_t.T)
        count[0] += len(x)
        c = np.asarray(evaluate(x), dtype=float)
        return np.where(np.isfinite(c), c, _BIG)

    def callback(intermediate_result):
        history.append(float(intermediate_result.fun))
        if progress is not None:
            progress(len(history), history[-1])

    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    if x0 is not None:  # inside by a hair: differential_evolution rescales to [0, 1] and
        # refuses a start on a bound that the rounding puts a few ulp outside
        pad = 1e-9 * (hi - lo)
        x0 = np.clip(np.asarray(x0, dtype=float), lo + pad, hi - pad)
    res = differential_evolution(batch, bounds, vectorized=True, updating="deferred",
                                 seed=seed, popsize=popsize, maxiter=maxiter, tol=tol,
                                 polish=False, init="sobol", x0=x0, callback=callback)
    x, cost = res.x, float(res.fun)
    if polish:
        loc = minimize(lambda v: batch(v[:, None])[0], x, method="Powell",
                       bounds=list(zip(lo, hi)),
                       options={"maxfev": polish_evaluations, "xtol": 1e-3, "ftol": 1e-4})
        if loc.fun < cost:
            x, cost = np.clip(loc.x, lo, hi), float(loc.fun)
        history.append(cost)
    return SearchResult(x=np.asarray(x), cost=cost if cost < _BIG else np.inf, history=history,
                        evaluations=count[0], converged=bool(res.success), message=res.message)
