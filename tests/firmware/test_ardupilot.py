"""ArduPilot mixer factors and thrust linearisation against hand-computed references.

ArduPilot's quad X (AP_MotorsMatrix::setup_quad_matrix, add_motor: roll cos(angle + 90°),
pitch cos(angle), yaw ±1, then normalise_rpy_factors to 0.5): motor 1 at 45° ccw, motor 2
at -135° ccw, motor 3 at -45° cw, motor 4 at 135° cw give

    motor  roll  pitch  yaw  throttle
      1   -0.5   0.5   0.5   1
      2    0.5  -0.5   0.5   1
      3    0.5   0.5  -0.5   1
      4   -0.5  -0.5  -0.5   1
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.firmware import (
    actuator_to_thrust,
    ardupilot_mixer,
    motor_factors,
    thrust_to_actuator,
)
from rotortune.firmware.ardupilot import (
    _demand_matrix,
    detect_frame,
    frame_factors,
    geometry_factors,
    normalise_rpy_factors,
)
from rotortune.firmware.rotors import rotors

QUAD_X = np.array([[-0.5, 0.5, 0.5, 1], [0.5, -0.5, 0.5, 1], [0.5, 0.5, -0.5, 1],
                   [-0.5, -0.5, -0.5, 1]])


def test_quad_x_table_and_normalisation():
    np.testing.assert_allclose(frame_factors(1, 1), QUAD_X, atol=1e-12)
    f = normalise_rpy_factors(np.array([[2.0, -1, 4, 3], [-1, 0.5, -2, -1]]))
    np.testing.assert_allclose(f, [[0.5, -0.5, 0.5, 1], [-0.25, 0.25, -0.25, 0]])


def test_quad_x_from_geometry_matches_ardupilot(quad):
    np.testing.assert_allclose(geometry_factors(quad), QUAD_X, atol=1e-9)
    assert detect_frame(quad) == (1, 1, (1, 2, 3, 4))
    m = ardupilot_mixer(quad)
    assert m.params == {"FRAME_CLASS": 1, "FRAME_TYPE": 1} and m.script is None


def test_x8_is_octaquad_with_servo_functions(x8):
    fc, ft, numbers = detect_frame(x8)
    assert (fc, ft) == (4, 1)
    # upper FR ccw is ArduPilot motor 1, lower FR cw motor 6 (octaquad X table)
    assert numbers[0] == 1 and numbers[4] == 6
    m = ardupilot_mixer(x8)
    assert m.params["SERVO5_FUNCTION"] == 32 + 6
    assert sorted(numbers) == list(range(1, 9))
    np.testing.assert_allclose(m.factors, frame_factors(4, 1)[np.array(numbers) - 1])
    # same position: the pair shares roll and pitch, opposite yaw
    np.testing.assert_allclose(m.factors[0, :2], m.factors[4, :2])
    assert m.factors[0, 2] == -m.factors[4, 2]


def test_kruk_scripting_matrix_decouples():
    kruk = load_vehicle("kruk")
    m = ardupilot_mixer(kruk)
    assert m.frame_class == 15 and m.script.count("MotorsMatrix:add_motor_raw(") == 8
    assert "MotorsMatrix:init(8)" in m.script
    f = motor_factors(kruk)
    assert np.abs(f[:, :3]).max() == pytest.approx(0.5) and f[:, 3].max() == pytest.approx(1.0)
    b = _demand_matrix(rotors(kruk))
    for j in range(4):  # each demand changes only its own axis
        w = b @ f[:, j]
        assert np.abs(np.delete(w, j)).max() < 1e-9 * np.abs(w[j])


def test_thrust_linearisation_by_hand():
    e, smin, smax = 0.65, 0.15, 0.95
    # no battery compensation: (1-e) r + e r² = t
    r = ((e - 1) + np.sqrt((1 - e) ** 2 + 4 * e * 0.5)) / (2 * e)
    assert thrust_to_actuator(0.5, e, 16.0, 0, 0, smin, smax) == pytest.approx(
        smin + (smax - smin) * r)
    # battery at 90 % of MOT_BAT_VOLT_MAX: lift_max = 0.9 (1-e) + e 0.81, r / 0.9
    lm = 0.9 * (1 - e) + e * 0.81
    r = ((e - 1) + np.sqrt((1 - e) ** 2 + 4 * e * lm * 0.5)) / (2 * e)
    got = thrust_to_actuator(0.5, e, 15.12, 16.8, 14.0, smin, smax)
    assert got == pytest.approx(smin + (smax - smin) * r / 0.9)
    assert thrust_to_actuator(0.3, 0.0, 16.0, 0, 0, smin, smax) == pytest.approx(smin + 0.8 * 0.3)
    t = np.linspace(0, 0.9, 10)
    back = actuator_to_thrust(thrust_to_actuator(t, e, 15.0, 16.8, 14.0, smin, smax), e, 15.0,
                              16.8, 14.0, smin, smax)
    np.testing.assert_allclose(back, t, atol=1e-12)
