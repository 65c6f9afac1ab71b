"""Hand-made vehicles for the firmware tests: a quad X and a coaxial X8 of square-law units."""
from __future__ import annotations

import copy

import pytest

from cases import quad_x_doc, square_law_coaxial, square_law_single, write_vehicle
from rotortune.airframe.vehicle import load_vehicle

K, Q, WAKE, ARM = 10.0, 0.2, 0.8, 0.2


@pytest.fixture(scope="module")
def quad(tmp_path_factory):
    """Quad X, arms (±0.2, ±0.2), PX4 motor order and spins, thrust 10 d², torque 0.2 d²."""
    folder = tmp_path_factory.mktemp("quad")
    return load_vehicle(write_vehicle(folder, quad_x_doc(ARM),
                                      {"single": square_law_single(K, Q)}))


@pytest.fixture(scope="module")
def x8(tmp_path_factory):
    """Coaxial X8 like Falcon V5's layout: 4 units of thrust 10 (du² + 0.8 dl²), torque 0.2
    (du² - dl²); upper rotors on outputs 0-3 in PX4 quad-X order, lower on 4-7."""
    folder = tmp_path_factory.mktemp("x8")
    doc = copy.deepcopy(quad_x_doc(ARM))
    for i, u in enumerate(doc["units"]):
        lower = "cw" if u["spin"] == "ccw" else "ccw"
        u.update(kind="coaxial", model="models/coaxial.json", motors=[i, i + 4],
                 spin=[u["spin"], lower])
    return load_vehicle(write_vehicle(folder, doc, {"coaxial": square_law_coaxial(K, Q, WAKE)}))
