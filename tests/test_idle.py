"""No rotor stops in flight: every motor keeps at least its idle duty (spin-min).

The idle comes from the vehicle file or from the ESC start threshold of the unit's bench data
plus a margin; the cascade's mixer, PX4's output range and ArduPilot's MOT_SPIN_MIN respect
it on every bundled scenario, the mixer gives way to it as a hand computation says, and the
exported parameter files carry it.
"""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml

from rotortune.airframe.vehicle import (
    IDLE_FALLBACK,
    IDLE_MARGIN,
    Controller,
    load_vehicle,
)
from rotortune.control.mixer import mix_for
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import compile_vehicle
from rotortune.pipeline.reference import reference_folder
from rotortune.propulsion.model import ValidityBox
from rotortune.propulsion.model_file import save_model
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.sim.run import simulate

VEHICLES = ("kruk", "falcon-v5")
SCENARIOS = ("roll-step", "pitch-doublet", "yaw-step", "climb-step", "full-manoeuvre")
STRUCTURES = ("vehicle file", "px4", "ardupilot")


@pytest.fixture(scope="module", params=VEHICLES)
def vehicle(request):
    return load_vehicle(request.param)


# ------------------------------------------------------------------ flights keep the idle
@pytest.mark.parametrize("structure", STRUCTURES)
def test_no_motor_below_its_idle_on_any_bundled_scenario(vehicle, structure):
    gains = None if structure == "vehicle file" else Controller(structure=structure)
    idle = vehicle.idle_duty
    assert np.all(idle > 0.1)  # the bundled vehicles' idles come from their bench data
    for scenario in SCENARIOS:
        tr = simulate(vehicle, scenario, gains, seed=0)
        assert tr.stable, (scenario, structure)
        low = tr.duty.min(axis=0)
        assert np.all(low >= idle), (scenario, structure, low.round(4).tolist())


def test_the_full_manoeuvre_that_stopped_rotors_now_idles_them():
    """Kruk's cascade on the full manoeuvre drove coaxial motors to (almost) zero duty: the
    mixer now holds them at idle and reports the saturation it costs."""
    kruk = load_vehicle("kruk")
    tr = simulate(kruk, "full-manoeuvre", seed=0)
    low = tr.duty.min(axis=0)
    at_idle = np.isclose(low, kruk.idle_duty, atol=1e-9)
    assert at_idle.any() and np.all(low >= kruk.idle_duty)
    assert tr.saturated.any()  # giving way to the idle is a saturation


# ----------------------------------------------------------- the mixer gives way (by hand)
C_THRUST, C_TORQUE = 20.0, 0.4  # T = c d², Q = k d²: full thrust 20 N per motor
ARM = 0.2                       # quad X, motors at (+-a, +-a)


def quad(tmp_path, idle_line: str = "") -> str:
    """A quad X of identical single units, T = 20 d² N, Q = 0.4 d² N·m at every voltage."""
    coef = {"thrust_n": np.array([[0.0], [0.0], [C_THRUST]]),
            "torque_nm": np.array([[0.0], [0.0], [C_TORQUE]]),
            "current_a": np.array([[0.0], [0.0], [30.0]])}
    model = PolynomialModel("single", ValidityBox((0.0, 13.0), (1.0, 17.0)), {}, (2, 0), coef)
    save_model(model, tmp_path / "quad.json")
    units = []
    for name, x, y, spin in (("fr", 1, 1, "cw"), ("rl", -1, -1, "cw"), ("fl", 1, -1, "ccw"),
                             ("rr", -1, 1, "ccw")):
        units.append(f"  - {{name: {name}, kind: single, model: quad.json, "
                     f"position_m: [{x * ARM}, {y * ARM}, 0.0], motors: [{len(units)}], "
                     f"spin: {spin}{idle_line}}}")
    text = ("name: quad\nmass_kg: 2.0\ninertia_kgm2: {xx: 0.02, yy: 0.02, zz: 0.04}\n"
            "battery: {cells: 4, voltage_full_v: 16.8, voltage_empty_v: 14.0}\n"
            "units:\n" + "\n".join(units) + "\n")
    path = tmp_path / "quad.yaml"
    path.write_text(text)
    return str(path)


