"""The rotors' angular momentum in the kernel, against hand-derived cases and scipy.

A quad X whose four rotors all turn clockwise (seen from above: angular velocity along +z,
FRD), drag torque zero, rotor inertia and kv given in the vehicle file, so the rotor speed is
``0.85 kv d V`` exactly. Spinning every rotor up by the same amount makes no thrust torque;
the body's yaw rate must then follow from conservation of angular momentum alone:
``I_zz r = -4 J (omega_2 - omega_1)``. With the rotors spinning at a constant speed, the
body's rates must follow Euler's equation with the rotors' momentum in the gyroscopic term,
``I w' = -w x (I w + h)``, as scipy's ODE solver integrates it.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rotortune.airframe.rotor import KV_LOADED, estimate_inertia
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import SimOptions
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.model_file import save_model
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.sim.run import simulate

J_ROTOR, KV = 2.0e-4, 900.0        # kg·m², rpm/V
IZZ, IXX, IYY = 0.04, 0.02, 0.025  # kg·m²
V_FULL = 16.8
OPEN_LOOP = Controller(structure="px4")  # any gains: open-loop duties bypass them


def quad(tmp_path, rotor: str = f"{{inertia_kg_m2: {J_ROTOR}, kv_rpm_per_v: {KV}}}",
         spins=("cw", "cw", "cw", "cw")) -> str:
    coef = {"thrust_n": np.array([[0.0], [0.0], [20.0]]),   # T = 20 d², no drag torque
            "torque_nm": np.zeros((3, 1)), "current_a": np.array([[0.0], [0.0], [30.0]])}
    model = PolynomialModel("single", ValidityBox((0.0, 13.0), (1.0, 17.0)), {}, (2, 0), coef)
    save_model(model, tmp_path / "quad.json")
    units = []
    for (name, x, y), spin in zip((("fr", 1, 1), ("rl", -1, -1), ("fl", 1, -1), ("rr", -1, 1)),
                                  spins):
        units.append(f"  - {{name: {name}, kind: single, model: quad.json, "
                     f"position_m: [{x * 0.2}, {y * 0.2}, 0.0], motors: [{len(units)}], "
                     f"spin: {spin}, idle_duty: 0.05" + (f", rotor: {rotor}" if rotor else "")
                     + "}")
    path = tmp_path / "quad.yaml"
    path.write_text(f"name: quad\nmass_kg: 2.0\ninertia_kgm2: {{xx: {IXX}, yy: {IYY}, "
                    f"zz: {IZZ}}}\nbattery: {{cells: 4, voltage_full_v: {V_FULL}, "
                    "voltage_empty_v: 14.0}\nunits:\n" + "\n".join(units) + "\n")
    return str(path)


def omega(duty: float) -> float:
    """The rotor speed the file's kv gives, rad/s."""
    return KV_LOADED * KV * 2 * math.pi / 60 * duty * V_FULL


@pytest.mark.parametrize("plant", ["axis", "full"])
def test_spinning_the_rotors_up_yaws_the_body_as_angular_momentum_says(tmp_path, plant):
    v = load_vehicle(quad(tmp_path))
    n = 400
    duty = np.full((n, 4), 0.4)
    duty[100:] = 0.6
    tr = simulate(v, "yaw-step", OPEN_LOOP, plant=plant, axis="yaw", duty=duty,
                  duration_s=n / 400, options=SimOptions(noise=False))
    r = tr.true["yaw_rate_rad_s"]
    expected = -4 * J_ROTOR * (omega(0.6) - omega(0.4)) / IZZ   # -5.38 rad/s
    assert expected == pytest.approx(-5.3834, abs=1e-4)  # 4 x 2e-4 x 269.2 / 0.04
    assert r[50] == pytest.approx(0.0, abs=1e-12)            # constant speed: no reaction
    assert r[-1] == pytest.approx(expected, rel=1e-9)
    if plant == "full":  # no thrust torque, no gyroscopic torque about a yaw-only rotation
        assert np.abs(tr.true["roll_rate_rad_s"]).max() < 1e-9
    # without the rotors' momentum the body does not turn at all
    off = simulate(v, "yaw-step", OPEN_LOOP, plant=plant, axis="yaw", duty=duty,
                   duration_s=n / 400, options=SimOptions(noise=False, rotor_inertia=False))
    assert np.abs(off.true["yaw_rate_rad_s"]).max() < 1e-12


def test_spinning_rotors_turn_a_rolling_body_as_scipy_integrates_euler(tmp_path):
    """Rotors at constant speed (h along +z), the body rolling and pitching: the gyroscopic
    torque -w x h precesses it; scipy's RK45 on the same equation is the reference."""
    v = load_vehicle(quad(tmp_path))
    n, d = 200, 0.5
    duty = np.full((n, 4), d)
    w0 = np.array([0.8, -0.3, 0.2])
    state0 = np.zeros(9)
    state0[0] = 1.0
    state0[4:7] = w0
    tr = simulate(v, "yaw-step", OPEN_LOOP, plant="full", duty=duty, duration_s=n / 400,
                  state0=state0, options=SimOptions(noise=False))
    inertia = np.diag([IXX, IYY, IZZ])
    h = np.array([0.0, 0.0, 4 * J_ROTOR * omega(d)])

    def euler(_, w):
        return np.linalg.solve(inertia, -np.cross(w, inertia @ w + h))

    t = tr.time
    ref = solve_ivp(euler, (0.0, t[-1]), w0, t_eval=t, rtol=1e-11, atol=1e-13).y.T
    got = np.column_stack([tr.true[f"{a}_rate_rad_s"] for a in ("roll", "pitch", "yaw")])
    np.testing.assert_allclose(got, ref, atol=1e-8)
    # the rotors' term is what moves it: without it, the rates differ by far more
    def bare(_, w):
        return np.linalg.solve(inertia, -np.cross(w, inertia @ w))

    no_rotor = solve_ivp(bare, (0.0, t[-1]), w0, t_eval=t, rtol=1e-11, atol=1e-13).y.T
    assert np.abs(no_rotor - ref).max() > 0.05


