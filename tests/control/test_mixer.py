"""The mixer reproduces the demanded wrench when not saturated and degrades as specified.

The wrench of the mixer's duties is computed independently: every unit's thrust and torque
from its model's numpy evaluation at those duties, summed with the real geometry.
"""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.effectiveness import summarize
from rotortune.airframe.vehicle import load_vehicle
from rotortune.control.mixer import mix_for
from rotortune.core.units import G0
from rotortune.dynamics.compile import compile_vehicle


@pytest.fixture(scope="module", params=["kruk", "falcon-v5"])
def vehicle(request):
    v = load_vehicle(request.param)
    return v, compile_vehicle(v), summarize(v)


def wrench(vehicle, duty, voltage):
    """[L, M, N, T] of the units at the motors' duties (T: collective thrust, up)."""
    out = np.zeros(4)
    for u in vehicle.units:
        d = duty[list(u.spec.motors)]
        d = d if u.kind == "coaxial" else d[0]
        t, q = u.model.thrust(d, voltage)[0], u.model.torque(d, voltage)[0]
        out[:3] += t * np.cross(u.arm_m, u.axis) + u.spin_sign[0] * q * u.axis
        out[3] += -t * u.axis[2]
    return out


def test_reproduces_the_demand_when_not_saturated(vehicle):
    v, cv, summary = vehicle
    weight = v.mass_kg * G0
    rng = np.random.default_rng(0)
    volts = (v.spec.battery.voltage_full_v, v.spec.battery.voltage_empty_v)
    for voltage, point in zip(volts, (summary.full, summary.empty)):
        auth = np.array([min(abs(a) for a in point.authority_nm[k])
                         for k in ("roll", "pitch", "yaw")])
        for _ in range(20):
            demand = np.r_[rng.uniform(-0.2, 0.2, 3) * auth, weight * rng.uniform(0.95, 1.05)]
            duty, _, sat = mix_for(cv, demand, voltage)
            assert not sat
            got = wrench(v, duty, voltage)
            # roll, pitch, thrust through the exact geometry; table interpolation only
            np.testing.assert_allclose(got[[0, 1]], demand[[0, 1]], atol=1e-3 * auth[:2].max())
            assert got[3] == pytest.approx(demand[3], rel=1e-3)
            # yaw: single units' reaction torque is linearised at hover in the matrix
            assert got[2] == pytest.approx(demand[2], abs=5e-3 * auth[2])


def test_hover_demand_gives_the_hover_duties(vehicle):
    v, cv, summary = vehicle
    p = summary.full
    duty, _, sat = mix_for(cv, [0, 0, 0, v.mass_kg * G0], v.spec.battery.voltage_full_v)
    assert not sat
    for u, h in zip(v.units, p.units):
        np.testing.assert_allclose(duty[list(u.spec.motors)], h.duty, atol=2e-3)


def test_collective_gives_way_before_attitude(vehicle):
    v, cv, summary = vehicle
    voltage = v.spec.battery.voltage_full_v
    roll = 0.3 * summary.full.authority_nm["roll"][1]
    demand = np.array([roll, 0, 0, 0.97 * summary.full.max_thrust_n])  # too much thrust
    duty, act, sat = mix_for(cv, demand, voltage)
    assert sat
    got = wrench(v, duty, voltage)
    assert got[0] == pytest.approx(roll, rel=0.02)           # attitude kept in full
    assert got[3] < demand[3]                                # collective reduced
    thrust = act[:len(v.units)]
    assert thrust.min() >= 0 and np.any(np.isclose(thrust, [summary.full.units[j].max_thrust_n
                                                            for j in range(len(v.units))],
                                                   rtol=1e-3))


def test_attitude_scaled_keeping_its_direction(vehicle):
    v, cv, summary = vehicle
    voltage = v.spec.battery.voltage_full_v
    auth = summary.full.authority_nm
    demand = np.array([3 * auth["roll"][1], 2 * auth["pitch"][1], 0.0, v.mass_kg * G0])
    duty, act, sat = mix_for(cv, demand, voltage)
    assert sat and np.all((duty >= 0) & (duty <= 1))
    got = wrench(v, duty, voltage)
    assert 0 < got[0] < demand[0] and 0 < got[1] < demand[1]
    assert got[0] / got[1] == pytest.approx(demand[0] / demand[1], rel=0.05)


def test_ratio_split_holds_the_duty_ratio_and_yaws_differentially(tmp_path):
    import yaml

    from rotortune.pipeline.reference import reference_folder

    src = reference_folder("falcon-v5")
    doc = yaml.safe_load((src / "vehicle.yaml").read_text())
    for u in doc["units"]:
        u.update(split="ratio", lower_ratio=0.8, model=str(src / u["model"]))
    (tmp_path / "v.yaml").write_text(yaml.safe_dump(doc))
    v = load_vehicle(tmp_path / "v.yaml")
    cv = compile_vehicle(v)
    voltage = v.spec.battery.voltage_full_v
    weight = v.mass_kg * G0
    duty, _, sat = mix_for(cv, [0, 0, 0, weight], voltage)
    assert not sat
    for u in v.units:
        up, low = duty[list(u.spec.motors)]
        assert low / up == pytest.approx(0.8, rel=5e-3)
    got = wrench(v, duty, voltage)
    assert got[3] == pytest.approx(weight, rel=1e-3) and abs(got[2]) < 1e-3  # symmetric X
    yaw = 0.1
    duty, _, sat = mix_for(cv, [0, 0, yaw, weight], voltage)
    assert not sat and wrench(v, duty, voltage)[2] == pytest.approx(yaw, rel=0.02)
