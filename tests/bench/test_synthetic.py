"""The synthetic bench generator obeys the physics it documents."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rotortune.bench.synthetic import MotorPropeller, step_test, unit_truth, wake_factor

MOTOR = MotorPropeller(920, 0.12, 0.5, 4.4e-06, 7.0e-08, dead_zone=0.05)


def test_steady_speed_balances_motor_and_propeller():
    d, v = np.array([0.3, 0.6, 1.0]), 16.0
    w = MOTOR.speed(d, v)
    kv = 920 * 2 * math.pi / 60
    current = 0.5 + MOTOR.torque_coeff * w ** 2 * kv  # motor torque = propeller torque
    v_eff = v * (d - 0.05) / 0.95
    np.testing.assert_allclose(v_eff, 0.12 * current + w / kv, rtol=1e-10)
    assert np.all(np.diff(w) > 0)


def test_dead_zone_gives_no_thrust():
    t = unit_truth([MOTOR], np.array([[0.0], [0.04], [0.05]]), 16.0)
    assert np.all(t.thrust_n == 0) and np.all(t.current_a == 0)


def test_thrust_and_torque_grow_with_speed_squared():
    t = unit_truth([MOTOR], np.array([[0.5], [0.9]]), 16.0)
    w = t.rpm * 2 * math.pi / 60
    np.testing.assert_allclose(t.thrust_n, MOTOR.thrust_coeff * w ** 2)
    np.testing.assert_allclose(t.torque_nm, MOTOR.torque_coeff * w ** 2)


def test_lower_rotor_loses_a_fifth_in_the_wake():
    assert wake_factor(np.array([100.0]), np.array([100.0]))[0] == pytest.approx(0.8)
    assert wake_factor(np.array([0.0]), np.array([100.0]))[0] == pytest.approx(1.0)
    both = unit_truth([MOTOR, MOTOR], np.array([[0.7, 0.7]]), 16.0)
    upper = unit_truth([MOTOR], np.array([[0.7]]), 16.0)
    assert both.thrust_n[0] == pytest.approx(1.8 * upper.thrust_n[0])
    assert both.torque_nm[0] == pytest.approx(0.0, abs=1e-12)  # counter-rotating, equal
    lead = unit_truth([MOTOR, MOTOR], np.array([[0.8, 0.4]]), 16.0)
    assert lead.torque_nm[0] > 0  # net torque opposes the upper rotor when it leads


def test_battery_sags_with_current_and_runs_are_seeded():
    a = step_test([MOTOR], 16.8, internal_resistance_ohm=0.05, seed=3)
    b = step_test([MOTOR], 16.8, internal_resistance_ohm=0.05, seed=3)
    np.testing.assert_array_equal(a["thrust_n"], b["thrust_n"])
    current = unit_truth([MOTOR], a["duty"], a["truth_voltage_v"]).current_a
    np.testing.assert_allclose(a["truth_voltage_v"], 16.8 - 0.05 * current, atol=1e-9)


def test_scaled_to_hits_the_requested_thrust():
    m = MOTOR.scaled_to(12.0, 16.8)
    assert unit_truth([m], np.array([[1.0]]), 16.8).thrust_n[0] == pytest.approx(12.0, rel=1e-9)
    assert m.torque_coeff / m.thrust_coeff == pytest.approx(
        MOTOR.torque_coeff / MOTOR.thrust_coeff)
