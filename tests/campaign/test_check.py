"""The check's runs: a sample's plant in the kernel, its margins, the same numbers on any
executor and chunking, replay, cancellation."""
from __future__ import annotations

import dataclasses
import json
from concurrent.futures import Executor, ThreadPoolExecutor

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.certificate import certificate
from rotortune.campaign.check import Campaign, fly, replay, run_chunk
from rotortune.campaign.plants import PlantSamples
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import compiled, simulate
from rotortune.tuning.margins import Corner, corner_plant, delay_required, plant_margins


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


@pytest.fixture(scope="module")
def campaign(kruk):
    return Campaign.of(kruk, None, "full-manoeuvre", seed=5, duration_s=2.5)


def nominal(kruk, *, voltage, delay=False, noise_seed=42) -> PlantSamples:
    cv = compiled(kruk)
    n = cv.n_units
    return PlantSamples.from_dicts([{
        "index": 0, "mass_scale": 1.0, "inertia": cv.inertia.tolist(),
        "com_offset_m": [0.0, 0.0, 0.0], "thrust_scale": [1.0] * n, "torque_scale": [1.0] * n,
        "weak_unit": 0, "weak_factor": 1.0, "lag_scale": 1.0, "compute_delay": delay,
        "voltage_v": voltage, "noise_scale": 1.0, "noise_seed": noise_seed}])


def test_the_nominal_sample_flies_as_simulate_does(kruk, campaign):
    r = run_chunk(campaign, nominal(kruk, voltage=23.0, delay=True))
    tr = simulate(kruk, "full-manoeuvre", plant="full", seed=42, duration_s=2.5,
                  options=SimOptions(voltage_v=23.0, compute_delay=True))
    assert r.statuses() == [tr.verdict.status]
    assert r.ise[0].tolist() == [tr.ise(a) for a in tr.axes()]
    assert r.steps[0] == tr.steps and r.saturated_steps[0] == int(tr.saturated.sum())


def test_the_nominal_samples_margins_are_the_tuning_corners(kruk, campaign):
    cv = compiled(kruk)
    r = run_chunk(campaign, nominal(kruk, voltage=cv.voltage_full_v))
    required = delay_required(1 / kruk.spec.loop_rate_hz, cv.motor_lag_s[0])
    assert r.delay_required_s[0] == required
    for k, loop in enumerate(("roll", "pitch", "yaw", "vertical")):
        plant = corner_plant(kruk, campaign.gains, loop, Corner("nominal, full battery"))
        inner, outer = plant_margins(campaign.gains, loop, plant)
        for j, m in enumerate((inner, outer)):
            assert r.margins[0, k, j] == pytest.approx(
                [m.gain_margin_db, m.phase_margin_deg, m.delay_margin_s], rel=1e-9)


def test_a_robust_set_corner_as_a_sample_has_that_corners_margins(kruk, campaign):
    cv = compiled(kruk)
    base = nominal(kruk, voltage=cv.voltage_empty_v)
    corner = dataclasses.replace(base, mass_scale=np.array([1.1]), lag_scale=np.array([1.5]),
                                 inertia=base.inertia * 1.2)
    r = run_chunk(campaign, corner)
    assert r.delay_required_s[0] == delay_required(1 / kruk.spec.loop_rate_hz,
                                                   1.5 * cv.motor_lag_s[0])
    c = Corner("heavy, sluggish, empty", "empty", 1.1, 1.2, 1.5)
    for k, loop in enumerate(("roll", "pitch", "yaw", "vertical")):
        inner, outer = plant_margins(campaign.gains, loop,
                                     corner_plant(kruk, campaign.gains, loop, c))
        assert r.margins[0, k, 0] == pytest.approx(
            [inner.gain_margin_db, inner.phase_margin_deg, inner.delay_margin_s], rel=1e-9)
        assert r.margins[0, k, 1] == pytest.approx(
            [outer.gain_margin_db, outer.phase_margin_deg, outer.delay_margin_s], rel=1e-9)
    nominal_pm = run_chunk(campaign, base).margins[0, 0, 1, 1]
    assert r.margins[0, 0, 1, 1] < nominal_pm  # the roll angle loop's phase margin


class Recording(Executor):
    """A thread pool that keeps every future it hands out."""

    def __init__(self, workers):
        self.pool, self.futures = ThreadPoolExecutor(workers), []

    def submit(self, fn, *args, **kwargs):
        f = self.pool.submit(fn, *args, **kwargs)
        self.futures.append(f)
        return f

    def shutdown(self, wait=True, **kw):
        self.pool.shutdown(wait=wait, cancel_futures=True)


def test_the_same_certificate_for_any_chunking_and_executor(campaign):
    text = lambda r: json.dumps(certificate(campaign, r), allow_nan=False)  # noqa: E731
    here = text(fly(campaign, 6))
    assert text(fly(campaign, 6, chunk_size=1)) == here
    with ThreadPoolExecutor(2) as pool:
        assert text(fly(campaign, 6, executor=pool, chunk_size=4)) == here
    # samples 2..5 alone are the same rows
    part = fly(campaign, range(2, 6))
    full = fly(campaign, 6)
    assert part.ise.tolist() == full.ise[2:].tolist()
    assert part.margins[~np.isnan(part.margins)].tolist() == \
        full.margins[2:][~np.isnan(full.margins[2:])].tolist()


def test_replay_of_a_sample_is_its_run(campaign):
    r = fly(campaign, range(3, 5))
    for row in range(2):
        tr = replay(campaign, r.samples.sample(row))
        assert tr.verdict.status == r.statuses()[row]
        assert [tr.ise(a) for a in tr.axes()] == r.ise[row].tolist()


def test_an_interrupt_cancels_the_chunks_not_run(campaign):
    pool = Recording(1)
    seen = []

    def progress(done, total, message):
        seen.append(done)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fly(campaign, 8, executor=pool, chunk_size=1, progress=progress)
    pool.shutdown()
    assert seen == [1]
    assert len(pool.futures) == 8
    assert sum(f.cancelled() for f in pool.futures) >= 5
