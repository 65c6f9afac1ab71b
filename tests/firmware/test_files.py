"""Parameter files: round trips, formats, errors, and the parameters of real logs."""
from __future__ import annotations

import pytest

from cases import shared_data
from rotortune.core.errors import InputError
from rotortune.firmware import check, read_params, write_params


def test_qgc_round_trip(tmp_path):
    p = {"MC_ROLLRATE_P": 0.123456789, "CA_ROTOR_COUNT": 8, "MY_UNKNOWN": -1.5}
    path = write_params(tmp_path / "a.params", "px4", p, ["provenance line"])
    text = path.read_text()
    assert text.startswith("# provenance line\n")
    assert "1\t1\tCA_ROTOR_COUNT\t8\t6\n" in text and "1\t1\tMC_ROLLRATE_P\t0.123456789\t9" in text
    assert read_params(path) == ("px4", p)


def test_ardupilot_round_trip_and_mission_planner(tmp_path):
    p = {"ATC_RAT_RLL_P": 0.121, "FRAME_CLASS": 15, "MOT_THST_EXPO": 0.734}
    path = write_params(tmp_path / "a.param", "ardupilot", p, ["x"])
    assert "ATC_RAT_RLL_P,0.121\n" in path.read_text()
    assert read_params(path) == ("ardupilot", p)
    mp = tmp_path / "mp.param"
    mp.write_text("#NOTE: Mission Planner\nATC_RAT_RLL_P    0.121\nFRAME_CLASS 15\n")
    assert read_params(mp) == ("ardupilot", {"ATC_RAT_RLL_P": 0.121, "FRAME_CLASS": 15.0})


def test_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "bad.param"
    bad.write_text("# c\nATC_RAT_RLL_P,0.1\nMOT_THST_EXPO,abc\n")
    with pytest.raises(InputError, match=r"bad.param:3.*MOT_THST_EXPO.*not a number"):
        read_params(bad)
    bad.write_text("A,1,2\n")
    with pytest.raises(InputError, match=r"bad.param:1.*3 fields"):
        read_params(bad)
    with pytest.raises(InputError, match="not found"):
        read_params(tmp_path / "none.params")


def test_px4_log_parameters():
    firmware, p = read_params(shared_data("logs", "px4", "sample.ulg"))
    assert firmware == "px4" and p["MC_ROLLRATE_P"] == 0.14
    check(firmware, p)  # a real vehicle's values are inside the documented ranges


def test_ardupilot_log_parameters():
    firmware, p = read_params(shared_data("logs", "ardupilot", "backend_log_80k.bin"))
    assert firmware == "ardupilot"
    assert p["ATC_RAT_RLL_P"] == 0.121 and p["MOT_THST_EXPO"] == 0.6
    check(firmware, p)