def test_mixer_gives_way_to_the_idle_as_computed_by_hand(tmp_path):
    idle = 0.2
    v = load_vehicle(quad(tmp_path, f", idle_duty: {idle}"))
    cv = compile_vehicle(v)
    t_idle = C_THRUST * idle ** 2                           # 0.8 N: the least thrust a unit gives
    roll, collective = 2.0, 6.0                             # N·m, N
    # Roll L = -sum t_i y_i: the units on the right (y = +a) carry T/4 - L / (4a) = -1 N,
    # below their idle thrust: the collective rises until they carry exactly t_idle.
    share = roll / (4 * ARM)
    assert collective / 4 - share < t_idle
    given = 4 * (t_idle + share)                            # 13.2 N
    duty, act, saturated = mix_for(cv, [roll, 0.0, 0.0, collective], 15.4)
    assert saturated
    right = np.array([u.arm_m[1] > 0 for u in v.units])
    np.testing.assert_allclose(act[:4][right], t_idle, rtol=1e-12)
    np.testing.assert_allclose(act[:4][~right], given / 4 + share, rtol=1e-12)
    assert act[:4].sum() == pytest.approx(given, rel=1e-12)
    motors = [u.spec.motors[0] for u in v.units]
    np.testing.assert_allclose(duty[motors][right], idle, atol=1e-12)
    np.testing.assert_allclose(duty[motors][~right], math.sqrt((given / 4 + share) / C_THRUST),
                               rtol=2e-3)                # table interpolation
    assert np.all(duty >= idle)
    # the roll torque is met in full: only the collective gave way
    t = C_THRUST * duty[motors] ** 2
    got = -float(np.sum(t * np.array([u.arm_m[1] for u in v.units])))
    assert got == pytest.approx(roll, rel=5e-3)
    # idle 0: a demand putting one pair at 0.1 N (below 0.8 N) is met as asked
    v0 = load_vehicle(quad(tmp_path, ", idle_duty: 0"))
    _, act0, sat0 = mix_for(compile_vehicle(v0), [roll, 0.0, 0.0, 4 * (share + 0.1)], 15.4)
    assert not sat0 and act0[:4][right] == pytest.approx([0.1, 0.1], rel=1e-9)


def test_zero_collective_leaves_every_motor_at_or_above_idle(vehicle):
    cv = compile_vehicle(vehicle)
    duty, act, saturated = mix_for(cv, [0.0, 0.0, 0.0, 0.0], vehicle.spec.battery.voltage_full_v)
    assert saturated and np.all(duty >= vehicle.idle_duty)
    assert np.isclose(duty, vehicle.idle_duty, atol=1e-9).any()


# --------------------------------------------------------------- the idle's default value
def _rows(path):
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    head = [h.split(" (")[0].strip() for h in rows[0]]
    return head, [r for r in rows[1:] if r and r[0]]


def _lowest_from_which_on(duty, turning):
    """The lowest duty from which every higher step turns (the rule, written again)."""
    stopped = [d for d, t in zip(duty, turning) if not t or d == 0]
    last = max(stopped) if stopped else -1.0
    return min(d for d, t in zip(duty, turning) if t and d > last)


def _bench_thresholds(name, unit):
    """Per motor, the start threshold read straight from the bench CSVs: rpm above zero where
    the speed sensor sees the rotor, else thrust 2 % of the sweep's largest above the
    zero-signal reading; the highest over the battery voltages."""
    files = sorted((reference_folder(name) / "bench").glob(f"{unit}_*.csv"))
    per_file = []
    for f in files:
        head, rows = _rows(f)
        escs = [i for i, h in enumerate(head) if h.startswith("ESC signal")]
        thrust, rpm = head.index("Thrust"), head.index("Motor Electrical Speed")
        found = []
        for col in escs:
            others = [c for c in escs if c != col]
            sweep = [r for r in rows if all(float(r[c]) == 1000 for c in others)]
            duty = [(float(r[col]) - 1000) / 1000 for r in sweep]
            speed = [float(r[rpm]) for r in sweep]
            if max(speed) > 0:
                turning = [s > 0.01 * max(speed) for s in speed]
            else:
                zero = [float(r[thrust]) for r in rows if all(float(r[c]) == 1000 for c in escs)]
                rise = [float(r[thrust]) - np.mean(zero) for r in sweep]
                turning = [x > 0.02 * max(rise) for x in rise]
            found.append(_lowest_from_which_on(duty, turning))  # thrust in the file's unit
        per_file.append(found)
    return [max(f[m] for f in per_file) for m in range(len(per_file[0]))]


