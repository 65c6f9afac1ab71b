"""Tuning in the PX4 and ArduPilot structures: firmware parameters out, within their documented
ranges, better than the firmware's stock gains on the stage's run, and exportable."""
from __future__ import annotations

import pytest
from typer.testing import CliRunner

from rotortune.airframe.vehicle import load_vehicle
from rotortune.cli import app
from rotortune.control.gains import load_gains
from rotortune.core.firmware_params import check
from rotortune.firmware.files import read_params
from rotortune.tuning.procedure import tune


def test_px4_roll_tuning_gives_px4_parameters():
    falcon = load_vehicle("falcon-v5")
    r = tune(falcon, structure="px4", stages="axis", loops=("roll",), budget=2, seed=0)
    assert r.controller.structure == "px4"
    params = r.controller.params
    assert {"MC_ROLL_P", "MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D"} <= set(params)
    check("px4", params)  # raises when a value is outside its documented range
    for s in r.stages:
        assert s.stable_everywhere and s.cost <= s.cost_start
    assert r.margins["roll"]["inner"]["ok"] and r.margins["roll"]["outer"]["ok"]


def test_ardupilot_vertical_tunes_the_acceleration_loop_with_its_margins():
    kruk = load_vehicle("kruk")
    r = tune(kruk, structure="ardupilot", stages="axis", loops=("vertical",), budget=1, seed=0)
    params = r.controller.params
    assert {"PSC_POSZ_P", "PSC_VELZ_P", "PSC_ACCZ_P", "PSC_ACCZ_I"} <= set(params)
    check("ardupilot", params)
    m = r.margins["vertical"]  # AC_PosControl's three loops, linearised
    assert m["inner"]["ok"] and m["outer"]["ok"]
    assert r.stages[0].ise["vertical"] <= r.stages[0].ise_start["vertical"] * 1.001


@pytest.mark.parametrize("firmware, suffix", [("px4", ".params"), ("ardupilot", ".param")])
def test_tune_then_export_through_the_command_line(tmp_path, firmware, suffix):
    runner = CliRunner()
    gains = tmp_path / f"{firmware}.yaml"
    r = runner.invoke(app, ["tune", "kruk", "--structure", firmware, "--stage", "axis",
                            "--axis", "yaw", "--budget", "0", "--out", str(gains)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["export", str(gains), "--format", firmware, "--vehicle", "kruk"])
    assert r.exit_code == 0, r.output
    fw, params = read_params(gains.with_suffix(suffix))
    assert fw == firmware
    for name, value in load_gains(gains).params.items():
        assert params[name] == pytest.approx(value, rel=1e-6), name
    if firmware == "ardupilot":  # Kruk is no standard frame: scripting matrix and its script
        assert params["FRAME_CLASS"] == 15
        assert (tmp_path / f"{firmware}-motors.lua").exists()
    # the other firmware's structure is refused with one message
    other = "ardupilot" if firmware == "px4" else "px4"
    r = runner.invoke(app, ["export", str(gains), "--format", other, "--vehicle", "kruk"])
    assert r.exit_code == 1 and "export them with --format" in r.output


@pytest.mark.slow  # a whole tuning (~10 s): make test runs it, test-fast does not
def test_an_outer_loop_held_at_its_documented_floor_is_reported_when_it_misses(tmp_path):
    """ArduPilot's stock yaw gains on Kruk without its rotors' momentum (a vehicle file with
    no rotor sections): the angle loop misses its margins (AC_PID's 2.5 Hz error filter,
    FLTE, in the loop the kernel runs) and ATC_ANG_YAW_P is at its documented minimum (3).
    No faster rate loop fixes it: the angle loop's GM stays below 4 dB for rate-loop scales
    of 1 to 30 (the margins' truth test checks the linear model against the kernel). So the
    tuning keeps ATC_ANG_YAW_P within its range and says the loop misses, with the corner,
    instead of claiming margins it does not have. (With the rotors' reaction the yaw plant
    is fast enough for the tuning to meet them: `test_rotor_inertia`.)"""
    from cases import without_rotors
    from rotortune.airframe.vehicle import Controller
    from rotortune.dynamics.compile import gains_vector
    from rotortune.tuning.procedure import all_margins

    kruk = load_vehicle(without_rotors("kruk", tmp_path))
    start = Controller(structure="ardupilot", params={})
    assert not all_margins(kruk, gains_vector(start, kruk))["yaw"]["outer"]["ok"]
    r = tune(kruk, structure="ardupilot", stages="full", budget=1, seed=0, start=start)
    assert r.controller.params["ATC_ANG_YAW_P"] >= 3.0 - 1e-9  # never below its range
    assert not r.margins["yaw"]["outer"]["ok"]
    note = next(n for n in r.notes if n.startswith("yaw outer loop misses the required"))
    assert "at '" in note and ("GM" in note or "unstable" in note)
    check("ardupilot", r.controller.params)
