"""PX4 allocation against hand-computed references.

PX4's definitions (ActuatorEffectivenessRotors, ControlAllocationPseudoInverse), written out:
rotor i with position p, unit axis a, CT c, KM k has effectiveness column
``[c (p x a) - c k a ; c a]`` (rows roll, pitch, yaw torque, thrust x, y, z). The mix is the
pseudo-inverse M = B⁺; roll and pitch columns share the scale
``max_j sqrt(|M_j|² / (nnz_j / 2))`` (nnz: entries above 1e-3), yaw is scaled by
``max(M[:, 2])`` and thrust by the mean magnitude of the non-zero entries.

For a vertical axis a = (0, 0, -1): roll = -c y, pitch = c x, yaw = c k, thrust z = -c.
A quad X of arm L (|x| = |y| = L) has orthogonal rows, so column j of M is row j over its
squared norm: roll entries -y/(4 c L²), norm² 1/(4 c² L²), scale sqrt(1/(8 c² L²)); the
normalised roll entry is therefore -sign(y) √2/2, pitch sign(x) √2/2, yaw sign(k), thrust -1.
The coaxial X8 (equal CT above and below) is the same with 8 rotors: again ±√2/2, ±1, -1.
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.firmware import command_to_thrust, px4_allocation, rotor_params, thrust_to_command

H = np.sqrt(2) / 2
K, Q, WAKE, ARM = 10.0, 0.2, 0.8, 0.2  # the square-law units of conftest.py


def params_of(xs, ys, kms, ct=6.5):
    p = {"CA_ROTOR_COUNT": len(xs)}
    for i, (x, y, km) in enumerate(zip(xs, ys, kms)):
        p.update({f"CA_ROTOR{i}_PX": x, f"CA_ROTOR{i}_PY": y, f"CA_ROTOR{i}_KM": km,
                  f"CA_ROTOR{i}_CT": ct})
    return p


def test_quad_x_normalised_mix_by_hand():
    xs, ys, kms = [1, -1, 1, -1], [1, -1, -1, 1], [0.05, 0.05, -0.05, -0.05]
    a = px4_allocation(params_of(np.multiply(xs, 0.25), np.multiply(ys, 0.25), kms))
    expect = np.column_stack([-np.sign(ys) * H, np.sign(xs) * H, np.sign(kms),
                              np.zeros(4), np.zeros(4), -np.ones(4)])
    np.testing.assert_allclose(a.mix, expect, atol=1e-12)
    c, L = 6.5, 0.25
    np.testing.assert_allclose(a.scale[:3], [1 / (2 * np.sqrt(2) * c * L),
                                             1 / (2 * np.sqrt(2) * c * L),
                                             1 / (4 * c * 0.05)], rtol=1e-12)
    np.testing.assert_allclose(a.scale[3:], 1 / (4 * c), rtol=1e-12)


def test_coaxial_x8_normalised_mix_by_hand():
    xs = [1, -1, 1, -1] * 2
    ys = [1, -1, -1, 1] * 2
    kms = [0.05, 0.05, -0.05, -0.05, -0.05, -0.05, 0.05, 0.05]
    a = px4_allocation(params_of(np.multiply(xs, 0.2), np.multiply(ys, 0.2), kms))
    expect = np.column_stack([-np.sign(ys) * H, np.sign(xs) * H, np.sign(kms),
                              np.zeros(8), np.zeros(8), -np.ones(8)])
    np.testing.assert_allclose(a.mix, expect, atol=1e-12)


def test_rotor_params_of_square_law_units(quad, x8):
    p = rotor_params(quad)
    assert p["CA_ROTOR_COUNT"] == 4
    for i, (x, y, km_sign) in enumerate([(ARM, ARM, 1), (-ARM, -ARM, 1), (ARM, -ARM, -1),
                                         (-ARM, ARM, -1)]):
        assert (p[f"CA_ROTOR{i}_PX"] == pytest.approx(x)
                and p[f"CA_ROTOR{i}_PY"] == pytest.approx(y))
        assert p[f"CA_ROTOR{i}_AZ"] == -1.0
        assert p[f"CA_ROTOR{i}_CT"] == pytest.approx(K)           # T = 10 u²
        assert p[f"CA_ROTOR{i}_KM"] == pytest.approx(km_sign * Q / K)  # ccw positive
    p8 = rotor_params(x8)
    assert p8["CA_ROTOR_COUNT"] == 8
    for i in range(4):  # upper i, lower i + 4 at the same place
        up, lo = f"CA_ROTOR{i}_", f"CA_ROTOR{i + 4}_"
        assert p8[up + "PX"] == p8[lo + "PX"] and p8[up + "PY"] == p8[lo + "PY"]
        assert p8[up + "CT"] == pytest.approx(K) and p8[lo + "CT"] == pytest.approx(WAKE * K)
        assert p8[up + "KM"] == pytest.approx(-p8[lo + "KM"] * WAKE)  # Q/T: q/k vs q/(0.8 k)
        assert abs(p8[up + "KM"]) == pytest.approx(Q / K)


def test_x8_with_weaker_lower_rotors_still_decouples(x8):
    """With unequal CT the rows are no longer orthogonal: the mix must still give pure
    torques (B M = I on roll, pitch, yaw, thrust z before normalisation)."""
    a = px4_allocation(rotor_params(x8))
    rows = [0, 1, 2, 5]
    np.testing.assert_allclose((a.effectiveness @ a.mix_raw)[np.ix_(rows, rows)], np.eye(4),
                               atol=1e-9)
    assert a.scale[0] == a.scale[1]
    assert np.abs(a.mix[:, :3]).max() <= 1.5 and np.all(a.mix[:, 5] < 0)


def test_kruk_against_an_independent_computation():
    """Kruk's asymmetric layout: the matrices recomputed here from the definitions above."""
    p = rotor_params(load_vehicle("kruk"))
    n = p["CA_ROTOR_COUNT"]
    b = np.zeros((6, n))
    for i in range(n):
        def g(k, i=i):
            return p[f"CA_ROTOR{i}_{k}"]

        ax = np.array([g("AX"), g("AY"), g("AZ")])
        ax = ax / np.linalg.norm(ax)
        pos = np.array([g("PX"), g("PY"), g("PZ")])
        b[:3, i] = g("CT") * np.cross(pos, ax) - g("CT") * g("KM") * ax
        b[3:, i] = g("CT") * ax
    m = np.linalg.pinv(b)
    rp = [np.sqrt((m[:, j] ** 2).sum() / ((np.abs(m[:, j]) > 1e-3).sum() / 2)) for j in (0, 1)]
    scale = np.array([max(rp), max(rp), m[:, 2].max()] + [np.abs(m[:, 5]).mean()] * 3)
    expect = m / scale
    expect[np.abs(expect) < 1e-3] = 0
    a = px4_allocation(p)
    np.testing.assert_allclose(a.effectiveness, b, atol=1e-12)
    np.testing.assert_allclose(a.scale, scale, rtol=1e-12)
    np.testing.assert_allclose(a.mix, expect, atol=1e-12)
    # the coaxial units on the x axis (outputs 0, 1, 4, 5) take almost no roll
    assert np.abs(a.mix[[0, 1, 4, 5], 0]).max() < 0.05 < np.abs(a.mix[[2, 3, 6, 7], 0]).min()


def test_thrust_model_factor_round_trip():
    u = np.linspace(0, 1, 11)
    for f in (0.0, 0.3, 1.0):
        np.testing.assert_allclose(thrust_to_command(f, command_to_thrust(f, u)), u, atol=1e-12)
    assert command_to_thrust(0.5, 0.5) == pytest.approx(0.5 * 0.5 + 0.5 * 0.25)
    assert thrust_to_command(0.5, -0.2) == 0.0