@pytest.mark.parametrize("name", VEHICLES)
def test_default_idle_is_the_bench_start_threshold_plus_the_margin(name):
    v = load_vehicle(name)
    for u in v.units:
        unit = "single" if u.kind == "single" else "coaxial"
        start = _bench_thresholds(name, unit)
        assert u.spec.idle_duty is None  # not in the file: derived
        assert u.model.start_duty == pytest.approx(tuple(start), abs=1e-12)
        assert u.idle_duty == pytest.approx(tuple(s + IDLE_MARGIN for s in start), abs=1e-9)
    notes = v.idle_notes
    assert notes and all("ESC start threshold on the bench" in n for n in notes)
    from rotortune.airframe.effectiveness import summarize

    assert set(notes) <= set(summarize(v).warnings)  # what `rotortune vehicle show` says


def test_the_fit_keeps_the_start_threshold_of_its_bench_data():
    from rotortune.bench.data import load_bench
    from rotortune.propulsion.fit import fit_unit

    bench = reference_folder("kruk") / "bench"
    model = fit_unit(load_bench(sorted(bench.glob("single_*.csv"))))
    bundled = load_vehicle("kruk").units[1].model
    assert model.report["esc_start"] == bundled.report["esc_start"]
    assert model.start_duty == tuple(_bench_thresholds("kruk", "single"))


def test_a_model_without_a_start_threshold_falls_back_with_a_note(tmp_path):
    v = load_vehicle(quad(tmp_path))  # a hand-made model: no bench, no threshold
    assert v.idle_duty.tolist() == [IDLE_FALLBACK] * 4
    assert len(v.idle_notes) == 1 and "keeps no ESC start threshold" in v.idle_notes[0]
    assert "units fr, rl, fl, rr" in v.idle_notes[0]


def test_idle_per_motor_of_a_coaxial_unit(tmp_path):
    src = reference_folder("falcon-v5")
    doc = yaml.safe_load((src / "vehicle.yaml").read_text())
    for u in doc["units"]:
        u["model"] = str(src / u["model"])
    doc["units"][0]["idle_duty"] = [0.1, 0.2]
    doc["units"][1]["idle_duty"] = 0.12
    (tmp_path / "v.yaml").write_text(yaml.safe_dump(doc))
    v = load_vehicle(tmp_path / "v.yaml")
    assert v.units[0].idle_duty == (0.1, 0.2) and v.units[1].idle_duty == (0.12, 0.12)
    assert v.idle_duty[[0, 4, 1, 5]].tolist() == [0.1, 0.2, 0.12, 0.12]
    assert v.units[0].idle_note is None


# ----------------------------------------------------------------------- bounds checked
@pytest.mark.parametrize("value, words", [
    ("0.7", ["idle duty 0.7 is outside [0, 0.5)"]),
    ("-0.1", ["idle duty -0.1 is outside [0, 0.5)"]),
    ("[0.1, 0.2]", ["idle_duty of a single unit", "got 2"]),
])
def test_an_idle_outside_its_range_is_refused_with_its_line(tmp_path, value, words):
    src = reference_folder("kruk")
    lines = (src / "vehicle.yaml").read_text().splitlines()
    at = next(i for i, s in enumerate(lines) if "name: front-right" in s)
    lines[at] = lines[at].replace("kind: single,", f"kind: single, idle_duty: {value},")
    text = "\n".join(lines).replace("model: models/", f"model: {src}/models/") + "\n"
    (tmp_path / "v.yaml").write_text(text)
    with pytest.raises(InputError) as err:
        load_vehicle(tmp_path / "v.yaml")
    assert err.value.line == at + 1
    assert err.value.field is not None and err.value.field.startswith("units[1]")
    for w in words:
        assert w in str(err.value)


