"""A run is stable only if it settles and tracks: sustained and growing oscillations, a vehicle
that falls, a mixer saturated all run are failures (issue "Oscillation is not stability")."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.cli import app
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import simulate, simulate_batch
from rotortune.sim.signals import Scenario
from rotortune.sim.verdict import Limits, verdict

DT = 0.0025
T = np.arange(0.0, 6.0, DT)


def synthetic(rate_roll: np.ndarray, ref_roll: np.ndarray | None = None):
    true, reference = np.zeros((len(T), 8)), np.zeros((len(T), 4))
    true[:, 3] = rate_roll
    if ref_roll is not None:
        reference[:, 0] = ref_roll
        true[:, 0] = ref_roll  # tracked exactly
    return true, reference


@pytest.mark.parametrize(("signal", "status", "kind"), [
    (0.3 * np.sin(2 * np.pi * 2.0 * T), "oscillating", "sustained"),
    (0.05 * np.exp(0.5 * T) * np.sin(2 * np.pi * 3.0 * T), "oscillating", "growing"),
    (0.3 * np.exp(-2.0 * T) * np.sin(2 * np.pi * 2.0 * T), "stable", None),
    (0.02 * np.sin(2 * np.pi * 2.0 * T), "stable", None),   # below the floor: bench noise
    (0.3 * np.tanh(T), "stable", None),                      # a drift is no oscillation
])
def test_synthetic_signals(signal, status, kind):
    v = verdict(*synthetic(signal), DT, ("roll",))
    assert v.status == status, v
    if kind:
        assert f"roll: {kind} oscillation" in v.reasons[0]
        assert "rad/s RMS" in v.reasons[0]


def test_tracking_a_sine_or_steps_exactly_is_not_an_oscillation():
    sine = 0.2 * np.sin(2 * np.pi * 1.0 * T)
    v = verdict(*synthetic(np.gradient(sine, DT), sine), DT, ("roll",))
    assert v.ok, v
    steps = np.where((T > 2.0) & (T < 4.5), 0.17, 0.0)  # steps late in the run
    v = verdict(*synthetic(np.zeros_like(T), steps), DT, ("roll",))
    assert v.ok, v


def test_a_missed_reference_is_not_tracking_and_saturation_is_counted():
    ref = np.where(T > 1.0, 0.3, 0.0)
    true, reference = synthetic(np.zeros_like(T))
    reference[:, 0] = ref  # the vehicle does not move: no authority
    v = verdict(true, reference, DT, ("roll",))
    assert v.status == "not tracking" and "mean error 0.3 rad" in v.reasons[0]
    true[:, 0] = ref
    assert verdict(true, reference, DT, ("roll",)).ok
    v = verdict(true, reference, DT, ("roll",), saturated_steps=int(0.9 * len(T)))
    assert v.status == "not tracking" and "saturated for 90 %" in v.reasons[0]
    assert verdict(true, reference, DT, ("roll",), steps=100).status == "diverged"


def long_roll_step(seconds: float) -> Scenario:
    return Scenario.from_dict({"name": "long roll step", "duration_s": seconds, "plant": "axis",
                               "axis": "roll",
                               "signals": {"roll": {"type": "step", "t0_s": 0.5,
                                                    "amplitude_deg": 10.0}}})


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


def test_the_kernels_limit_cycle_is_oscillating_and_persists(kruk):
    # Kruk's cascade roll loop with three times its motor lag: a limit cycle, the same at 4 s
    # and at 16 s (an independent look: the amplitude over the last 4 s of a 4x longer run);
    # with its own lag the same loop settles
    slow = SimOptions(noise=False, motor_lag_s=(0.18, 0.27))
    short = simulate(kruk, "roll-step", options=slow)
    v = short.verdict
    assert short.stable and v.status == "oscillating", v  # the kernel finished the run
    long = simulate(kruk, long_roll_step(16.0), options=slow)
    tail = long.true["roll_rate_rad_s"][-int(4.0 * 400):]
    assert 0.5 * np.ptp(tail) > 0.2  # still swinging by more than 0.2 rad/s after 16 s
    assert long.verdict.status == "oscillating"
    settled = simulate(kruk, long_roll_step(16.0), options=SimOptions(noise=False))
    assert settled.verdict.ok
    assert np.ptp(settled.true["roll_rate_rad_s"][-int(4.0 * 400):]) < 1e-3


def test_a_vehicle_too_heavy_to_hover_falls_and_is_not_stable(kruk, tmp_path):
    heavy = dataclasses.replace(kruk, spec=kruk.spec.model_copy(update={"mass_kg": 25.0}))
    tr = simulate(heavy, "full-manoeuvre", seed=0)
    assert tr.stable  # nothing diverged: it fell, level
    assert tr.true["altitude_m"][-1] < -100.0
    v = tr.verdict
    assert v.status == "not tracking"
    assert any(r.startswith("vertical: not tracking") for r in v.reasons)
    assert any("saturated for 100 %" in r for r in v.reasons)


def test_the_batch_verdict_is_the_runs_verdict(kruk):
    c = kruk.spec.controller
    rate = c.roll.rate.model_copy(update={"p": 40.0 * c.roll.rate.p})
    wild = c.model_copy(update={"roll": c.roll.model_copy(update={"rate": rate})})
    batch = simulate_batch(kruk, "roll-step", [c, wild])
    singles = [simulate(kruk, "roll-step", g, seed=0).verdict for g in (c, wild)]
    assert [not s.ok for s in singles] == batch.failed().tolist()
    assert singles[0].ok and not singles[1].ok, singles


def test_sim_json_reports_the_verdict(tmp_path):
    r = CliRunner().invoke(app, ["sim", "kruk", "--scenario", "roll-step", "--no-noise",
                                 "--motor-lag", "0.18,0.27", "--out", str(tmp_path / "run"),
                                 "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["stable"] is False and s["status"] == "oscillating"
    assert s["reasons"][0].startswith("roll: sustained oscillation")
    r = CliRunner().invoke(app, ["sim", "kruk", "--scenario", "roll-step", "--no-noise",
                                 "--motor-lag", "0.18,0.27", "--out", str(tmp_path / "run2")])
    assert r.exit_code == 0 and "UNSTABLE: oscillating" in r.stdout, r.output


@pytest.mark.parametrize("vehicle", ["kruk", "falcon-v5"])
@pytest.mark.parametrize("structure", [None, "px4", "ardupilot"])
def test_no_false_alarm_on_the_bundled_scenarios(vehicle, structure):
    v = load_vehicle(vehicle)
    gains = Controller(structure=structure) if structure else None
    for sc in ("roll-step", "pitch-doublet", "yaw-step", "climb-step", "full-manoeuvre"):
        verdict_ = simulate(v, sc, gains, seed=0).verdict
        assert verdict_.ok, (sc, verdict_)


def test_the_limits_are_documented_numbers():
    lim = Limits()
    assert lim.rate_floor == (0.05, 0.05, 0.05, 0.05) and lim.sustained == 0.5
