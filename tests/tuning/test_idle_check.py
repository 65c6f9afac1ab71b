"""The tuning's idle check against the kernel's own trajectories (`sim.run.simulate`).

Kruk's vehicle-file cascade on the full manoeuvre takes motors to their idle (the mixer gives
way, test_idle.py); PX4's stock gains keep every motor clear. The check must find the same
motors at idle, for as long at a stretch, as a plain simulation does, fail exactly when a
stretch is longer than its limit, and, over the robust set, find no headroom larger than the
nominal run's (the nominal run is one of its variations).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.sim.run import simulate
from rotortune.tuning.procedure import IDLE_HOLD_S, idle_check


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


def _stretches(at: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a 1-D boolean array, counted one sample at a time."""
    out, n = [], 0
    for flag in at:
        if flag:
            n += 1
        elif n:
            out.append(n)
            n = 0
    return out + ([n] if n else [])


def _idle_at(kruk, idle: float | None, tmp_path):
    """Kruk, or a copy whose every motor idles at `idle`."""
    if idle is None:
        return kruk
    from cases import bundled_copy

    return load_vehicle(bundled_copy("kruk", tmp_path / "kruk-idle.yaml",
                                     lambda u: u.update(idle_duty=idle)))


@pytest.mark.parametrize("idle", [None, 0.35])
def test_motors_at_idle_and_how_long_are_those_a_simulation_shows(kruk, idle, tmp_path):
    """The vehicle-file cascade on the full manoeuvre: the motors the check finds at their
    idle, and the longest stretch there, are those of a plain simulation (counted here
    sample by sample); the check fails exactly when a stretch exceeds `IDLE_HOLD_S`. With
    Kruk's own idles the stretches are short (passed, the touches named); with every idle
    at 0.35 the coaxial motors are held for longer (failed)."""
    v = _idle_at(kruk, idle, tmp_path)
    g = gains_vector(v.spec.controller, v)
    check = idle_check(v, g, "nominal", noise_inflation=1.0)
    tr = simulate(v, "full-manoeuvre", v.spec.controller, seed=0)
    dt = 1.0 / v.spec.loop_rate_hz
    longest = np.array([max(_stretches(tr.duty[:, m] <= v.idle_duty[m] + 1e-9), default=0)
                        for m in range(v.n_motors)]) * dt
    got = np.array([m["longest_at_idle_s"] for m in check["motors"]])
    assert (got > 0).tolist() == (longest > 0).tolist() and (longest > 0).any()
    assert got == pytest.approx(longest, abs=0.02)  # the same run but for the noise draws
    assert check["ok"] is bool(got.max() <= IDLE_HOLD_S + 1e-12)
    assert check["ok"] is (idle is None)
    first = int(np.argmax(got > 0))
    unit = check["motors"][first]["unit"]
    verb = "at" if check["ok"] else "held at"
    assert f"motor {first} ({unit}) {verb} its idle" in check["detail"]


def test_stock_px4_gains_keep_every_motor_clear_and_the_headroom_is_the_runs(kruk):
    stock = Controller(structure="px4")
    g = gains_vector(stock, kruk)
    nominal = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    tr = simulate(kruk, "full-manoeuvre", stock, seed=0, options=SimOptions())
    headroom = tr.duty.min(axis=0) - kruk.idle_duty
    assert nominal["ok"] is True and "every motor above its idle" in nominal["detail"]
    got = np.array([m["headroom"] for m in nominal["motors"]])
    assert got == pytest.approx(headroom, abs=0.02)  # noise draws differ, nothing else
    robust = idle_check(kruk, g)  # the cautious set holds the nominal run: no more headroom
    assert all(r["headroom"] <= n["headroom"] + 0.02
               for r, n in zip(robust["motors"], nominal["motors"]))
    assert {m["corner"] for m in robust["motors"]} - {"nominal"}  # other corners go lower
