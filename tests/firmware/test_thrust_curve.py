"""The global thrust-curve fit recovers a known factor from synthetic unit models."""
from __future__ import annotations

import numpy as np
import pytest

from cases import quad_x_doc, write_vehicle
from rotortune.airframe.vehicle import load_vehicle
from rotortune.firmware import fit_thrust_curve
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.polynomial import PolynomialModel

V_FULL = 16.8  # quad_x_doc's battery: 14.0-16.8 V


def curve_model(k: float, f: float, battery: bool) -> PolynomialModel:
    """thrust = k ((1-f) y + f y²), y = d (PX4's model) or d V / V_full (ArduPilot's)."""
    t = np.zeros((3, 3))
    if battery:
        t[1, 1], t[2, 2] = k * (1 - f) / V_FULL, k * f / V_FULL ** 2
    else:
        t[1, 0], t[2, 0] = k * (1 - f), k * f
    q = np.zeros((3, 3))
    q[2, 0] = 0.02 * k
    return PolynomialModel("single", ValidityBox((0.0, 10.0), (1.0, 30.0)), {}, (2, 2),
                           {"thrust_n": t, "torque_nm": q})


def vehicle(tmp_path, models: list[PolynomialModel]):
    doc = quad_x_doc()
    for i, u in enumerate(doc["units"]):
        u["model"] = f"models/m{i}.json"
    return load_vehicle(write_vehicle(tmp_path, doc, {f"m{i}": m for i, m in enumerate(models)}))


@pytest.mark.parametrize("firmware,battery", [("px4", False), ("ardupilot", True)])
def test_recovers_a_known_factor(tmp_path, firmware, battery):
    v = vehicle(tmp_path, [curve_model(12.0, 0.6, battery)] * 4)
    fit = fit_thrust_curve(v, firmware, spin_min=0.0, spin_max=1.0)
    assert fit.value == pytest.approx(0.6, abs=1e-9)
    assert max(u.max_n for u in fit.units) < 1e-9


def test_heterogeneous_units_report_their_error(tmp_path):
    v = vehicle(tmp_path, [curve_model(12.0, 0.3, False), curve_model(12.0, 0.3, False),
                           curve_model(12.0, 0.9, False), curve_model(12.0, 0.9, False)])
    fit = fit_thrust_curve(v, "px4")
    assert 0.3 < fit.value < 0.9 and fit.value == pytest.approx(0.6, abs=1e-9)
    assert [u.own_value for u in fit.units] == pytest.approx([0.3, 0.3, 0.9, 0.9], abs=1e-9)
    worst = max(u.max_pct for u in fit.units)
    # |0.3 (u² - u)| peaks at u = 0.5: 0.075 of full thrust
    assert worst == pytest.approx(7.5, rel=1e-3)
