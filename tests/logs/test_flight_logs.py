"""Flight logs as they really are (issue 12): each problem seen on real PX4 and ArduPilot logs,
on a small synthetic log written byte by byte or as a table."""
import math
import struct

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.logs import read_log
from rotortune.verify.compare import compare
from rotortune.verify.replay import replay_scenario


def message(kind: str, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), ord(kind)) + body


class ULogWriter:
    """A minimal ULog file: header, formats, subscriptions (topic, instance), data."""

    def __init__(self, start_us: int = 0):
        self.header = b"ULog" + bytes([1, 0x12, 0x35, 1]) + struct.pack("<Q", start_us)
        self.definitions: list[bytes] = []  # the formats: all before the first subscription
        self.subscriptions: list[bytes] = []
        self.records: list[bytes] = []
        self.formats: dict[str, str] = {}

    def topic(self, name: str, fields: str, pack: str, instance: int = 0) -> int:
        if name not in self.formats:
            self.formats[name] = pack
            self.definitions.append(message("F", f"{name}:uint64_t timestamp;{fields}".encode()))
        msg_id = len(self.subscriptions)
        self.subscriptions.append(message("A", struct.pack("<BH", instance, msg_id)
                                          + name.encode()))
        return msg_id

    def data(self, msg_id: int, name: str, t_us: int, *values) -> None:
        self.records.append(message("D", struct.pack("<HQ" + self.formats[name], msg_id, t_us,
                                                     *values)))

    def write(self, path):
        path.write_bytes(b"".join([self.header, *self.definitions, *self.subscriptions,
                                   *self.records]))
        return path


def quaternion(roll=0.0, pitch=0.0, yaw=0.0):
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    return w, x, y, z


def attitude_log(tmp_path, n=200, rate_hz=100, start_us=1_000_000, armed_from=None,
                 name="flight.ulg"):
    """A ULog of attitude and attitude setpoint (a roll step), and vehicle_status arming."""
    w = ULogWriter(start_us)
    att = w.topic("vehicle_attitude", "float[4] q;", "4f")
    sp = w.topic("vehicle_attitude_setpoint", "float[4] q_d;", "4f")
    st = w.topic("vehicle_status", "uint8_t arming_state;uint8_t nav_state;", "BB")
    for k in range(n):
        t = start_us + int(k * 1e6 / rate_hz)
        roll = 0.1 * (1 - math.exp(-k / 20)) if k > 10 else 0.0
        w.data(att, "vehicle_attitude", t, *quaternion(roll))
        w.data(sp, "vehicle_attitude_setpoint", t, *quaternion(0.1 if k > 10 else 0.0))
        if k % 10 == 0:
            armed = armed_from is not None and k >= armed_from
            w.data(st, "vehicle_status", t, 2 if armed else 1, 2)
    return w.write(tmp_path / name)


def test_heading_across_north_is_unwrapped_before_it_is_resampled(tmp_path):
    # a heading swinging 350 -> 10 -> 350 deg, logged at 5 Hz, resampled at 100 Hz
    t = np.arange(0, 10, 0.2)
    true = np.deg2rad(5 * np.sin(2 * np.pi * t / 5))  # about north
    rows = ["t,yaw,yaw_sp"] + [f"{a:.3f},{np.rad2deg(y) % 360:.6f},{np.rad2deg(y) % 360:.6f}"
                               for a, y in zip(t, true)]
    path = tmp_path / "heading.csv"
    path.write_text("\n".join(rows) + "\n")
    log = read_log(path, "time=t:s,yaw=yaw:deg,yaw_sp=yaw_sp:deg")
    data = log.resample(100.0, fields=["yaw_rad"])
    want = np.interp(data["time_s"], t, true)
    err = np.rad2deg(np.angle(np.exp(1j * (data["yaw_rad"] - want))))
    assert np.max(np.abs(err)) < 1e-6  # interpolating the wrapped values sweeps ~350 deg
    assert np.max(np.abs(np.diff(np.rad2deg(data["yaw_rad"])))) < 1.0


def test_ulog_instance_that_carries_the_data_is_read(tmp_path):
    w = ULogWriter(0)
    stub = w.topic("vehicle_attitude", "float[4] q;", "4f", instance=0)
    real = w.topic("vehicle_attitude", "float[4] q;", "4f", instance=1)
    for k in range(3):  # instance 0: a stub of empty samples
        w.data(stub, "vehicle_attitude", 4000 * k, 0.0, 0.0, 0.0, 0.0)
    for k in range(50):
        w.data(real, "vehicle_attitude", 4000 * k, *quaternion(roll=0.2))
    log = read_log(w.write(tmp_path / "multi.ulg"))
    s = log.streams["vehicle_attitude"]
    assert s.n == 50 and np.allclose(s.fields["roll_rad"], 0.2, atol=1e-6)
    assert any("vehicle_attitude: instance 1 read" in n for n in log.notes)


