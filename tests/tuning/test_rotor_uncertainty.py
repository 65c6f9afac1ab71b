"""What the vehicle file estimates of its rotors is an uncertainty of the verdict.

References: the factor ranges multiplied by hand; the kernel's spin-up reaction with its
momentum scaled against the same vehicle with its rotor inertia scaled in the file (and
against conservation of angular momentum); the margins at a corner of scaled momentum
against the margins of a vehicle file whose rotors are that much lighter.
"""
from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from rotortune.airframe.rotor import KV_LOADED, estimate_inertia
from rotortune.airframe.vehicle import Controller, bundled_vehicle_path, load_vehicle
from rotortune.campaign.plants import PlantSamples, draw, sample_options
from rotortune.dynamics.compile import SimOptions, compile_vehicle, options_vector
from rotortune.dynamics.layout import O_ROTOR
from rotortune.sim.run import simulate
from rotortune.tuning.margins import corners, vehicle_margins
from rotortune.tuning.robust import Perturbation, perturb, robust_set, vehicle_robust_set

J_ROTOR, KV, IZZ, V_FULL = 2.0e-4, 900.0, 0.04, 16.8


def quad(tmp_path: Path, rotor: str) -> str:
    """Four clockwise rotors, no drag torque (tests/dynamics/test_rotor_inertia.py's quad)."""
    from rotortune.propulsion.model import ValidityBox
    from rotortune.propulsion.model_file import save_model
    from rotortune.propulsion.polynomial import PolynomialModel

    coef = {"thrust_n": np.array([[0.0], [0.0], [20.0]]), "torque_nm": np.zeros((3, 1)),
            "current_a": np.array([[0.0], [0.0], [30.0]])}
    save_model(PolynomialModel("single", ValidityBox((0.0, 13.0), (1.0, 17.0)), {}, (2, 0),
                               coef), tmp_path / "quad.json")
    units = [f"  - {{name: {n}, kind: single, model: quad.json, position_m: [{x * 0.2}, "
             f"{y * 0.2}, 0.0], motors: [{k}], spin: cw, idle_duty: 0.05, rotor: {rotor}}}"
             for k, (n, x, y) in enumerate((("fr", 1, 1), ("rl", -1, -1), ("fl", 1, -1),
                                            ("rr", -1, 1)))]
    path = tmp_path / "quad.yaml"
    path.write_text(f"name: quad\nmass_kg: 2.0\ninertia_kgm2: {{xx: 0.02, yy: 0.025, zz: {IZZ}}}"
                    f"\nbattery: {{cells: 4, voltage_full_v: {V_FULL}, voltage_empty_v: 14.0}}"
                    "\nunits:\n" + "\n".join(units) + "\n")
    return str(path)


def test_the_ranges_are_the_product_of_what_is_estimated(tmp_path):
    measured = load_vehicle(quad(tmp_path, f"{{inertia_kg_m2: {J_ROTOR}, kv_rpm_per_v: {KV}}}"))
    assert measured.rotor_momentum_range == pytest.approx((0.85 * 0.85, 1.15 * 1.15))
    cad = load_vehicle(quad(tmp_path, f"{{inertia_kg_m2: {J_ROTOR}, inertia_measured: false, "
                                      f"kv_rpm_per_v: {KV}}}"))
    assert cad.rotor_momentum_range == pytest.approx((0.4 * 0.85, 1.0 * 1.15))
    # Kruk: inertia estimated from propeller and bell, speed fitted to the bench's sensor
    # (+-5 %), the coaxial lower rotors' speed assumed as the upper's (+-10 %)
    kruk = load_vehicle("kruk")
    assert kruk.rotor_momentum_range == pytest.approx((0.4 * 0.95 * 0.9, 1.0 * 1.05 * 1.1))
    assert {s for u in kruk.units for s in u.rotors.inertia_source} == {"estimated"}
    assert any("x0.342-1.16 in the robust set" in n for n in kruk.rotor_notes)


def test_the_kernel_scales_the_rotors_momentum(tmp_path):
    # spinning four clockwise rotors up from duty 0.4 to 0.6 yaws the body by conservation of
    # angular momentum, I_zz r = -4 J (omega_2 - omega_1); at half the momentum, by half
    v = load_vehicle(quad(tmp_path, f"{{inertia_kg_m2: {J_ROTOR}, kv_rpm_per_v: {KV}}}"))
    (tmp_path / "half").mkdir()
    shutil.copy(tmp_path / "quad.json", tmp_path / "half")
    half = load_vehicle(quad(tmp_path / "half", f"{{inertia_kg_m2: {J_ROTOR / 2}, "
                                                f"kv_rpm_per_v: {KV}}}"))
    duty = np.full((400, 4), 0.4)
    duty[100:] = 0.6
    omega = [KV_LOADED * KV * 2 * math.pi / 60 * d * V_FULL for d in (0.4, 0.6)]
    runs = {}
    for name, veh, scale in (("scaled", v, 0.5), ("file", half, 1.0)):
        tr = simulate(veh, "yaw-step", Controller(structure="px4"), plant="full", duty=duty,
                      duration_s=1.0, options=SimOptions(noise=False, rotor_scale=scale))
        runs[name] = tr.true["yaw_rate_rad_s"]
    expected = -4 * 0.5 * J_ROTOR * (omega[1] - omega[0]) / IZZ
    assert runs["scaled"][-1] == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(runs["scaled"], runs["file"], rtol=0, atol=1e-12)


