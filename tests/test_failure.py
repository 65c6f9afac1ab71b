"""Unit out (`rotortune vehicle failure`): each single-motor failure against hand-derivable
facts: a quadrotor that loses a motor cannot hold yaw but can hover spinning on the opposite
pair; a coaxial unit's survivor lifts what its model says alone; a motor dying in the
kernel takes its thrust away as the lever arm says, and the simulated failure in hover with
the gains that fly is reported."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.airframe.failure import failure_cases
from rotortune.airframe.vehicle import bundled_vehicle_path, load_vehicle
from rotortune.cli import app
from rotortune.core.units import G0

runner = CliRunner()


def quad(tmp_path, mass_kg: float):
    """An X quadrotor of Kruk's single units, arms 0.3 m, alternate spins."""
    src = bundled_vehicle_path("kruk").parent
    (tmp_path / "models").mkdir(parents=True)
    shutil.copy(src / "models" / "single.json", tmp_path / "models" / "single.json")
    units = []
    for k, (x, y, spin) in enumerate([(0.3, 0.3, "ccw"), (-0.3, -0.3, "ccw"),
                                      (0.3, -0.3, "cw"), (-0.3, 0.3, "cw")]):
        units.append(f"  - {{name: m{k}, kind: single, model: models/single.json, "
                     f"position_m: [{x}, {y}, 0.0], motors: [{k}], spin: {spin}}}")
    text = (f"name: quad\nmass_kg: {mass_kg}\n"
            "inertia_kgm2: {xx: 0.05, yy: 0.05, zz: 0.09}\n"
            "battery: {cells: 6, voltage_full_v: 25.2, voltage_empty_v: 21.0}\n"
            "units:\n" + "\n".join(units) + "\n")
    path = tmp_path / "quad.yaml"
    path.write_text(text, encoding="utf-8")
    return load_vehicle(path)


def test_a_quad_without_one_motor_cannot_hold_yaw_but_hovers_spinning(tmp_path):
    probe = quad(tmp_path / "probe", 1.0)
    t_max = float(probe.units[0].model.thrust(np.ones(1), 21.0)[0])  # one rotor, empty
    # two rotors lift 1.4 x the weight at empty battery: the opposite pair can carry it
    v = quad(tmp_path / "q", 2 * t_max / (1.4 * G0))
    cases = failure_cases(v)
    assert [c.motor for c in cases] == [0, 1, 2, 3]
    for c in cases:
        for p in (c.full, c.empty):
            assert not p.hover  # three rotors cannot balance roll, pitch and yaw at once
            assert p.hover_yawing  # the opposite rotor idles, the other pair lifts, it spins
            assert p.authority_nm["roll"] == (None, None)
    # too heavy for two rotors: not even spinning
    heavy = quad(tmp_path / "h", 2 * t_max / (0.9 * G0))
    assert not any(c.empty.hover_yawing for c in failure_cases(heavy))


def test_a_coaxial_survivor_lifts_what_its_model_gives_alone():
    kruk = load_vehicle("kruk")
    full = kruk.spec.battery.voltage_full_v
    front = next(u for u in kruk.units if u.name == "front")
    pair = float(front.model.thrust(np.ones((1, 2)), full)[0])
    nominal = sum(float(u.model.thrust(np.ones((1, u.model.n_motors)), full)[0])
                  for u in kruk.units)
    for case in failure_cases(kruk, unit="front"):
        alone = np.array([[0.0, 1.0]]) if case.rotor == "upper" else np.array([[1.0, 0.0]])
        survivor = float(front.model.thrust(alone, full)[0])
        assert 0.3 * pair < survivor < 0.8 * pair  # one rotor of a pair: less than the pair
        assert case.full.max_thrust_n == pytest.approx(nominal - pair + survivor, rel=1e-9)
        assert case.full.hover and case.empty.hover


def test_losing_a_side_unit_halves_the_roll_authority_towards_it():
    kruk = load_vehicle("kruk")
    (case,) = failure_cases(kruk, unit="front-right")
    nominal = 20.64
    neg, pos = case.full.authority_nm["roll"]
    # the lost unit sat on the right (y > 0): rolling right needs it less, left more
    assert abs(neg) < 0.6 * nominal and pos == pytest.approx(nominal, rel=0.01)


def test_cli_table_json_and_bad_options():
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert len(s["cases"]) == 8 and s["assumptions"]
    assert {"hover", "hover_yawing", "authority_nm", "thrust_to_weight"} <= set(
        s["cases"][0]["battery_empty"])
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "front", "--motor", "lower"])
    assert r.exit_code == 0 and "front" in r.stdout and "lower" in r.stdout
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "nose"])
    assert r.exit_code == 1 and "front-right" in r.stderr  # names the units
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "rear-left", "--motor",
                            "upper"])
    assert r.exit_code == 1 and "single" in r.stderr
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--motor", "middle"])
    assert r.exit_code == 2
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--gains", "nowhere.yaml"])
    assert r.exit_code == 1 and "nowhere.yaml" in r.stderr


