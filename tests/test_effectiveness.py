"""Effectiveness matrix, hover allocation and authority against hand-computed answers."""
from __future__ import annotations

import numpy as np
import pytest

from cases import quad_x_doc, square_law_coaxial, square_law_single, write_vehicle
from rotortune.airframe.effectiveness import (
    control_effectiveness,
    effectiveness_matrix,
    operating_point,
    summarize,
)
from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.units import G0

K, Q = 20.0, 0.4  # thrust = K d² (N), torque = Q d² (N·m): torque per thrust 0.02 m


def quad(tmp_path, k=K, arm=0.2, mass=2.0):
    return load_vehicle(write_vehicle(tmp_path, quad_x_doc(arm, mass),
                                      {"single": square_law_single(k, Q * k / K)}))


def test_quad_x_effectiveness_by_hand(tmp_path):
    v = quad(tmp_path)
    b6 = effectiveness_matrix(v, {u.name: 0.02 for u in v.units})
    # unit at (x, y, 0) with thrust up (0, 0, -1): r x a = (-y, x, 0); reaction along s*a
    a = 0.2
    expected = np.array([
        [0, 0, 0, 0],                   # Fx
        [0, 0, 0, 0],                   # Fy
        [-1, -1, -1, -1],               # Fz: thrust is up, body z is down
        [-a, a, a, -a],                 # roll: right-side units (y > 0) roll left
        [a, -a, a, -a],                 # pitch: front units (x > 0) pitch nose up
        [0.02, 0.02, -0.02, -0.02],     # yaw: ccw (s=-1) -> +z torque, as PX4's KM > 0
    ])
    np.testing.assert_allclose(b6, expected, atol=1e-15)
    np.testing.assert_allclose(control_effectiveness(b6)[3], [1, 1, 1, 1])


def test_quad_hover_and_authority_by_hand(tmp_path):
    v = quad(tmp_path)
    weight = 2.0 * G0
    p = operating_point(v, 15.0)
    assert p.can_hover
    np.testing.assert_allclose([u.thrust_n for u in p.units], weight / 4, rtol=1e-9)
    np.testing.assert_allclose([u.duty[0] for u in p.units], np.sqrt(weight / 4 / K),
                               rtol=1e-8)
    assert p.max_thrust_n == pytest.approx(4 * K)
    assert p.thrust_to_weight == pytest.approx(4 * K / weight)
    # Tmax = 20 N >= W/2 = 9.8 N: one side can carry the whole weight -> roll = arm * W
    for axis in ("roll", "pitch"):
        lo, hi = p.authority_nm[axis]
        assert hi == pytest.approx(0.2 * weight, rel=1e-7)
        assert lo == pytest.approx(-0.2 * weight, rel=1e-7)
    # yaw: one spin pair carries the weight -> (Q/T) * W
    assert p.authority_nm["yaw"][1] == pytest.approx(0.02 * weight, rel=1e-6)


def test_authority_limited_by_unit_thrust(tmp_path):
    # Tmax = 0.4 W per unit: one side takes 2 * 0.4 W, the other 0.1 W -> 2 a (0.8 W - 0.5 W)
    weight = 2.0 * G0
    v = quad(tmp_path, k=0.4 * weight)
    p = operating_point(v, 15.0)
    assert p.authority_nm["roll"][1] == pytest.approx(2 * 0.2 * (0.8 - 0.5) * weight, rel=1e-7)


def test_cannot_hover_when_too_heavy(tmp_path):
    v = quad(tmp_path, mass=10.0)  # 4 x 20 N < 98 N
    s = summarize(v)
    assert not s.full.can_hover
    assert any("cannot hover" in w for w in s.warnings)
    assert s.full.authority_nm["roll"] == (None, None)


def test_asymmetric_centre_of_mass_shifts_hover_thrust(tmp_path):
    doc = quad_x_doc()
    doc["center_of_mass_m"] = [0.05, 0.0, 0.0]  # CoM towards the front units
    v = load_vehicle(write_vehicle(tmp_path, doc, {"single": square_law_single(K, Q)}))
    p = operating_point(v, 15.0)
    t = np.array([u.thrust_n for u in p.units])
    weight = 2.0 * G0
    # front (x = 0.15) and rear (x = -0.25) pairs balance pitch: 0.15 F = 0.25 R, F + R = W/2
    np.testing.assert_allclose(t[[0, 2]], weight / 2 * 0.25 / 0.4, rtol=1e-8)
    np.testing.assert_allclose(t[[1, 3]], weight / 2 * 0.15 / 0.4, rtol=1e-8)
    b = p.effectiveness
    np.testing.assert_allclose(b @ t, [0, 0, 0, weight], atol=1e-9)


def test_coaxial_units_hover_and_yaw_from_differential_duty(tmp_path):
    doc = quad_x_doc()
    for i, u in enumerate(doc["units"]):
        u.update(kind="coaxial", model="models/coax.json", motors=[i, i + 4],
                 spin=[u["spin"], "cw" if u["spin"] == "ccw" else "ccw"])
    v = load_vehicle(write_vehicle(tmp_path, doc, {"coax": square_law_coaxial(K, Q)}))
    p = operating_point(v, 15.0)
    weight = 2.0 * G0
    for u in p.units:
        du, dl = u.duty
        assert K * (du ** 2 + 0.8 * dl ** 2) == pytest.approx(weight / 4, rel=1e-5)
        assert Q * (du ** 2 - dl ** 2) == pytest.approx(u.net_torque_nm, abs=1e-6)
        # net torque range at hover thrust T: upper alone gives Q T / K, lower alone -Q T/(0.8 K)
        lo, hi = u.torque_range_nm
        assert hi == pytest.approx(Q * (weight / 4) / K, rel=1e-6)
        assert lo == pytest.approx(-Q * (weight / 4) / (0.8 * K), rel=1e-6)
    # yaw authority: two same-spin units at +range, the others at -range (all at hover)
    t = weight / 4
    assert p.authority_nm["yaw"][1] == pytest.approx(2 * Q * t / K + 2 * Q * t / (0.8 * K),
                                                     rel=1e-5)


def test_bundled_summaries_are_plausible():
    falcon = summarize(load_vehicle("falcon-v5"))
    # "about 6 kg maximum thrust": between 5.5 and 7 kgf at full battery
    assert 5.5 * G0 < falcon.full.max_thrust_n < 7.0 * G0
    assert falcon.full.can_hover and falcon.empty.can_hover
    duties = np.array([u.duty for u in falcon.full.units])
    np.testing.assert_allclose(duties, np.broadcast_to(duties[0], duties.shape), rtol=1e-6)
    kruk = summarize(load_vehicle("kruk"))
    assert kruk.full.can_hover and kruk.empty.can_hover
    assert 1.5 < kruk.empty.thrust_to_weight < kruk.full.thrust_to_weight < 3.0
    p = kruk.full
    thrust = np.array([u.thrust_n for u in p.units])
    q = np.array([u.net_torque_nm for u in p.units if u.kind == "coaxial"])
    np.testing.assert_allclose(p.effectiveness @ np.r_[thrust, q], [0, 0, 0, 7.9 * G0],
                               atol=1e-6)
    # asymmetric: pitch authority differs nose-up and nose-down
    lo, hi = p.authority_nm["pitch"]
    assert abs(abs(lo) - hi) > 0.05 * hi
    d = kruk.to_dict()
    assert d["battery_full"]["effectiveness"]["columns"][-2:] == ["front.torque_nm",
                                                                  "rear.torque_nm"]
