"""Speed benchmarks of rotortune, each against a reference measured in the same run.

    python benchmarks/run.py [--json]

Unit-model evaluation inside a compiled loop (the form the simulation kernels use) for the
bundled Kruk models, against the same models evaluated from Python one point at a time and
vectorised over a batch with numpy. Target: well under a microsecond per compiled
evaluation.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
from numba import njit

from rotortune.propulsion.compiled import duty_for_thrust_path, pack, unit_output
from rotortune.vehicle import load_vehicle


@njit(cache=True)
def _sweep(p, n, coaxial):
    """n evaluations over a duty/voltage sweep; the sum defeats dead-code elimination."""
    acc = 0.0
    for k in range(n):
        d = (k % 1000) * 0.001
        v = 21.0 + (k % 7) * 0.6
        acc += unit_output(p, d, d if coaxial else 0.0, v, 0)
    return acc


@njit(cache=True)
def _invert(p, n, coaxial):
    acc = 0.0
    for k in range(n):
        t = 1.0 + (k % 1000) * 0.015
        acc += duty_for_thrust_path(p, t, 23.0, 1.0, 1.0 if coaxial else 0.0)
    return acc


def _best(fn, repeats=5) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def run() -> dict:
    kruk = load_vehicle("kruk")
    single = next(u.model for u in kruk.units if u.kind == "single")
    coax = next(u.model for u in kruk.units if u.kind == "coaxial")
    out = {}
    n = 2_000_000
    for name, model in (("polynomial", single), ("takagi_sugeno", coax)):
        p = pack(model)
        coaxial = model.kind == "coaxial"
        _sweep(p, 10, coaxial), _invert(p, 10, coaxial)  # compile
        out[f"{name}_eval_ns"] = _best(lambda: _sweep(p, n, coaxial)) / n * 1e9
        out[f"{name}_inverse_ns"] = _best(lambda: _invert(p, n // 10, coaxial)) / (n // 10) * 1e9
        x = np.column_stack([np.full(1, 0.5)] * model.n_motors + [np.full(1, 23.0)])
        m = 2000
        out[f"{name}_python_call_ns"] = _best(lambda: [model.evaluate(x) for _ in range(m)]) / m * 1e9
        xb = np.column_stack([np.linspace(0, 1, 100_000)] * model.n_motors
                             + [np.full(100_000, 23.0)])
        out[f"{name}_numpy_batch_ns"] = _best(lambda: model.evaluate(xb)) / len(xb) * 1e9
        out[f"{name}_ratio_vs_python_call"] = out[f"{name}_python_call_ns"] / out[f"{name}_eval_ns"]
        out[f"{name}_ratio_vs_numpy_batch"] = out[f"{name}_numpy_batch_ns"] / out[f"{name}_eval_ns"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    res = run()
    if args.json:
        print(json.dumps(res, indent=1))
        return
    for k, v in res.items():
        print(f"{k:40s} {v:12.2f}")


if __name__ == "__main__":
    main()