def test_a_dead_motor_takes_its_thrust_away_as_its_lever_arm_says(tmp_path):
    """Open loop at the hover duties, no motor lag: from the failure on, motor 0's duty is 0,
    the others' are as given, and the body rolls and pitches at the dead unit's hover thrust
    times its arm over the inertia (no drag torque change to worry about: its yaw goes into
    r, not into p, q); before it, the run is the run without a failure, bit for bit."""
    from rotortune.airframe.effectiveness import operating_point
    from rotortune.airframe.vehicle import Controller
    from rotortune.dynamics.compile import SimOptions
    from rotortune.sim.run import simulate

    v = quad(tmp_path, 4.0)
    hover = operating_point(v, 25.2)
    d0 = np.array([h.duty[0] for h in hover.units])
    n, fail = 80, 40
    duty = np.tile(d0, (n, 1))
    opts = dict(noise=False, motor_lag=False, rotor_inertia=False)
    gains = Controller(structure="px4")  # bypassed by the open-loop duties
    bare = simulate(v, "roll-step", gains, plant="full", duty=duty, duration_s=n / 400,
                    options=SimOptions(**opts))
    tr = simulate(v, "roll-step", gains, plant="full", duty=duty, duration_s=n / 400,
                  options=SimOptions(**opts, motor_failure=(0, fail / 400)))
    np.testing.assert_array_equal(tr.true["roll_rate_rad_s"][:fail + 1],
                                  bare.true["roll_rate_rad_s"][:fail + 1])
    assert np.all(tr.duty[fail:, 0] == 0.0) and np.all(tr.duty[:fail, 0] == d0[0])
    np.testing.assert_array_equal(tr.duty[:, 1:], duty[:, 1:])
    # the dead unit's thrust at (0.3, 0.3) FRD, upwards, gave L = -T y, M = +T x; without
    # it the others leave +T y, -T x: the front-right corner drops
    thrust = hover.units[0].thrust_n
    k = fail + 20
    dt = 1 / 400
    p_dot = (tr.true["roll_rate_rad_s"][k + 1] - tr.true["roll_rate_rad_s"][k]) / dt
    q_dot = (tr.true["pitch_rate_rad_s"][k + 1] - tr.true["pitch_rate_rad_s"][k]) / dt
    assert p_dot == pytest.approx(thrust * 0.3 / 0.05, rel=0.02)    # rolls right, towards it
    assert q_dot == pytest.approx(-thrust * 0.3 / 0.05, rel=0.02)   # and pitches nose down
    assert abs(bare.true["roll_rate_rad_s"][k]) < 1e-6


def test_the_failure_simulated_in_hover_is_in_the_report_and_the_json(tmp_path):
    from rotortune.airframe.vehicle import Controller
    from rotortune.report.failure_summary import failure_section
    from rotortune.sim.failure import failure_report

    falcon = load_vehicle("falcon-v5")
    s = failure_report(falcon, Controller(structure="px4"))
    for c in s["cases"]:  # PX4's stock gains hold Falcon V5 upright and level on any one out
        for battery in ("full", "empty"):
            r = c["simulation"][battery]
            assert r["upright"] and r["level_at_end"], (c["motor"], battery, r)
            assert r["max_tilt_deg"] < 15 and abs(r["yaw_rate_end_deg_s"]) < 5
            # survived only under 3 m lost and 0.5 m/s of descent at the end, and stable
            assert r["survives"] is (r["height_lost_m"] < 3.0 and r["descent_end_m_s"] < 0.5
                                     and r["status"] == "stable"), (c["motor"], battery, r)
    # but it survives only losing a lower rotor (under 0.5 m lost): an upper one at empty
    # battery loses over 20 m
    assert [c["motor"] for c in s["cases"] if all(r["survives"] for r in
                                                  c["simulation"].values())] == [4, 5, 6, 7]
    assert all(c["simulation"]["empty"]["height_lost_m"] > 20.0 for c in s["cases"][:4])
    kruk = load_vehicle("kruk")
    s = failure_report(kruk, Controller(structure="ardupilot"), unit="front-right")
    r = s["cases"][0]["simulation"]["full"]
    assert not r["upright"] and r["max_tilt_deg"] > 30  # ArduPilot's stock gains: it tips
    table = failure_section(s).blocks[3]
    assert table.title.startswith("The failure simulated in hover with the gains of")
    assert [c.plain() for c in table.rows[0]][:6] == ["2", "front-right", "-", "full", "NO",
                                                      "NO"]  # survives, upright
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "front-right", "--json"])
    assert r.exit_code == 0, r.output
    sim = json.loads(r.stdout)["cases"][0]["simulation"]
    assert set(sim) == {"full", "empty"} and sim["full"]["battery"] == "full"
    assert {"upright", "level_at_end", "max_tilt_deg", "yaw_turned_deg", "survives",
            "reasons", "descent_end_m_s"} <= set(sim["full"])
    # the vehicle file's cascade gains leave it tilted: cases[i].simulation.<battery>.survives
    assert sim["full"]["survives"] is False and sim["full"]["reasons"][0].startswith(
        "not level again: tilted")


