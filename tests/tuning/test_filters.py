"""`rotortune filters`: PX4's and ArduPilot's gyro notches and low-pass filters from the
rotors' frequencies at hover, and their cost in margins, against the synthetic bench's motor
physics and the margins' own computation with the filters set."""
from __future__ import annotations

import json
import math

import pytest
from typer.testing import CliRunner

from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.core.firmware_params import limit_hits
from rotortune.dynamics.compile import gains_vector
from rotortune.pipeline.reference import reference_spec, unit_motors
from rotortune.tuning.filters import propose_filters
from rotortune.tuning.procedure import all_margins


@pytest.fixture(scope="module")
def kruk_filters():
    return propose_filters(load_vehicle("kruk"))


def _hover_rotor_hz(kruk, structure: str = "px4") -> list[float]:
    """Every rotor's turning frequency at its hover duty, full and empty battery, as the
    synthetic bench's motor (the generator's physics, not the fitted speed curve) turns, at
    the duties the firmware's mixer settles on in a 10 s hover in the kernel (no noise)."""
    spec = reference_spec("kruk")
    truth = []
    for volts in (kruk.spec.battery.voltage_full_v, kruk.spec.battery.voltage_empty_v):
        duty = _kernel_hover_duty(kruk, structure, volts)
        for u in kruk.units:
            motor = unit_motors(spec, u.kind)[0]
            truth += [float(motor.speed(duty[m], volts)) / (2 * math.pi)
                      for m in u.spec.motors]
    return truth


def _kernel_hover_duty(vehicle, structure: str, volts: float):
    from rotortune.dynamics.compile import SimOptions
    from rotortune.sim.run import simulate
    from rotortune.sim.signals import Scenario

    hold = Scenario.from_dict({"name": "hover", "duration_s": 10.0, "signals": {
        "altitude": {"type": "step", "t0_s": 100.0, "amplitude_m": 0.0}}})
    tr = simulate(vehicle, hold, Controller(structure=structure), plant="full",
                  options=SimOptions(noise=False, voltage="constant", voltage_v=volts))
    return tr.duty[-1]


def test_the_rotor_frequencies_are_the_firmware_mixers_hover():
    # PX4's allocation spreads Kruk's rotors wider than the static optimum does: the notch
    # must cover what the firmware flies (the kernel's steady hover, to 0.01 Hz)
    from rotortune.tuning.filters import hover_frequencies

    kruk = load_vehicle("kruk")
    g = gains_vector(Controller(structure="px4"), kruk)
    flown = hover_frequencies(kruk, g)
    static = hover_frequencies(kruk)
    volts = kruk.spec.battery.voltage_empty_v
    duty = _kernel_hover_duty(kruk, "px4", volts)
    for u in kruk.units:
        kernel_hz = u.rotors.hz([duty[m] for m in u.spec.motors], volts)
        assert flown[u.name]["empty"]["hover_rotor_hz"] == pytest.approx(kernel_hz, abs=0.05)
    band = [f for u in flown.values() for f in u["full"]["hover_rotor_hz"]]
    optimum = [f for u in static.values() for f in u["full"]["hover_rotor_hz"]]
    assert min(band) < min(optimum) - 3.0 and max(band) > max(optimum)  # 95-108 vs 99-107


def test_the_notch_sits_on_the_rotors_as_the_bench_motors_turn(kruk_filters):
    kruk = load_vehicle("kruk")
    truth = _hover_rotor_hz(kruk)
    p = kruk_filters["parameters"]
    assert p["IMU_GYRO_NF0_FRQ"] == pytest.approx(0.5 * (min(truth) + max(truth)), abs=0.5)
    assert p["IMU_GYRO_NF0_BW"] == pytest.approx(max(truth) - min(truth) + 10.0, abs=0.5)
    # the blade pass (2 x ~100 Hz) is at the 400 Hz loop's Nyquist: that notch is off, said so
    assert p["IMU_GYRO_NF1_FRQ"] == 0.0 and "Nyquist" in kruk_filters["reasons"][
        "IMU_GYRO_NF1_FRQ"]
    assert not [h for h in limit_hits("px4", p) if h.outside]  # within PX4's ranges