# ------------------------------------------------------------------ exported parameters
def _gains(tmp_path, structure):
    path = tmp_path / f"{structure}.yaml"
    path.write_text(f"controller:\n  structure: {structure}\n")
    return path


def test_px4_export_writes_each_output_range_from_its_idle(tmp_path):
    from rotortune.export import export
    from rotortune.firmware.derive import idle_thrust_share
    from rotortune.firmware.files import read_params
    from rotortune.firmware.rotors import reference_voltage

    kruk = load_vehicle("kruk")
    e = export(_gains(tmp_path, "px4"), "px4", vehicle=kruk)
    _, written = read_params(e.path)
    pwm = kruk.spec.pwm_us
    for m, idle in enumerate(kruk.idle_duty):
        want = pwm.min + idle * (pwm.max - pwm.min)
        assert written[f"PWM_MAIN_MIN{m + 1}"] == math.ceil(want - 1e-6)
        assert written[f"PWM_MAIN_MIN{m + 1}"] >= want - 1e-6   # never below the idle
        assert written[f"PWM_MAIN_MAX{m + 1}"] == pwm.max
    share = idle_thrust_share(kruk, reference_voltage(kruk))
    assert written["MPC_THR_MIN"] == pytest.approx(max(0.12, share), rel=1e-6)
    assert written["MPC_THR_MIN"] >= share


def test_ardupilot_export_writes_spin_min_at_the_idle_and_spin_arm_below(tmp_path):
    from rotortune.core.firmware_params import spec
    from rotortune.export import export
    from rotortune.firmware.files import read_params

    falcon = load_vehicle("falcon-v5")
    e = export(_gains(tmp_path, "ardupilot"), "ardupilot", vehicle=falcon)
    _, written = read_params(e.path)
    idle = float(falcon.idle_duty.max())
    assert written["MOT_SPIN_MIN"] == pytest.approx(idle, rel=1e-6)
    arm_max = spec("ardupilot", "MOT_SPIN_ARM").max
    assert written["MOT_SPIN_ARM"] == pytest.approx(min(max(idle - 0.02, 0.0), arm_max),
                                                    rel=1e-6)
    assert 0.0 <= written["MOT_SPIN_ARM"] < written["MOT_SPIN_MIN"]
    # the structure's defaults fly what is exported
    from rotortune.control.layout import F0, F_SPIN_MIN
    from rotortune.control.structures import firmware_gains

    g = firmware_gains("ardupilot", None, falcon)
    assert g[F0 + F_SPIN_MIN] == pytest.approx(idle)


def test_a_given_spin_min_wins_and_below_the_idle_is_flagged():
    from rotortune.firmware.derive import derive

    d = derive(load_vehicle("kruk"), "ardupilot", {"MOT_SPIN_MIN": 0.15})
    assert "MOT_SPIN_MIN" not in d.params and d.params["MOT_SPIN_ARM"] == pytest.approx(0.13)
    assert any(n.startswith("warning: MOT_SPIN_MIN 0.15 is below the idle duty") for n in d.notes)


# -------------------------------------------------------------- what sim --json reports
def test_sim_json_gives_each_motors_lowest_duty_beside_its_idle(tmp_path):
    from typer.testing import CliRunner

    from rotortune.cli import app
    from rotortune.report.sim_summary import simulation_section

    result = CliRunner().invoke(app, ["sim", "kruk", "--scenario", "full-manoeuvre", "--json",
                                      "--out", str(tmp_path / "sim")])
    assert result.exit_code == 0, result.output
    s = json.loads(result.stdout)
    kruk = load_vehicle("kruk")
    assert s["idle_duty"] == kruk.idle_duty.tolist()
    assert len(s["min_duty"]) == kruk.n_motors
    assert all(low >= idle for low, idle in zip(s["min_duty"], s["idle_duty"]))
    run = json.loads((tmp_path / "sim" / "run.json").read_text())
    assert run["summary"]["min_duty"] == s["min_duty"]
    table = next(b for b in simulation_section(s).blocks
                 if getattr(b, "title", None) == "Lowest duty of each motor over the run")
    assert len(table.rows) == kruk.n_motors
    assert any(row[3].plain() == "at idle" for row in table.rows)
