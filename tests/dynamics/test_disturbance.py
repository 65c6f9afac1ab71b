"""A scenario's step disturbance (body moments, a body z force) acts on the plant from its
time on, and only the controller's integrators remove what it leaves: checked against
rigid-body arithmetic and the cascade's steady state."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import simulate
from rotortune.sim.signals import Scenario

QUIET = SimOptions(noise=False, motor_lag=False)


def scenario(axis: str, seconds: float, **disturbance) -> Scenario:
    channel = "altitude" if axis == "vertical" else axis
    amp = "amplitude_m" if axis == "vertical" else "amplitude_deg"
    return Scenario.from_dict({"name": "held", "duration_s": seconds, "plant": "axis",
                               "axis": axis,
                               "signals": {channel: {"type": "step", "t0_s": 0.0, amp: 0.0}},
                               "disturbance": disturbance})


@pytest.fixture(scope="module")
def kruk():
    return load_vehicle("kruk")


@pytest.mark.parametrize(("axis", "key", "inertia_index"), [
    ("roll", "roll_nm", 0), ("pitch", "pitch_nm", 1), ("yaw", "yaw_nm", 2)])
def test_open_loop_a_step_moment_is_a_ramp_of_rate(kruk, axis, key, inertia_index):
    # every loop off: the units hold the hover allocation (trimmed only as well as the
    # mixer's tables: a small drift of its own), the moment adds a ramp of rate on top
    def rate(**disturbance):
        tr = simulate(kruk, scenario(axis, 2.0, t0_s=0.5, **disturbance), Controller(),
                      options=QUIET)
        return tr.time, tr.true[f"{axis}_rate_rad_s"]

    t, pushed = rate(**{key: 0.3})
    _, alone = rate()
    alpha = 0.3 / kruk.inertia[inertia_index, inertia_index]
    # the rate recorded at step k is the state before step k's physics
    np.testing.assert_allclose(pushed - alone, alpha * np.maximum(t - 0.5, 0.0), rtol=1e-9,
                               atol=1e-12)


def test_open_loop_a_down_force_accelerates_the_vertical_plant(kruk):
    def vz(**disturbance):  # NED: positive down
        tr = simulate(kruk, scenario("vertical", 1.5, t0_s=0.5, **disturbance), Controller(),
                      options=QUIET)
        return tr.time, tr.true["vertical_speed_m_s"]

    t, pushed = vz(down_n=4.0)
    _, alone = vz()
    np.testing.assert_allclose(pushed - alone, 4.0 / kruk.mass_kg * np.maximum(t - 0.5, 0.0),
                               rtol=1e-9, atol=1e-12)


def test_the_rate_integrator_removes_the_steady_angle_error_p_alone_leaves(kruk):
    c = kruk.spec.controller
    sc = scenario("roll", 8.0, t0_s=0.5, roll_nm=0.5)
    no_i = c.model_copy(update={"roll": c.roll.model_copy(
        update={"rate": c.roll.rate.model_copy(update={"i": 0.0})})})
    offset = simulate(kruk, sc, no_i, options=SimOptions(noise=False)).true["roll_rad"][-1]
    # cascade P-P at rest: the rate P's torque P (K (0 - angle) - 0) balances the 0.5 N·m
    want = 0.5 / (c.roll.rate.p * c.roll.angle.p)
    assert offset == pytest.approx(want, rel=1e-3)
    with_i = simulate(kruk, sc, options=SimOptions(noise=False)).true["roll_rad"][-1]
    assert abs(with_i) < 0.05 * want


def test_the_disturbance_section_is_checked():
    with pytest.raises(InputError, match="disturbance.roll_nm"):
        scenario("roll", 1.0, t0_s=0.5, roll_nm="strong")
    with pytest.raises(InputError, match="disturbance"):
        scenario("roll", 1.0, t0_s=0.5, roll_nmm=0.3)  # misspelt
    with pytest.raises(InputError, match="disturbance.t0_s"):
        scenario("roll", 1.0, t0_s=-1.0, roll_nm=0.3)
    assert scenario("roll", 1.0, t0_s=0.5).disturbance.as_tuple() == (0.5, 0, 0, 0, 0)
