"""Speed benchmarks of rotortune, each against a reference measured in the same run.

    python benchmarks/run.py [--json]

1. The full closed loop of Kruk (8 motors, 2 coaxial Takagi-Sugeno + 4 polynomial units,
   cascade PIDs, noise, 4 physics sub-steps) for one candidate (the compiled kernel, and the
   whole `simulate` call with its set-up), for a batch of 1,000 (candidate-steps per second,
   both cores), the roll axis plant, and the same full plant written straightforwardly in
   numpy and stepped from Python (`numpy_reference.py`); then the kernel and a batch in the
   firmware structures (PX4, ArduPilot: their attitude laws, filters and mixers, with the
   defaults derived for Kruk), against the same reference.
   Targets: >= 1,000,000 control steps/s on one core, >= 300 x the numpy reference.
2. Unit-model evaluation inside a compiled loop, against the models called from Python
   one point at a time and vectorised over a batch. Target: well under a microsecond.
3. The whole sequential tuning of Kruk (four axes, stand, merged refinement) at the default
   budget. Target: under 60 s on 2 cores.
4. `rotortune demo` (what `make demo` runs) in a new process, first with an empty numba cache
   directory (``cold_demo_s``: every compiled function compiled, as on a fresh clone), then
   again with that cache (``warm_demo_s``); the installation itself is not included.
   ``--no-demo`` skips it.
5. ``rotortune check`` on Kruk (the vehicle file's gains, a 10 s full manoeuvre per sample,
   margins included): samples per second in this process without Dask, then on a local Dask
   cluster of 1 and of 2 worker processes (started before the clock, warmed), and the
   overhead of 1 worker against this process (the faster of two runs each: this process
   before and after the clusters, 1 worker before and after 2; target: under 15 % at
   2,000 samples, the default ``--campaign-samples``, about 5 minutes on 2 cores), and the
   same in CPU time (the workers' and this process's: what Dask costs whatever else the
   machine runs). ``--no-campaign`` skips it.
6. The live tuning page (``rotortune ui``, `ui_latency.py`): a change of MC_ROLLRATE_P to its
   redrawn charts, measured in headless Chromium (Kruk, PX4, roll-step, 5 s at 400 Hz):
   ``ui_update_ms_p50``, ``ui_update_ms_p95``. Target: p95 under 50 ms on 2 cores. Left out
   without Chromium or playwright; ``--no-ui`` skips it.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control.layout import F0
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.propulsion.compiled import duty_for_thrust_path, pack, unit_output
from rotortune.sim.run import run_candidates, simulate
from rotortune.sim.signals import Scenario

sys.path.insert(0, str(Path(__file__).parent))
from numpy_reference import NumpyFullPlant  # noqa: E402
from ui_latency import ui_latency  # noqa: E402


def _best(fn, repeats=5) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def _manoeuvre(seconds: float) -> Scenario:
    return Scenario.from_dict({
        "name": "bench", "duration_s": seconds, "plant": "full",
        "signals": {"roll": {"type": "sine", "amplitude_deg": 5.0, "frequency_hz": 0.5},
                    "pitch": {"type": "doublet", "t0_s": 1.0, "width_s": 1.0,
                              "amplitude_deg": 5.0},
                    "altitude": {"type": "sine", "amplitude_m": 0.5, "frequency_hz": 0.2}}})


STRUCTURES = ("cascade", "px4", "ardupilot")


def _gains(vehicle, structure: str) -> np.ndarray:
    """The vehicle file's cascade, or a firmware structure's defaults derived for it."""
    if structure == "cascade":
        return gains_vector(vehicle.spec.controller)
    return gains_vector(Controller(structure=structure), vehicle)


def _candidates(g: np.ndarray, n: int) -> np.ndarray:
    """`n` candidates: the loops' gains varied by up to 20 %, the structure block (after F0)
    as it is."""
    cands = np.tile(g, (n, 1))
    cands[:, :F0] *= np.random.default_rng(0).uniform(0.8, 1.2, (n, F0))
    return cands


def _kernel_only(vehicle, scenario, structure: str = "cascade"):
    """The compiled closed loop alone, recording the whole trajectory (what `simulate`
    does without its set-up: scenario sampling, noise draws, result objects)."""
    from rotortune.dynamics.kernel import run
    from rotortune.sim.run import _noise, _setup, hover_state, plant_arrays

    plain = SimOptions(motor_lag=False)
    _, _, cv, plant, t, ref, opt = _setup(vehicle, scenario, None, None, plain, None)
    n = len(t)
    draws, sd = _noise(cv, plant, n, 0, plain)
    g = _gains(vehicle, structure)
    arrays = plant_arrays(cv)
    out = (np.zeros((n, 8)), np.zeros((n, 8)), np.zeros((n, cv.n_motors)),
           np.zeros((n, cv.n_units)), np.zeros(n), np.zeros(n, dtype=np.int8))
    s0 = hover_state(ref)
    no_duty = np.zeros((0, cv.n_motors))
    return lambda: run(arrays, g, opt, ref, draws, sd, s0, no_duty, *out)


def closed_loop() -> dict:
    kruk = load_vehicle("kruk")
    long = _manoeuvre(60.0)
    plain = SimOptions(motor_lag=False)  # the target's plant: no motor lag
    simulate(kruk, long, duration_s=0.5, options=plain)  # compile
    n = int(60.0 * kruk.spec.loop_rate_hz)
    full_api = n / _best(lambda: simulate(kruk, long, options=plain))
    lagged = n / _best(lambda: simulate(kruk, long))
    full = n / _best(_kernel_only(kruk, long))
    axis = n / _best(lambda: simulate(kruk, long, plant="axis", axis="roll", options=plain))
    firmware = {s: n / _best(_kernel_only(kruk, long, s)) for s in STRUCTURES[1:]}
    short = _manoeuvre(3.0)
    short_steps = int(3.0 * kruk.spec.loop_rate_hz)
    batch_rate, stable = {}, {}
    for structure in STRUCTURES:
        cands = _candidates(_gains(kruk, structure), 1000)
        run_candidates(kruk, short, cands[:2], duration_s=0.1)  # compile
        res = {}

        def batch(cands=cands, res=res):
            res["b"] = run_candidates(kruk, short, cands, options=plain)

        batch_rate[structure] = 1000 * short_steps / _best(batch, repeats=3)
        stable[structure] = float(res["b"].stable.mean())
    ref = NumpyFullPlant(kruk)
    ref_steps = 400
    target = np.zeros(4)
    numpy_rate = ref_steps / _best(lambda: [ref.step(target) for _ in range(ref_steps)], repeats=2)
    out = {"full_steps_per_s": full, "full_simulate_call_steps_per_s": full_api,
           "full_with_motor_lag_steps_per_s": lagged,
           "full_batch_steps_per_s": batch_rate["cascade"],
           "axis_steps_per_s": axis, "numpy_reference_steps_per_s": numpy_rate,
           "ratio_full_vs_numpy": full / numpy_rate,
           "batch_stable_fraction": stable["cascade"]}
    for s in STRUCTURES[1:]:  # the firmware structures against the same (cascade) reference
        out[f"full_{s}_steps_per_s"] = firmware[s]
        out[f"ratio_full_{s}_vs_numpy"] = firmware[s] / numpy_rate
        out[f"full_{s}_batch_steps_per_s"] = batch_rate[s]
        out[f"{s}_batch_stable_fraction"] = stable[s]
    return out


@njit(cache=True)
def _sweep(p, n, coaxial):
    acc = 0.0
    for k in range(n):
        d = (k % 1000) * 0.001
        acc += unit_output(p, d, d if coaxial else 0.0, 21.0 + (k % 7) * 0.6, 0)
    return acc


@njit(cache=True)
def _invert(p, n, coaxial):
    acc = 0.0
    for k in range(n):
        acc += duty_for_thrust_path(p, 1.0 + (k % 1000) * 0.015, 23.0, 1.0,
                                    1.0 if coaxial else 0.0)
    return acc


def unit_models() -> dict:
    kruk = load_vehicle("kruk")
    out = {}
    n = 2_000_000
    for name, kind in (("polynomial", "single"), ("takagi_sugeno", "coaxial")):
        model = next(u.model for u in kruk.units if u.kind == kind)
        out.update(_unit_model(name, model, kind == "coaxial", n))
    return out


def _unit_model(name: str, model, coaxial: bool, n: int) -> dict:
    """One unit model compiled (`n` evaluations, n / 10 inversions), called from Python one
    point at a time and vectorised over 100,000 points, in ns per point."""
    p = pack(model)
    _sweep(p, 10, coaxial), _invert(p, 10, coaxial)
    x = np.column_stack([np.full(1, 0.5)] * model.n_motors + [np.full(1, 23.0)])
    xb = np.column_stack([np.linspace(0, 1, 100_000)] * model.n_motors
                         + [np.full(100_000, 23.0)])
    out = {f"{name}_eval_ns": _best(lambda: _sweep(p, n, coaxial)) / n * 1e9,
           f"{name}_inverse_ns": _best(lambda: _invert(p, n // 10, coaxial)) / (n // 10) * 1e9,
           f"{name}_python_call_ns":
               _best(lambda: [model.evaluate(x) for _ in range(2000)]) / 2000 * 1e9,
           f"{name}_numpy_batch_ns": _best(lambda: model.evaluate(xb)) / len(xb) * 1e9}
    out[f"{name}_ratio_vs_python_call"] = out[f"{name}_python_call_ns"] / out[f"{name}_eval_ns"]
    return out


def tuning() -> dict:
    """Wall time of the whole sequential tuning of Kruk (four axes, stand, merged) at the
    default budget, on all cores (target: under 60 s on 2 cores)."""
    from rotortune.tuning.procedure import tune

    kruk = load_vehicle("kruk")
    tune(kruk, stages="axis", loops=("roll",), budget=1)  # compile
    t = time.perf_counter()
    result = tune(kruk)
    wall = time.perf_counter() - t
    return {"tune_kruk_wall_s": wall, "tune_kruk_stages": len(result.stages),
            "tune_kruk_evaluations": sum(s.evaluations for s in result.stages)}


def demo() -> dict:
    """Wall time of ``rotortune demo`` (Kruk, PX4, default budget) in a fresh process, cold
    (an empty numba cache directory) then warm (the cache the cold run filled)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"),
                   MPLBACKEND="Agg")
        cli = [sys.executable, "-m", "rotortune.cli", "demo", "--vehicle", "kruk"]
        for name in ("cold_demo_s", "warm_demo_s"):
            t = time.perf_counter()
            subprocess.run([*cli, "--out", str(Path(tmp) / name)], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            out[name] = time.perf_counter() - t
    return out


def campaign(samples: int) -> dict:
    """Samples per second of a check on Kruk: in this process, on 1 and 2 Dask workers."""
    from rotortune.campaign.check import Campaign, fly
    from rotortune.campaign.cluster import dask_executor

    c = Campaign.of("kruk", None, "full-manoeuvre", seed=0, duration_s=10.0)
    fly(c, 2)  # compile / load the caches

    def in_process():
        t, cpu = time.perf_counter(), time.process_time()
        r = fly(c, samples)
        out["campaign_cpu_ms_per_sample_in_process"] = min(
            out.get("campaign_cpu_ms_per_sample_in_process", np.inf),
            1e3 * (time.process_time() - cpu) / samples)
        return r, samples / (time.perf_counter() - t)

    def workers_cpu(client) -> float:
        import resource

        use = client.run(lambda: resource.getrusage(resource.RUSAGE_SELF))
        return sum(u.ru_utime + u.ru_stime for u in use.values())

    # in this process before and after the clusters, and one worker before and after two:
    # the better run of each counted (the machine's other load moves either), so the
    # overhead is the better of two against the better of two
    out: dict = {"campaign_samples": samples}
    here, first = in_process()
    for workers in (1, 2, 1):
        t = time.perf_counter()
        with dask_executor(workers=workers) as ex:
            from distributed import default_client

            out[f"campaign_cluster_start_s_{workers}_workers"] = time.perf_counter() - t
            before, cpu = workers_cpu(default_client()), time.process_time()
            t = time.perf_counter()
            r = fly(c, samples, executor=ex, workers=workers)
            rate = samples / (time.perf_counter() - t)
            # CPU of the workers and of this process (client and scheduler): what Dask
            # costs, whatever else the machine runs
            spent = workers_cpu(default_client()) - before + time.process_time() - cpu
            key = f"campaign_samples_per_s_{workers}_workers"
            out[key] = max(out.get(key, 0.0), rate)
            key = f"campaign_cpu_ms_per_sample_{workers}_workers"
            out[key] = min(out.get(key, np.inf), 1e3 * spent / samples)
        assert r.ise.tobytes() == here.ise.tobytes()  # the same numbers
    out["campaign_samples_per_s_in_process"] = max(first, in_process()[1])
    out["campaign_overhead_1_worker"] = (out["campaign_samples_per_s_in_process"]
                                         / out["campaign_samples_per_s_1_workers"] - 1.0)
    out["campaign_speedup_2_workers"] = (out["campaign_samples_per_s_2_workers"]
                                         / out["campaign_samples_per_s_in_process"])
    out["campaign_cpu_overhead_1_worker"] = (out["campaign_cpu_ms_per_sample_1_workers"]
                                             / out["campaign_cpu_ms_per_sample_in_process"]
                                             - 1.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--no-demo", action="store_true", help="skip the cold and warm demo")
    ap.add_argument("--no-campaign", action="store_true", help="skip the check's benchmark")
    ap.add_argument("--campaign-samples", type=int, default=2000,
                    help="samples of the check's benchmark (the target is stated at 2000)")
    ap.add_argument("--only-campaign", action="store_true", help="run the check's only")
    ap.add_argument("--no-ui", action="store_true", help="skip the live page's latency")
    args = ap.parse_args()
    if args.only_campaign:
        res = campaign(args.campaign_samples)
    else:
        res = {**closed_loop(), **unit_models(), **tuning(), **({} if args.no_demo else demo()),
               **({} if args.no_campaign else campaign(args.campaign_samples)),
               **({} if args.no_ui else ui_latency())}
    if args.json:
        print(json.dumps(res, indent=1))
        return
    for k, v in res.items():
        print(f"{k:40s} {v:14.2f}")


if __name__ == "__main__":
    main()
