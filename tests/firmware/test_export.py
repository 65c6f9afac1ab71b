"""``rotortune export`` and ``rotortune params`` end to end on the bundled vehicles."""
from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from rotortune.airframe.vehicle import bundled_vehicle_path
from rotortune.cli import app
from rotortune.firmware import read_params

runner = CliRunner()


def gains(tmp_path, structure: str, params: dict, vehicle: str = "falcon-v5"):
    path = tmp_path / f"{structure}.yaml"
    body = ", ".join(f"{k}: {v}" for k, v in params.items())
    path.write_text(f"controller:\n  structure: {structure}\n  params: {{{body}}}\n"
                    f"provenance:\n  vehicle: {{file: {bundled_vehicle_path(vehicle)}}}\n")
    return path


def test_px4_export_writes_gains_and_vehicle(tmp_path):
    g = gains(tmp_path, "px4", {"MC_ROLLRATE_P": 0.12, "MC_ROLL_P": 6.0})
    r = runner.invoke(app, ["export", str(g), "--format", "px4", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output)
    firmware, p = read_params(s["file"])
    assert firmware == "px4" and p["MC_ROLLRATE_P"] == 0.12 and p["CA_ROTOR_COUNT"] == 8
    assert 0 <= p["THR_MDL_FAC"] <= 1 and 0.1 < p["MPC_THR_HOVER"] < 0.8
    text = Path(s["file"]).read_text()
    assert "# rotortune" in text and "sha256" in text


def test_ardupilot_export_of_kruk_writes_the_script(tmp_path):
    g = gains(tmp_path, "ardupilot", {"ATC_RAT_RLL_P": 0.1}, vehicle="kruk")
    out = tmp_path / "kruk.param"
    r = runner.invoke(app, ["export", str(g), "--format", "ardupilot", "--out", str(out)])
    assert r.exit_code == 0, r.output
    _firmware, p = read_params(out)
    assert p["FRAME_CLASS"] == 15 and p["MOT_BAT_VOLT_MAX"] == 25.2
    assert (tmp_path / "kruk-motors.lua").exists()


def test_bad_input_exits_1_with_one_message(tmp_path):
    cascade = tmp_path / "cascade.yaml"
    cascade.write_text("controller: {structure: cascade}\n")
    r = runner.invoke(app, ["export", str(cascade), "--format", "px4", "--vehicle", "kruk"])
    assert r.exit_code == 1 and "tune with the px4 structure" in r.output
    g = gains(tmp_path, "ardupilot", {"ATC_RAT_RLL_P": 0.9})
    r = runner.invoke(app, ["export", str(g), "--format", "ardupilot"])
    assert r.exit_code == 1 and "ATC_RAT_RLL_P = 0.9" in r.output and "[0.01, 0.5]" in r.output
    assert not (tmp_path / "ardupilot.param").exists()
    r = runner.invoke(app, ["export", str(g), "--format", "ardupilot", "--clamp"])
    assert r.exit_code == 0 and "clamped" in r.output


def test_params_command(tmp_path):
    f = tmp_path / "a.param"
    f.write_text("ATC_RAT_RLL_P,0.121\nMOT_THST_EXPO,0.6\nSOMETHING_ELSE,1\n")
    r = runner.invoke(app, ["params", str(f), "--json"])
    assert r.exit_code == 0
    s = json.loads(r.output)
    assert s["firmware"] == "ardupilot" and s["count"] == 3 and "SOMETHING_ELSE" not in s["params"]
