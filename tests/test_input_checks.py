"""Every failure path clean: each input mistake is one InputError naming the file, the line
and the field, never a silent wrong value (one test per cause)."""
from __future__ import annotations

import pytest
import yaml
from typer.testing import CliRunner

from cases import quad_x_doc, square_law_single, write_vehicle
from rotortune.airframe.vehicle import Controller, load_vehicle
from rotortune.cli import app
from rotortune.control.gains import load_gains
from rotortune.core.errors import InputError
from rotortune.core.yamlfile import read_yaml
from rotortune.firmware.files import write_params
from rotortune.tuning.output import apply_overrides


@pytest.fixture
def vehicle_text(tmp_path):
    """A valid quad's vehicle.yaml (block style) and its models, as text to break."""
    path = write_vehicle(tmp_path, quad_x_doc(), {"single": square_law_single(20.0, 0.4)})
    return path, path.read_text()


def _line(text: str, start: str, nth: int = 1) -> int:
    """1-based line of the `nth` line of `text` starting (after indentation) with `start`."""
    hits = [k for k, ln in enumerate(text.splitlines(), 1) if ln.lstrip(" -").startswith(start)]
    return hits[nth - 1]


def _load_error(path, text) -> InputError:
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert info.value.file == str(path)
    return info.value


def test_duplicate_key_is_an_error_at_its_second_line(vehicle_text):
    path, text = vehicle_text
    assert load_vehicle(path).mass_kg == 2.0
    text = text.replace("mass_kg: 2.0\n", "mass_kg: 2.0\nmass_kg: 3.0\n")
    exc = _load_error(path, text)
    assert exc.line == _line(text, "mass_kg", 2)
    assert "'mass_kg' given twice" in exc.message
    assert f"first on line {_line(text, 'mass_kg')}" in exc.message


def test_duplicate_key_is_refused_in_every_yaml_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: x\nsignal:\n  type: step\n  type: doublet\n")
    with pytest.raises(InputError) as info:
        read_yaml(path, "missing")
    assert info.value.line == 4 and "'type' given twice" in info.value.message


def test_boolean_where_a_number_belongs(vehicle_text):
    path, text = vehicle_text
    exc = _load_error(path, text.replace("mass_kg: 2.0", "mass_kg: true"))
    assert exc.field == "mass_kg" and exc.line == _line(text, "mass_kg")
    assert "not a boolean" in exc.message
    # in a vector and a whole number too
    exc = _load_error(path, text.replace("cells: 4", "cells: yes"))
    assert exc.field == "battery.cells" and "not a boolean" in exc.message
    # ints still count where a float belongs
    path.write_text(text.replace("mass_kg: 2.0", "mass_kg: 2"))
    assert load_vehicle(path).mass_kg == 2.0


def test_misspelt_field_names_the_nearest_known_one(vehicle_text):
    path, text = vehicle_text
    text = text.replace("mass_kg: 2.0", "mas: 2.0")
    exc = _load_error(path, text)
    assert exc.field == "mas" and exc.line == _line(text, "mas:")
    assert "unknown field" in exc.message and "did you mean 'mass_kg'?" in exc.message
    # nested: the names of that mapping
    exc = _load_error(path, vehicle_text[1].replace("voltage_full_v", "voltage_ful_v"))
    assert exc.field == "battery.voltage_ful_v"
    assert "did you mean 'voltage_full_v'?" in exc.message


def test_shared_motor_output_names_the_second_unit(vehicle_text):
    path, text = vehicle_text
    doc = yaml.safe_load(text)
    doc["units"][3]["motors"] = [1]
    text = yaml.safe_dump(doc, sort_keys=False)
    exc = _load_error(path, text)
    assert exc.field == "units[3].motors"
    assert exc.line == _line(text, "motors", 4)
    assert "motor output 1 is already used by unit 'm1'" in exc.message


