"""The parameter table and its range check."""
from __future__ import annotations

import pytest

from rotortune.core.errors import InputError
from rotortune.firmware import check, defaults, spec


def test_defaults_and_instances():
    assert defaults("px4")["MC_ROLLRATE_P"] == 0.15
    assert defaults("ardupilot")["MOT_THST_EXPO"] == 0.65
    assert spec("px4", "CA_ROTOR7_KM").max == 1.0
    assert spec("px4", "CA_ROTOR12_KM") is None  # PX4 has rotors 0-11
    assert spec("ardupilot", "SERVO9_FUNCTION").type == "int"


def test_out_of_range_names_parameter_value_and_range():
    with pytest.raises(InputError) as e:
        check("px4", {"MC_ROLLRATE_P": 0.9}, source="g.yaml")
    msg = str(e.value)
    assert "MC_ROLLRATE_P" in msg and "0.9" in msg and "[0.01, 0.5]" in msg and "g.yaml" in msg


def test_clamp_unknown_special_and_int():
    out, warn = check("ardupilot", {"ATC_RAT_RLL_P": 0.9, "MY_PARAM": 3.0,
                                    "MOT_BAT_VOLT_MAX": 0.0, "FRAME_CLASS": 4.0}, clamp=True)
    assert out["ATC_RAT_RLL_P"] == 0.5 and out["MY_PARAM"] == 3.0
    assert out["MOT_BAT_VOLT_MAX"] == 0.0  # 0 = compensation off, outside 6-53 V
    assert out["FRAME_CLASS"] == 4 and isinstance(out["FRAME_CLASS"], int)
    assert any("clamped" in w for w in warn) and any("MY_PARAM" in w for w in warn)
    with pytest.raises(InputError, match="integer"):
        check("ardupilot", {"FRAME_CLASS": 1.5})
    with pytest.raises(InputError, match="unknown firmware"):
        check("betaflight", {})


def test_docstring_examples():
    import doctest
    import importlib

    # modules, not the functions of the same name
    for name in ("core.firmware_params", "firmware.px4", "firmware.derive"):
        module = importlib.import_module(f"rotortune.{name}")
        # as tests/test_docs.py runs them: long results wrap in the docstrings
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS
                                 | doctest.NORMALIZE_WHITESPACE)
        assert result.attempted > 0 and result.failed == 0