def test_the_cost_is_the_margins_with_the_notches_set(kruk_filters):
    kruk = load_vehicle("kruk")
    notched = Controller(structure="px4", params=kruk_filters["parameters"])
    direct = all_margins(kruk, gains_vector(notched, kruk))
    bare = all_margins(kruk, gains_vector(Controller(structure="px4"), kruk))
    for loop, parts in kruk_filters["margins"].items():
        for part, m in parts.items():
            assert m["with"]["phase_margin_deg"] == pytest.approx(
                direct[loop][part]["phase_margin_deg"])
            assert m["without"]["phase_margin_deg"] == pytest.approx(
                bare[loop][part]["phase_margin_deg"])
    # a notch at ~100 Hz lags the ~2 Hz rate loops a little, never leads them
    for loop in ("roll", "pitch", "yaw"):
        m = kruk_filters["margins"][loop]["inner"]
        assert -1.0 < m["notches"]["phase_margin_deg"] - m["without"]["phase_margin_deg"] \
            <= 1e-9


def test_cli_json_and_a_vehicle_without_rotor_speeds(tmp_path):
    r = CliRunner().invoke(app, ["filters", "falcon-v5", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert set(d["parameters"]) >= {"IMU_GYRO_NF0_FRQ", "IMU_GYRO_NF0_BW"}
    unit = d["units"]["front-right"]
    assert len(unit["hover_rotor_hz"]) == 2 and unit["blade_pass_hz"][0] == pytest.approx(
        2 * unit["hover_rotor_hz"][0])
    r = CliRunner().invoke(app, ["filters", "kruk"])
    assert r.exit_code == 0 and "What the filters cost" in r.stdout
    # no rpm fit and no kv anywhere: a clear error
    from cases import bundled_copy
    from rotortune.airframe.vehicle import bundled_vehicle_path

    src = bundled_vehicle_path("falcon-v5")
    model = json.loads((src.parent / "models" / "coaxial.json").read_text(encoding="utf-8"))
    del model["report"]["rotor_speed"]
    (tmp_path / "bare.json").write_text(json.dumps(model), encoding="utf-8")

    def bare(u):
        u["model"] = str(tmp_path / "bare.json")
        u.pop("rotor", None)

    path = bundled_copy("falcon-v5", tmp_path / "bare.yaml", bare)
    with pytest.raises(InputError, match="no rotor speed is known"):
        propose_filters(load_vehicle(path))


def test_out_writes_gains_that_export_carries_the_notches_into(tmp_path):
    from rotortune.export import export
    from rotortune.firmware.files import read_params

    out = tmp_path / "notched.yaml"
    r = CliRunner().invoke(app, ["filters", "kruk", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    proposed = json.loads(r.stdout)["parameters"]
    e = export(out, "px4", vehicle=load_vehicle("kruk"))
    _, written = read_params(e.path)
    for name, value in proposed.items():
        assert written[name] == pytest.approx(value), name


@pytest.fixture(scope="module")
def kruk_ardupilot():
    return propose_filters(load_vehicle("kruk"), firmware="ardupilot")


def test_ardupilot_harmonic_notch_sits_on_the_slowest_rotor_at_the_hover_throttle(
        kruk_ardupilot):
    from rotortune.control.layout import F0, F_HOVER

    kruk = load_vehicle("kruk")
    truth = _hover_rotor_hz(kruk, "ardupilot")
    p = kruk_ardupilot["parameters"]
    assert p["INS_HNTCH_ENABLE"] == 1 and p["INS_HNTCH_MODE"] == 1
    assert p["INS_HNTCH_FREQ"] == pytest.approx(min(truth), abs=0.5)
    assert p["INS_HNTCH_BW"] == pytest.approx(0.5 * p["INS_HNTCH_FREQ"], abs=0.1)
    hover = gains_vector(Controller(structure="ardupilot"), kruk)[F0 + F_HOVER]
    assert p["INS_HNTCH_REF"] == pytest.approx(hover, abs=1e-3)
    assert p["INS_HNTCH_HMNCS"] == 3  # two-blade rotors: the fundamental and the blade pass
    assert p["INS_GYRO_FILTER"] == pytest.approx(round(0.3 * min(truth)), abs=1.0)
    assert not [h for h in limit_hits("ardupilot", p) if h.outside]  # within the ranges


@pytest.mark.parametrize("fixture", ["kruk_filters", "kruk_ardupilot"])
def test_each_groups_cost_is_the_margins_with_that_group_alone(fixture, request):
    p = request.getfixturevalue(fixture)
    kruk = load_vehicle("kruk")
    fw = p["firmware"]
    for group, names in p["groups"].items():
        params = {k: p["parameters"][k] for k in names}
        if group == "esc-rpm":  # proposed off, costed on
            assert params["IMU_GYRO_DNF_EN"] == 0
            params["IMU_GYRO_DNF_EN"] = 1
        ctl = Controller(structure=fw, params=params)
        direct = all_margins(kruk, gains_vector(ctl, kruk))
        for loop, parts in p["margins"].items():
            for part, m in parts.items():
                assert m[group]["phase_margin_deg"] == pytest.approx(
                    direct[loop][part]["phase_margin_deg"]), (group, loop, part)
    # lowering a low-pass from the vehicle file's 80 Hz lags the rate loops: it costs phase
    for loop in ("roll", "pitch"):
        m = p["margins"][loop]["inner"]
        assert m["low-pass"]["phase_margin_deg"] < m["without"]["phase_margin_deg"]


def test_px4_low_pass_is_lowered_from_what_flies_to_the_rotor_rule(kruk_filters):
    p, why = kruk_filters["parameters"], kruk_filters["reasons"]
    low = min(f for u in kruk_filters["units"].values()
              for b in (u, u["empty"]) for f in b["hover_rotor_hz"])
    # the vehicle file's gyro_cutoff_hz (80 Hz) flies now: down to 0.4 of ~99 Hz
    assert p["IMU_GYRO_CUTOFF"] == round(0.4 * low) and "down from 80 Hz" in why[
        "IMU_GYRO_CUTOFF"]
    assert p["IMU_DGYRO_CUTOFF"] == min(30.0, round(0.3 * low))
    assert p["IMU_GYRO_DNF_EN"] == 0 and "cannot know" in why["IMU_GYRO_DNF_EN"]
    assert p["IMU_GYRO_DNF_MIN"] == max(25.0, round(0.5 * low))
    # gains that already fly a lower cutoff keep it
    lower = propose_filters(load_vehicle("kruk"), Controller(structure="px4", params={
        "IMU_GYRO_CUTOFF": 25.0}))
    assert lower["parameters"]["IMU_GYRO_CUTOFF"] == 25.0
    assert lower["reasons"]["IMU_GYRO_CUTOFF"].startswith("kept at 25 Hz")


def test_cli_ardupilot_out_exports_the_filters(tmp_path):
    from rotortune.export import export
    from rotortune.firmware.files import read_params

    out = tmp_path / "ap.yaml"
    r = CliRunner().invoke(app, ["filters", "kruk", "--firmware", "ardupilot", "--out",
                                 str(out), "--json"])
    assert r.exit_code == 0, r.output
    proposed = json.loads(r.stdout)["parameters"]
    e = export(out, "ardupilot", vehicle=load_vehicle("kruk"))
    _, written = read_params(e.path)
    for name, value in proposed.items():
        assert written[name] == pytest.approx(value), name
    # PX4 gains asked for ArduPilot's filters: refused by name
    r = CliRunner().invoke(app, ["filters", "kruk", "--firmware", "ardupilot", "--gains",
                                 str(tmp_path / "missing.yaml")])
    assert r.exit_code == 1
    with pytest.raises(InputError, match="ardupilot-structure gains"):
        propose_filters(load_vehicle("kruk"), Controller(structure="px4"), "ardupilot")


def test_the_report_shows_a_filters_json(tmp_path):
    """`rotortune filters --json > filters.json` in a folder: the report's Gyro filters
    section, with the parameters, their reasons and what each group costs."""
    from rotortune.report.html import collect, render

    r = CliRunner().invoke(app, ["filters", "falcon-v5", "--json"])
    assert r.exit_code == 0, r.output
    (tmp_path / "filters.json").write_text(r.stdout, encoding="utf-8")
    c = collect(tmp_path)
    assert c.sections()["filters"] == 1
    html = render(c)
    doc = json.loads(r.stdout)
    assert "Gyro filters" in html and "PM cost, notches [deg]" in html
    for name in doc["parameters"]:
        assert name in html
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "filters.json").write_text('{"parameters": 1}', encoding="utf-8")
    c = collect(tmp_path)
    assert c.sections()["filters"] == 1
    assert any("not the JSON rotortune filters writes" in n for n in c.notes)
