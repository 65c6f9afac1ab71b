"""A coaxial pair's rotors in the firmware allocation as they act at hover, and the
cross-coupling each firmware mix leaves on the real vehicle (issue 11, "Coaxial upper and
lower rotors in the firmware allocation")."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.control.structures import output_coupling
from rotortune.core.units import G0
from rotortune.dynamics.compile import compile_vehicle, gains_vector
from rotortune.export import mix_coupling
from rotortune.firmware.px4 import rotor_params
from rotortune.firmware.rotors import reference_voltage


def test_each_coaxial_rotors_ct_is_its_effectiveness_at_hover():
    kruk = load_vehicle("kruk")
    v = reference_voltage(kruk)
    front = next(u for u in kruk.units if u.name == "front")
    m = front.model
    # the pair's hover commands, by bisection on the model (independent of the inverse): PX4's
    # outputs range from each motor's idle duty (PWM_MAIN_MINn), duty = idle + (1 - idle) c
    t_max = [float(u.model.thrust(np.ones((1, u.model.n_motors)), v)[0]) for u in kruk.units]
    share = kruk.mass_kg * G0 * t_max[0] / sum(t_max)

    def slopes(iu, il):
        """Thrust per unit of each rotor's command at the equal commands that hover."""
        lo, hi = 0.0, 1.0
        for _ in range(60):
            c = 0.5 * (lo + hi)
            du, dl = iu + (1 - iu) * c, il + (1 - il) * c
            lo, hi = (c, hi) if float(m.thrust(np.array([[du, dl]]), v)[0]) < share else (lo, c)
        e = 1e-4
        return ((1 - iu) * (m.thrust(np.array([[du + e, dl]]), v)[0]
                            - m.thrust(np.array([[du - e, dl]]), v)[0]),
                (1 - il) * (m.thrust(np.array([[du, dl + e]]), v)[0]
                            - m.thrust(np.array([[du, dl - e]]), v)[0]))

    p = rotor_params(kruk)
    upper, lower = front.spec.motors
    slope_u, slope_l = slopes(*kruk.idle_duty[[upper, lower]])
    ct_u, ct_l = p[f"CA_ROTOR{upper}_CT"], p[f"CA_ROTOR{lower}_CT"]
    assert ct_u / ct_l == pytest.approx(slope_u / slope_l, rel=2e-3)
    assert ct_u / ct_l > 1.05  # the lower rotor in the upper's wake is the weaker one
    # the pair's full thrust, as much smaller as its commands from idle reach less than
    # duties from zero would (idle 0: the pair's full thrust exactly)
    per_duty = sum(slopes(0.0, 0.0))
    full = float(m.thrust(np.ones((1, 2)), v)[0])
    assert ct_u + ct_l == pytest.approx(full * (slope_u + slope_l) / per_duty, rel=2e-3)


@pytest.mark.parametrize("structure", ["px4", "ardupilot"])
def test_the_yaw_command_barely_pitches_kruk_any_more(structure):
    kruk = load_vehicle("kruk")
    g = gains_vector(Controller(structure=structure), kruk)
    m = output_coupling(compile_vehicle(kruk), g, reference_voltage(kruk))
    yaw, pitch, roll = m[2, 2], m[1, 2], m[0, 2]
    # with a pair's CT split by full-duty contributions (nearly equal) this path made 42 % of
    # the yaw torque as pitch on Kruk (-1.32 of 3.14 N·m for PX4, -0.68 of 1.61 for
    # ArduPilot); with each rotor's effectiveness at hover about 10 %:
    assert abs(pitch) < 0.15 * abs(yaw) and abs(roll) < 0.05 * abs(yaw)
    notes = mix_coupling(kruk, structure, {})
    assert len(notes) == 1 and notes[0].startswith("yaw command:") and "of pitch" in notes[0]


def test_a_symmetric_vehicle_has_no_coupling():
    for structure in ("px4", "ardupilot"):
        assert mix_coupling(load_vehicle("falcon-v5"), structure, {}) == []