def test_the_rotor_section_estimates_and_refuses(tmp_path):
    v = load_vehicle(quad(tmp_path, "{propeller_mass_kg: 0.02, propeller_diameter_m: 0.3, "
                                    f"kv_rpm_per_v: {KV}}}"))
    assert v.rotor_inertia == pytest.approx([0.02 * 0.3 ** 2 / 12] * 4)
    assert estimate_inertia(0.02, 0.3) == pytest.approx(1.5e-4)
    assert "estimated" in v.rotor_notes[0] and "kv" in v.rotor_notes[0]
    bare = load_vehicle(quad(tmp_path, rotor=""))
    assert bare.rotor_inertia.tolist() == [0.0] * 4
    assert bare.rotor_notes[-1].startswith("warning: no rotor inertia for units fr, rl, fl, rr")
    # inertia but no speed: the model has no bench rpm fit and the file gives no kv
    with pytest.raises(InputError) as exc:
        load_vehicle(quad(tmp_path, "{inertia_kg_m2: 2.0e-4}"))
    assert exc.value.field == "units[0].rotor.kv_rpm_per_v" and "kv_rpm_per_v" in str(exc.value)
    assert exc.value.line == 6
    with pytest.raises(InputError) as exc:
        load_vehicle(quad(tmp_path, "{propeller_mass_kg: 0.02, kv_rpm_per_v: 900}"))
    assert "propeller_diameter_m" in str(exc.value) and exc.value.field == "units[0].rotor"
    with pytest.raises(InputError) as exc:
        load_vehicle(quad(tmp_path, "{inertia_kg_m2: -1.0, kv_rpm_per_v: 900}"))
    assert "units[0].rotor.inertia_kg_m2" in str(exc.value)


def test_the_bundled_vehicles_fly_their_rotors():
    """Kruk's rotors: estimated from the propeller and bell, speeds fitted to the bench rpm;
    their reaction gives the yaw loop authority the drag torque alone does not."""
    kruk = load_vehicle("kruk")
    assert kruk.rotor_inertia == pytest.approx([estimate_inertia(0.028, 0.381, 0.045, 0.028)]
                                               * 8)
    assert 1.7e-4 < kruk.rotor_inertia[0] < 5.1e-4  # the issue's own estimate 3.4e-4 +-50 %
    on = simulate(kruk, "yaw-step", seed=0)
    off = simulate(kruk, "yaw-step", seed=0, options=SimOptions(rotor_inertia=False))
    assert on.stable and off.stable
    assert on.ise("yaw") < 0.8 * off.ise("yaw")


def _kruk_with_measured_rotors(tmp_path):
    """Kruk with its rotors' estimated inertia given as if measured (+-15 %, not x0.4-1.0)."""
    import re
    import shutil

    from rotortune.airframe.vehicle import bundled_vehicle_path

    folder = tmp_path / "kruk"
    shutil.copytree(bundled_vehicle_path("kruk").parent, folder)
    path = folder / "vehicle.yaml"
    j = estimate_inertia(0.028, 0.381, 0.045, 0.028)
    path.write_text(re.sub(r"rotor: &rotor \{[^}]*\}", f"rotor: &rotor {{inertia_kg_m2: {j!r}}}",
                           path.read_text(encoding="utf-8")), encoding="utf-8")
    return load_vehicle(path)


@pytest.mark.slow  # a whole tuning (~10 s): make test runs it, test-fast does not
@pytest.mark.parametrize("rotors", ["measured", "estimated"])
def test_kruk_s_ardupilot_yaw_angle_loop_gets_its_margins_on_measured_rotors(tmp_path, rotors):
    """Without the rotors' momentum, ArduPilot's yaw angle loop on Kruk misses its margins
    at ATC_ANG_YAW_P's floor whatever the rate loop (test_firmware_tuning); their reaction
    makes the yaw plant fast enough for the merged tuning to meet them where the rotors'
    inertia is measured (+-15 %). With only the estimate (x0.4-1.0: light rotors, slow
    motors) the yaw plant can be too slow for the floor, and the verdict says so."""
    from rotortune.tuning.procedure import tune

    kruk = _kruk_with_measured_rotors(tmp_path) if rotors == "measured" else load_vehicle("kruk")
    r = tune(kruk, structure="ardupilot", stages="full", budget=1, seed=0,
             start=Controller(structure="ardupilot", params={}))
    yaw = r.margins["yaw"]
    assert r.controller.params["ATC_ANG_YAW_P"] >= 3.0 - 1e-9
    missed = [n for n in r.notes if n.startswith("yaw outer loop misses")]
    if rotors == "measured":
        assert yaw["inner"]["ok"] and yaw["outer"]["ok"], yaw
        assert not missed
    else:
        assert yaw["outer"]["corner"] == "light rotors, sluggish, empty battery"
        assert not yaw["outer"]["ok"] and yaw["outer"]["phase_margin_deg"] < 45.0
        assert len(missed) == 1 and "'light rotors, sluggish, empty battery'" in missed[0]