def test_the_robust_set_covers_the_rotors_range():
    kruk = load_vehicle("kruk")
    perts = vehicle_robust_set(kruk)
    by_name = {p.name: p for p in perts}
    assert by_name["rotors light"].rotor_scale == pytest.approx(0.342)
    assert by_name["rotors heavy"].rotor_scale == pytest.approx(1.155)
    yaw_corner = by_name["light rotors, sluggish"]  # what decides yaw: light rotors, slow motors
    assert (yaw_corner.rotor_scale, yaw_corner.lag_scale) == (pytest.approx(0.342), 1.5)
    assert len(corners(perts)) == len(corners(robust_set())) + 3 * 3
    # a vehicle without rotor inertia has nothing to vary
    assert len(robust_set(rotor=(1.0, 1.0))) == 10
    cv = compile_vehicle(kruk)
    o = options_vector(cv, "yaw", 400.0, 4.0, SimOptions(), None)
    assert o[O_ROTOR] == 1.0
    assert perturb(cv, o, by_name["rotors light"])[O_ROTOR] == pytest.approx(0.342)
    off = options_vector(cv, "yaw", 400.0, 4.0, SimOptions(rotor_inertia=False), None)
    assert perturb(cv, off, by_name["rotors light"])[O_ROTOR] == 0.0


def _kruk_with_rotor_inertia(tmp_path: Path, factor: float) -> Path:
    """A copy of Kruk whose rotors are given as `factor` x the estimate."""
    folder = tmp_path / f"kruk-{factor}"
    shutil.copytree(bundled_vehicle_path("kruk").parent, folder)
    path = folder / "vehicle.yaml"
    j = estimate_inertia(0.028, 0.381, 0.045, 0.028) * factor
    text = re.sub(r"rotor: &rotor \{[^}]*\}", f"rotor: &rotor {{inertia_kg_m2: {j!r}}}",
                  path.read_text(encoding="utf-8"))
    path.write_text(text, encoding="utf-8")
    assert load_vehicle(path).rotor_inertia[0] == pytest.approx(j)
    return path


def test_a_corner_of_lighter_rotors_is_the_vehicle_with_lighter_rotors(tmp_path):
    kruk = load_vehicle("kruk")
    half = load_vehicle(_kruk_with_rotor_inertia(tmp_path, 0.5))
    assert kruk.rotor_inertia[0] == pytest.approx(
        estimate_inertia(0.028, 0.381, 0.045, 0.028))  # the copy's rotors are the estimate's
    from rotortune.dynamics.compile import gains_vector

    g = gains_vector(Controller(structure="px4"), kruk)
    at_corner = vehicle_margins(kruk, g, ("yaw",), robust=[Perturbation("x", rotor_scale=0.5)])
    on_file = vehicle_margins(half, g, ("yaw",), robust=[Perturbation("x")])
    for a, b in zip(at_corner["yaw"], on_file["yaw"]):
        assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, abs=1e-9)
        assert a.gain_margin_db == pytest.approx(b.gain_margin_db, abs=1e-9)
    nominal = vehicle_margins(kruk, g, ("yaw",), robust=[Perturbation("x")])
    assert at_corner["yaw"][0].phase_margin_deg != pytest.approx(
        nominal["yaw"][0].phase_margin_deg, abs=0.1)  # the rotors do matter to yaw


def test_monte_carlo_draws_the_rotors_over_the_range():
    cv = compile_vehicle(load_vehicle("kruk"))
    s = draw(cv, seed=3, indices=range(400))
    assert s.rotor_scale.min() >= 0.342 and s.rotor_scale.max() <= 1.155
    assert s.rotor_scale.min() < 0.4 and s.rotor_scale.max() > 1.1  # spread over it
    assert sample_options(cv, s, 7).rotor_scale == pytest.approx(float(s.rotor_scale[7]))
    # a sample written before the rotors were drawn replays at the vehicle's momentum
    old = {k: v for k, v in s.sample(0).items() if k != "rotor_scale"}
    assert PlantSamples.from_dicts([old]).rotor_scale[0] == 1.0


def test_a_variation_can_fly_the_compute_delay():
    # a 'compute delay' variation is the nominal plant flown with the one-sample delay: its
    # margins are those of a run whose options have the delay on, and it costs phase
    from rotortune.dynamics.compile import gains_vector
    from rotortune.dynamics.layout import O_DELAY

    kruk = load_vehicle("kruk")
    g = gains_vector(Controller(structure="px4"), kruk)
    delayed = Perturbation("compute delay", compute_delay=True)
    at_corner = vehicle_margins(kruk, g, ("roll",), robust=[delayed])["roll"]
    with_option = vehicle_margins(kruk, g, ("roll",), robust=[Perturbation("x")],
                                  options=SimOptions(compute_delay=True))["roll"]
    plain = vehicle_margins(kruk, g, ("roll",), robust=[Perturbation("x")])["roll"]
    for a, b in zip(at_corner, with_option):
        assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, abs=1e-9)
        assert a.delay_margin_s == pytest.approx(b.delay_margin_s, abs=1e-12)
    # one control period (2.5 ms at 400 Hz) less delay margin for the inner loop
    assert plain[0].delay_margin_s - at_corner[0].delay_margin_s == pytest.approx(0.0025,
                                                                                  rel=0.02)
    cv = compile_vehicle(kruk)
    o = options_vector(cv, "roll", 400.0, 4.0, SimOptions(), None)
    assert o[O_DELAY] == 0.0 and perturb(cv, o, delayed)[O_DELAY] == 1.0
    # a mixed set is margined in one batch per run kind, in the set's order
    both = vehicle_margins(kruk, g, ("roll",), robust=[Perturbation("x"), delayed])["roll"]
    assert both[0].delay_margin_s == pytest.approx(at_corner[0].delay_margin_s, abs=1e-12)
