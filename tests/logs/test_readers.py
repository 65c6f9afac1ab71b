"""The log readers against the real shared recordings (PX4, ArduPilot, EFREI stand)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cases import SHARED_DATA as DATA
from cases import needs_shared_data as needs_data
from rotortune.logs import EFREI_1DOF, read_log

PX4 = DATA / "logs" / "px4" / "sample.ulg"
ARDU = DATA / "logs" / "ardupilot" / "backend_log_80k.bin"
EFREI = DATA / "stand" / "efrei-1dof"
EFREI_SLOW = EFREI / "trip_2023-02-13-11h38_default_PID_stage1.csv"
EFREI_FAST = EFREI / "trip_2023-03-22-11h40.csv"


@pytest.fixture(scope="module")
def px4():
    return read_log(PX4)


@pytest.fixture(scope="module")
def ardu():
    return read_log(ARDU)


@needs_data
def test_px4_streams_and_rates(px4):
    assert px4.format == "ulog"
    assert set(px4.streams) == {
        "vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_rates_setpoint",
        "sensor_combined", "actuator_outputs", "actuator_controls_0", "vehicle_local_position",
        "vehicle_status"}
    # disarmed, moved by hand: vehicle_status says so (arming_state 1, not 2)
    assert not px4.streams["vehicle_status"].fields["armed"].any()
    att = px4.streams["vehicle_attitude"]
    assert att.n == 6461
    assert att.mean_rate_hz == pytest.approx(94, abs=1)  # the README's "~94 Hz"
    assert att.rate_hz == pytest.approx(83.3, abs=0.5)  # median interval 12 ms: jittery logging
    assert px4.streams["vehicle_rates_setpoint"].mean_rate_hz == pytest.approx(93, abs=1)
    assert px4.streams["sensor_combined"].rate_hz == pytest.approx(250, abs=1)
    assert 68 < px4.duration_s < 70
    # attitude from the quaternion: a hand-moved vehicle, within +-pi and mostly small tilt
    roll = att.fields["roll_rad"]
    assert np.all(np.abs(roll) <= math.pi) and np.nanmax(np.abs(roll)) < 1.0
    assert att.time_s[0] >= 0 and np.all(np.diff(att.time_s) >= 0)


@needs_data
def test_px4_parameters_axes_notes(px4):
    p = px4.parameters
    assert len(p) == 493
    assert p["MC_ROLLRATE_P"] == pytest.approx(0.14)
    assert p["MC_ROLLRATE_I"] == pytest.approx(0.1)
    assert p["MC_ROLLRATE_D"] == pytest.approx(0.004)
    assert p["MC_ROLL_P"] == pytest.approx(6.5)
    assert set(px4.axes()) == {"roll", "pitch", "yaw"}  # no position setpoint: no vertical
    assert px4.axes()["roll"] == ("roll_sp_rad", "roll_rad")
    assert any("battery_status not in the log" in n for n in px4.notes)
    assert any("actuator_outputs: motor_i as PWM us" in n for n in px4.notes)
    d = json.loads(json.dumps(px4.to_dict()))  # JSON-ready
    assert d["format"] == "ulog" and d["parameters"]["count"] == 493
    assert d["parameters"]["gains"]["MC_ROLL_P"] == pytest.approx(6.5)
    assert all(k.startswith(("MC_", "MPC_")) for k in d["parameters"]["gains"])
    assert d["streams"]["vehicle_attitude"]["samples"] == 6461
    assert d["axes"]["pitch"] == {"setpoint": "pitch_sp_rad", "measurement": "pitch_rad"}


@needs_data
def test_ardupilot_truncated_log(ardu):
    assert ardu.format == "dataflash"
    assert any(n.startswith("truncated log") for n in ardu.notes)
    p = ardu.parameters
    assert len(p) > 1000
    assert p["ATC_RAT_RLL_P"] == pytest.approx(0.121)
    assert p["MOT_THST_EXPO"] == pytest.approx(0.60)
    assert p["MOT_THST_HOVER"] == pytest.approx(0.312, abs=1e-3)
    assert p["INS_GYRO_FILTER"] == 42
    assert {"ATT", "RATE", "RCOU", "BAT", "CTUN", "PIDR"} <= set(ardu.streams)
    assert ardu.streams["ATT"].n == 5
    assert ardu.streams["ATT"].rate_hz == pytest.approx(10, abs=0.5)
    # first ATT record: Roll -3.914 deg, Yaw 99.18 deg
    att = ardu.streams["ATT"].fields
    assert att["roll_rad"][0] == pytest.approx(math.radians(-3.9143731594), rel=1e-6)
    assert att["yaw_rad"][0] == pytest.approx(math.radians(99.179206848), rel=1e-6)
    assert ardu.streams["RCOU"].fields["motor_0"][0] == 1120  # PWM us
    assert ardu.streams["BAT"].fields["voltage_v"][0] == pytest.approx(16.434, abs=1e-3)
    # CRt -1 cm/s up
    assert ardu.streams["CTUN"].fields["vertical_speed_m_s"][0] == pytest.approx(0.01)
    gains = ardu.to_dict()["parameters"]["gains"]
    assert ("ATC_RAT_RLL_P" in gains and "MOT_THST_HOVER" in gains
            and "INS_GYRO_FILTER" not in gains)
    assert set(ardu.axes()) == {"roll", "pitch", "yaw", "vertical"}


@needs_data
@pytest.mark.parametrize("path, setpoint_deg", [(EFREI_SLOW, 60.0), (EFREI_FAST, 55.0)])
def test_efrei_stand(path, setpoint_deg):
    log = read_log(path, columns=EFREI_1DOF)
    assert log.format == "csv"
    s = log.streams["table"]
    assert s.rate_hz == pytest.approx(50.0)
    assert s.gaps == []
    assert np.allclose(s.fields["pitch_sp_rad"], math.radians(setpoint_deg))
    pitch = np.degrees(s.fields["pitch_rad"])
    assert pitch[0] < 5  # arm starts hanging near 0 deg
    assert abs(np.median(pitch[-100:]) - setpoint_deg) < 3  # and settles on the setpoint
    assert log.axes() == {"pitch": ("pitch_sp_rad", "pitch_rad")}
    assert s.time_s[0] == 0 and s.time_s[-1] == pytest.approx(30.0, abs=0.05)


@needs_data
def test_efrei_mapping_string_and_decimal_comma():
    spec = "time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,pitch=Position Angulaire X (°):deg"
    log = read_log(EFREI_SLOW, columns=spec)
    # second data row: "60;20;1,69;..." -> 1.69 deg at 0.02 s
    s = log.streams["table"]
    assert s.time_s[1] == pytest.approx(0.02)
    assert s.fields["pitch_rad"][1] == pytest.approx(math.radians(1.69))


@needs_data
def test_resample_px4_one_time_base(px4):
    out = px4.resample(100.0, fields=["roll_sp_rad", "roll_rad", "roll_rate_sp_rad_s"])
    t = out["time_s"]
    lo = max(px4.streams[s].time_s[0] for s in
             ("vehicle_attitude", "vehicle_attitude_setpoint", "vehicle_rates_setpoint"))
    assert t[0] == lo
    np.testing.assert_array_equal(t, lo + np.arange(t.size) / 100.0)  # k*dt exactly
    assert all(out[k].shape == t.shape for k in out)
    att = px4.streams["vehicle_attitude"]
    np.testing.assert_allclose(out["roll_rad"], np.interp(t, att.time_s, att.fields["roll_rad"]))