def test_a_failure_json_beside_other_runs_gets_its_report_section(tmp_path):
    """`rotortune vehicle failure --json > failure.json` in a runs folder: the report shows
    its tables (the static cases and the simulated ones)."""
    from rotortune.report.html import build_report

    r = runner.invoke(app, ["vehicle", "failure", "falcon-v5", "--unit", "front-right",
                            "--json"])
    assert r.exit_code == 0, r.output
    (tmp_path / "failure.json").write_text(r.stdout, encoding="utf-8")
    html = build_report(tmp_path).read_text(encoding="utf-8")
    part = html[html.index('<section id="failure">'):]
    part = part[:part.index("</section>")]
    assert "One motor out" in part and "front-right" in part
    assert "The failure simulated in hover with the vehicle file" in part
    assert part.count("<tr>") >= 1 + 2 + 1 + 4  # headers and rows of both tables


# ------------------------------------------------------------------ survival: the rule itself
def _outcome(t, alt, **over):
    """A `hover_failure` outcome upright, level and stable, with the height numbers of the
    altitude trace `alt` (failure at 1 s)."""
    from rotortune.sim.failure import height_outcome

    lost, descent = height_outcome(t, alt, 1.0)
    return {"upright": True, "level_at_end": True, "status": "stable", "max_tilt_deg": 12.0,
            "end_tilt_deg": 1.0, "height_lost_m": lost, "descent_end_m_s": descent, **over}


def test_survival_bounds_height_lost_and_descent_on_a_constructed_trajectory():
    """By hand: a drop of h metres between 1 s and 2 s then a hold loses h and ends at rest;
    a 1 m drop then a steady sink of w m/s over the last 2 s loses 1 + 2 w and ends at w."""
    from rotortune.sim.failure import survival

    t = np.arange(0, 2401) * 0.0025  # 0 to 6 s, as the kernel steps
    for h, survives in ((2.9, True), (3.1, False)):
        alt = -h * np.clip(t - 1.0, 0.0, 1.0)
        o = _outcome(t, alt)
        assert o["height_lost_m"] == pytest.approx(h, abs=1e-9)
        assert o["descent_end_m_s"] == pytest.approx(0.0, abs=1e-9)
        ok, why = survival(o)
        assert ok is survives
        assert why == ([] if survives else ["height lost 3.1 m (at most 3 m)"])
    for w, survives in ((0.4, True), (0.6, False)):
        alt = -np.clip(t - 1.0, 0.0, 1.0) - w * np.clip(t - 4.0, 0.0, None)
        o = _outcome(t, alt)
        assert o["height_lost_m"] == pytest.approx(1.0 + 2.0 * w, abs=1e-9)
        assert o["descent_end_m_s"] == pytest.approx(w, rel=1e-9)
        ok, why = survival(o)
        assert ok is survives
        assert why == ([] if survives else
                       ["descending at 0.6 m/s at the end (at most 0.5 m/s)"])
    # the bounds are the caller's, in SI units
    alt = -3.1 * np.clip(t - 1.0, 0.0, 1.0)
    assert survival(_outcome(t, alt), max_height_lost_m=3.2) == (True, [])
    assert survival(_outcome(t, alt, descent_end_m_s=0.3), max_descent_m_s=0.2)[1][1] == \
        "descending at 0.3 m/s at the end (at most 0.2 m/s)"
    # upright, level and stable are required too, each named
    _, why = survival(_outcome(t, 0.0 * t, upright=False, max_tilt_deg=41.0,
                               level_at_end=False, end_tilt_deg=9.0, status="oscillating",
                               run_reasons=["roll: sustained oscillation"]))
    assert why == ["tipped: tilted 41 deg (upright: below 30)",
                   "not level again: tilted 9 deg over the last second (level: below 5)",
                   "the run is oscillating (roll: sustained oscillation)"]