def test_samples_stamped_before_the_log_start_are_dropped(tmp_path):
    w = ULogWriter(100_000_000)  # the log starts at 100 s on the board's clock
    att = w.topic("vehicle_attitude", "float[4] q;", "4f")
    gyro = w.topic("sensor_gyro", "float x;float y;float z;", "3f")
    for k in range(30):  # a clock that had not started: 30 gyro samples from 0 s
        w.data(gyro, "sensor_gyro", 10_000 * k, 0.0, 0.0, 0.0)
    for k in range(500):  # 5 s of attitude and gyro
        t = 100_000_000 + 10_000 * k
        w.data(att, "vehicle_attitude", t, *quaternion())
        w.data(gyro, "sensor_gyro", t, 0.5, 0.0, 0.0)
    log = read_log(w.write(tmp_path / "early.ulg"))
    assert log.duration_s == pytest.approx(4.99)  # not 104.99
    assert any("sensor_gyro: dropped 30 samples with timestamps before the log's start" in n
               for n in log.notes)
    # and with no vehicle_angular_velocity, the raw gyro is the rate source, said so
    assert log.find("roll_rate_rad_s")[0] == "sensor_gyro"
    assert np.allclose(log.streams["sensor_gyro"].fields["roll_rate_rad_s"], 0.5)
    assert any("body rates from sensor_gyro" in n for n in log.notes)


def test_disarmed_stretches_are_warned_and_left_out_of_the_comparison(tmp_path):
    kruk = load_vehicle("kruk")
    log = read_log(attitude_log(tmp_path, armed_from=100))
    rp = replay_scenario(log, kruk, plant="full")
    warning = [n for n in rp.notes if n.startswith("warning: disarmed for")]
    assert warning and "50%" in warning[0]
    keep = rp.mask["roll"]
    # armed from the status sample at 1.0 s on, held until the next
    assert not keep[rp.time < 0.99].any() and keep[rp.time > 1.0].all()
    # the comparison counts only the armed samples: an error made while disarmed is ignored
    sim = rp.measured["roll"].copy()
    sim[rp.time < 0.5] += 1.0
    c = compare(rp.time, rp.setpoint, rp.measured, {**rp.measured, "roll": sim},
                mask=rp.mask)
    assert c.metrics["roll"].rmse == pytest.approx(0.0, abs=1e-12)
    assert c.metrics["roll"].samples == int(keep.sum())
    # disarmed throughout (the shared sample log's case): compared whole, with a warning
    rp = replay_scenario(read_log(attitude_log(tmp_path, name="idle.ulg")), kruk, plant="full")
    assert "roll" not in rp.mask
    assert any("disarmed through the whole window" in n for n in rp.notes)


def test_nan_altitude_setpoint_skips_the_axis_and_manual_stretches_are_left_out(tmp_path):
    kruk = load_vehicle("kruk")
    rows = ["t,roll,roll_sp,alt,alt_sp"]
    for k in range(300):
        sp = "nan" if k < 100 else "2.0"  # manual for the first second: no altitude setpoint
        rows.append(f"{k / 100:.2f},0.0,0.0,{2.0 - 0.001 * k:.4f},{sp}")
    path = tmp_path / "alt.csv"
    path.write_text("\n".join(rows) + "\n")
    cols = "time=t:s,roll=roll:deg,roll_sp=roll_sp:deg,altitude=alt:m,altitude_sp=alt_sp:m"
    rp = replay_scenario(read_log(path, cols), kruk, plant="full")
    assert set(rp.axes) == {"roll", "vertical"}
    keep = rp.mask["vertical"]
    assert not keep[rp.time < 0.99].any() and keep[rp.time > 1.01].all()
    assert any(n.startswith("vertical: compared on the") for n in rp.notes)
    # NaN all through: the axis is skipped with a note, the rest is still replayed
    path.write_text("\n".join(r if i == 0 else r.rsplit(",", 1)[0] + ",nan"
                              for i, r in enumerate(rows)) + "\n")
    rp = replay_scenario(read_log(path, cols), kruk, plant="full")
    assert rp.axes == ("roll",)
    assert any(n.startswith("vertical: the setpoint is NaN") and "skipped" in n
               for n in rp.notes)
    # asked for by --axis, a NaN axis is an error naming the field
    with pytest.raises(InputError, match="altitude_sp_m"):
        replay_scenario(read_log(path, cols), kruk, plant="full", axis="vertical")


def test_betaflight_blackbox_is_refused_by_name(tmp_path):
    path = tmp_path / "LOG00001.BFL"
    path.write_bytes(b"H Product:Blackbox flight data recorder by Nicholas Sherlock\n"
                     b"H Data version:2\nH I interval:1\n" + bytes(range(256)))
    with pytest.raises(InputError, match="Betaflight.*blackbox") as exc:
        read_log(path)
    assert "unknown" not in str(exc.value) and "LOG00001.BFL" in str(exc.value)


def test_axis_selects_the_compared_axes(tmp_path):
    from rotortune.verify import verify

    rows = ["t,roll,roll_sp,pitch,pitch_sp,alt,alt_sp"] + [
        f"{k / 100:.2f},0.0,{1.0 if k > 20 else 0.0},0.0,0.0,2.0,2.0" for k in range(100)]
    path = tmp_path / "three.csv"
    path.write_text("\n".join(rows) + "\n")
    cols = ("time=t:s,roll=roll:deg,roll_sp=roll_sp:deg,pitch=pitch:deg,pitch_sp=pitch_sp:deg,"
            "altitude=alt:m,altitude_sp=alt_sp:m")
    r = verify("kruk", path, columns=cols, plant="full", axis=("roll", "vertical"))
    assert set(r.comparison.metrics) == {"roll", "vertical"}
    assert set(r.replay.axes) == {"roll", "pitch", "vertical"}  # all replayed, two compared
    with pytest.raises(InputError, match="--axis yaw"):
        verify("kruk", path, columns=cols, plant="full", axis=("roll", "yaw"))
