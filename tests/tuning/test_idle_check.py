"""The tuning's idle check against the kernel's own trajectories (`sim.run.simulate`).

Kruk's vehicle-file cascade on the full manoeuvre holds motors at their idle (the mixer gives
way, test_idle.py); PX4's stock gains keep every motor clear. The check, run over the robust
set, must find the same motors at idle as a plain simulation does, and no headroom larger
than the nominal run's (the nominal run is one of its variations).
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions, gains_vector
from rotortune.sim.run import simulate
from rotortune.tuning.procedure import idle_check


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


def test_motors_the_cascade_holds_at_idle_are_those_a_simulation_shows(kruk):
    g = gains_vector(kruk.spec.controller, kruk)
    check = idle_check(kruk, g, "nominal", noise_inflation=1.0)
    tr = simulate(kruk, "full-manoeuvre", kruk.spec.controller, seed=0)
    at_idle = np.isclose(tr.duty.min(axis=0), kruk.idle_duty, atol=1e-9)
    held = np.array([m["at_idle_share"] > 0 for m in check["motors"]])
    assert at_idle.any()
    assert held.tolist() == at_idle.tolist()
    assert check["ok"] is False
    first = int(np.flatnonzero(held)[0])
    assert f"motor {first} ({check['motors'][first]['unit']}) held at its idle" in \
        check["detail"]
    share = (tr.duty <= kruk.idle_duty + 1e-9).mean(axis=0)
    for m in np.flatnonzero(held):  # the same run but for the noise draws: shares agree
        assert check["motors"][m]["at_idle_share"] == pytest.approx(share[m], abs=0.01)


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
