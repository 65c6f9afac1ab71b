"""A linear single-axis closed loop against python-control: the same step response.

The vehicle is a quad whose units' thrust is k d² with no voltage dependence, so the
mixer's inverse is exact and the roll axis is the linear plant I theta'' = tau, held over
each control period. python-control builds the same loop from the discretised plant and the
discrete cascade (angle P, rate PID with derivative on measurement through a first-order
filter, forward-Euler integrator), and its step response must match the kernel's.
"""
from __future__ import annotations

import numpy as np
import pytest

import control as ct
from cases import (
    python_control_cascade,
    quad_x_doc,
    square_law_single,
    step_scenario,
    write_vehicle,
)
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.dynamics.compile import SimOptions
from rotortune.sim.run import simulate

DT = 1 / 400.0


def python_control_step(inertia, kth, kp, ki, kd, fc, n):
    z = ct.tf([1, 0], [1], DT)
    alpha = DT / (DT + 1 / (2 * np.pi * fc))
    pi = kp + ki * DT * z / (z - 1)                     # I_k = I_(k-1) + Ki dt e_k
    d = -kd * alpha * (z - 1) / (DT * (z - (1 - alpha)))  # on the measured rate
    return python_control_cascade(1 / inertia, kth, pi, d, DT, n, 0.1)


@pytest.mark.parametrize("kth, kp, ki, kd, fc", [(6.0, 0.4, 0.3, 0.01, 40.0),
                                                 (4.0, 0.25, 0.0, 0.02, 25.0),
                                                 (8.0, 0.6, 0.8, 0.0, 30.0)])
def test_roll_step_matches_python_control(tmp_path, kth, kp, ki, kd, fc):
    k = 40.0  # N at full duty: hover at d ~ 0.35, no saturation for a 0.1 rad step
    vehicle = load_vehicle(write_vehicle(tmp_path, quad_x_doc(),
                                         {"single": square_law_single(k, 0.8)}))
    ctl = Controller.model_validate({"roll": {"angle": {"p": kth}, "rate": {
        "p": kp, "i": ki, "d": kd, "d_cutoff_hz": fc}}})
    n = 800
    tr = simulate(vehicle, step_scenario("roll", 0.1, n * DT), ctl, plant="axis", axis="roll",
                  options=SimOptions(noise=False, motor_lag=False, rate_setpoint_limit_rad_s=1e9))
    assert tr.stable and not tr.saturated.any()
    ref = python_control_step(vehicle.inertia[0, 0], kth, kp, ki, kd, fc, n)
    np.testing.assert_allclose(tr.true["roll_rad"], ref, atol=1e-9 * 0.1 + 1e-10)