def _gains_yaml(tmp_path, params: str):
    path = tmp_path / "gains.yaml"
    path.write_text(f"controller:\n  structure: px4\n  params:\n    MC_ROLLRATE_P: 0.15\n"
                    f"{params}")
    return path


def test_misspelt_firmware_parameter_in_a_gains_file(tmp_path):
    exc = pytest.raises(InputError, load_gains,
                        _gains_yaml(tmp_path, "    MC_ROLRATE_I: 0.2\n")).value
    assert exc.line == 5 and exc.field == "controller.params.MC_ROLRATE_I"
    assert "did you mean MC_ROLLRATE_I?" in exc.message


def test_misspelt_firmware_parameter_in_the_vehicle_controller(vehicle_text):
    path, text = vehicle_text
    text += "controller:\n  structure: ardupilot\n  params:\n    ATC_RAT_RL_P: 0.1\n"
    exc = _load_error(path, text)
    assert exc.line == _line(text, "ATC_RAT_RL_P")
    assert exc.field == "controller.params.ATC_RAT_RL_P"
    assert "did you mean ATC_RAT_RLL_P?" in exc.message


def test_misspelt_firmware_parameter_in_set():
    with pytest.raises(InputError) as info:
        apply_overrides(Controller(structure="px4", params={}), ["MC_ROLRATE_P=0.1"])
    assert (info.value.parameter, info.value.field) == ("overrides", "MC_ROLRATE_P")
    assert "did you mean MC_ROLLRATE_P?" in info.value.message


def test_parameter_file_keeps_the_gains_and_not_the_rest(tmp_path):
    # a real parameter file carries hundreds of parameters rotortune does not use: not errors
    path = write_params(tmp_path / "flown.params", "px4",
                        {"MC_ROLLRATE_P": 0.12, "MAV_SYS_ID": 1, "SENS_BOARD_ROT": 0,
                         "MPC_XY_VEL_P_ACC": 1.8})
    assert load_gains(path).params == {"MC_ROLLRATE_P": 0.12}


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_non_finite_gains_are_refused(tmp_path, vehicle_text, value):
    exc = pytest.raises(InputError, load_gains,
                        _gains_yaml(tmp_path, f"    MC_ROLLRATE_I: {value}\n")).value
    assert exc.field == "controller.params.MC_ROLLRATE_I" and exc.line == 5
    assert "finite" in exc.message
    path, text = vehicle_text
    text += f"controller:\n  roll: {{angle: {{p: 5}}, rate: {{p: {value}}}}}\n"
    exc = _load_error(path, text)
    assert exc.field == "controller.roll.rate.p" and "finite" in exc.message
    for ctl, item, field in [(Controller(structure="px4", params={}), "MC_ROLLRATE_P=nan",
                              "MC_ROLLRATE_P"),
                             (load_vehicle("kruk").spec.controller, "roll.rate.p=inf",
                              "roll.rate.p")]:
        with pytest.raises(InputError) as info:
            apply_overrides(ctl, [item])
        assert info.value.field == field and "finite" in info.value.message
        assert info.value.parameter == "overrides"


def test_command_line_reports_the_line_and_the_closest_parameter(tmp_path, vehicle_text):
    runner = CliRunner()
    path, text = vehicle_text
    broken = path.with_name("broken.yaml")
    broken.write_text(text.replace("mass_kg: 2.0\n", "mass_kg: 2.0\nmass_kg: 3.0\n"))
    r = runner.invoke(app, ["vehicle", "show", str(broken)])
    assert r.exit_code == 1
    assert f"{broken}:{_line(text, 'mass_kg') + 1}" in r.output.replace("\n", "")
    r = runner.invoke(app, ["tune", "kruk", "--set", "MC_ROLRATE_P=0.1", "--structure", "px4",
                            "--budget", "0", "--out", str(tmp_path / "g.yaml")])
    assert r.exit_code == 1 and "MC_ROLLRATE_P" in r.output
    assert not (tmp_path / "g.yaml").exists()