def test_failure_counts_count_only_survives():
    from rotortune.sim.failure import failure_counts

    def case(full, empty, lost=0.2):
        return {"simulation": {b: {"survives": s, "upright": True, "level_at_end": True,
                                   "height_lost_m": lost}
                               for b, s in (("full", full), ("empty", empty))}}

    report = {"cases": [case(True, True), case(True, False, 16.7), case(False, False, 26.4),
                        {"simulation": {b: {"upright": True, "level_at_end": True}
                                        for b in ("full", "empty")}}],  # written before
              "survival": {"max_height_lost_m": 3.0, "max_descent_m_s": 0.5}}
    assert failure_counts(report) == {"cases": 4, "survives": 1, "upright": 4,
                                      "level_at_end": 4, "max_height_lost_m": 3.0,
                                      "max_descent_m_s": 0.5}


# ------------------------------------------------- survival: Kruk on PX4's gains, motor 2 out
@pytest.fixture(scope="module")
def kruk_px4_front_right():
    """Kruk's front-right motor out in hover on PX4's stock gains, at both battery levels."""
    from rotortune.airframe.vehicle import Controller
    from rotortune.sim.failure import failure_report

    return failure_report(load_vehicle("kruk"), Controller(structure="px4"),
                          unit="front-right")


def test_a_kruk_motor_out_on_px4_gains_sinks_and_is_not_survived(kruk_px4_front_right):
    """The old criteria passed it (upright, level again at full battery); it loses over 20 m
    and is still sinking: not survived, and the reasons say so and name PX4's
    desaturation, which held the lift under the weight while no live motor ran at full."""
    (case,) = kruk_px4_front_right["cases"]
    full = case["simulation"]["full"]
    assert full["upright"] and full["level_at_end"]  # what was reported as survivable
    assert full["height_lost_m"] > 20.0 and full["descent_end_m_s"] > 5.0
    for battery in ("full", "empty"):
        r = case["simulation"][battery]
        assert r["survives"] is False
        assert r["reasons"][0].startswith(f"height lost {r['height_lost_m']:.1f} m")
        assert r["reasons"][1].startswith("descending at")
        mixer = r["mixer"]
        assert mixer["hovers"] and case[f"battery_{battery}"]["hover_yawing"]
        assert mixer["saturated_fraction"] > 0.9 and mixer["live_duty_max"] < 0.9
        assert mixer["mean_lift_n"] < 0.85 * mixer["weight_n"]
        assert mixer["weight_n"] == pytest.approx(load_vehicle("kruk").mass_kg * G0)
        assert mixer["takes_collective"]
        assert r["reasons"][-1].startswith("PX4's mixer desaturation")
        assert "took the collective" in r["reasons"][-1]
    assert kruk_px4_front_right["survival"] == {"max_height_lost_m": 3.0,
                                                "max_descent_m_s": 0.5}


def test_the_table_the_report_and_the_demo_count_survives(kruk_px4_front_right, tmp_path):
    from rotortune.report.failure_summary import failure_section
    from rotortune.report.html import build_report

    sec = failure_section(kruk_px4_front_right)
    line = sec.blocks[2].plain()
    assert line.startswith("Simulated: survives at both battery levels in 0 of 1 (upright, "
                           "level again, less than 3 m lost, descending slower than "
                           "0.5 m/s at the end, the run stable)")
    table = sec.blocks[3]
    head = [c if isinstance(c, str) else c.name for c in table.columns]
    k = head.index("survives")
    assert [row[k].plain() for row in table.rows] == ["NO", "NO"]
    why = sec.blocks[4]
    assert why.title == "Not survived, and why" and len(why.items) == 2
    assert why.items[0].startswith("motor 2 (front-right), full battery: height lost")
    (tmp_path / "failure.json").write_text(json.dumps(kruk_px4_front_right),
                                           encoding="utf-8")
    html = build_report(tmp_path).read_text(encoding="utf-8")
    part = html[html.index('<section id="failure">'):]
    part = part[:part.index("</section>")]
    assert "survives at both battery levels in 0 of 1" in part
    assert "PX4&#x27;s mixer desaturation" in part or "PX4's mixer desaturation" in part


def test_the_cli_passes_the_bounds_and_prints_the_count():
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "rear", "--motor", "lower",
                            "--max-height-lost-m", "0.1", "--max-descent-m-s", "0.2", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["survival"] == {"max_height_lost_m": 0.1, "max_descent_m_s": 0.2}
    full = s["cases"][0]["simulation"]["full"]
    assert full["height_lost_m"] > 0.1 and full["survives"] is False
    assert f"height lost {full['height_lost_m']:.1f} m (at most 0.1 m)" in full["reasons"]
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--unit", "rear", "--motor", "lower"])
    assert r.exit_code == 0, r.output
    text = " ".join(r.stdout.split())
    assert "Simulated: survives at both battery levels in 0 of 1 (upright, level again, less " \
           "than 3 m lost" in text and "Not survived, and why" in text
    r = runner.invoke(app, ["vehicle", "failure", "kruk", "--max-height-lost-m", "-1"])
    assert r.exit_code == 2
