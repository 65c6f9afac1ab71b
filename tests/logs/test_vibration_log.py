"""High-rate gyro recordings read at their own rate: PX4 sensor_gyro_fifo, ArduPilot's batch
sampler, CSV; the real PX4 and ArduPilot samples (../shared/data; skipped when absent); the
errors for a log without a gyro or a throttle.

The ULog and DataFlash files are written message by message (tests/spoolup.py) and read back
by pyulog and pymavlink, so the unpacking is checked against the samples that went in.
"""
from __future__ import annotations

import struct

import numpy as np
import pytest

from cases import shared_data
from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.logs.vibration import MIN_BLOCK_SAMPLES, blocks_from_samples, read_vibration_log
from spoolup import spoolup, write_csv, write_dataflash, write_ulog


@pytest.fixture(scope="module")
def falcon():
    return load_vehicle("falcon-v5")


@pytest.fixture(scope="module")
def short(falcon):
    return spoolup(falcon, levels=(0.4, 0.6), hold_s=1.0)


def test_fifo_samples_come_back_at_their_times(tmp_path, short):
    scale = 1e-4
    log = read_vibration_log(write_ulog(short, tmp_path / "s.ulg", scale=scale))
    assert log.gyro_source == "sensor_gyro_fifo" and len(log.blocks) == 1
    b = log.blocks[0]
    n = short.time_s.size // 4 * 4
    assert b.n == n and b.rate_hz == pytest.approx(2000.0, rel=1e-9)
    # ULog time is from the header's timestamp (0): the first sample was at 1 s
    assert b.t0_s == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(b.xyz_rad_s, short.gyro[:n], atol=scale / 2 + 1e-12)
    assert log.throttle.kind == "pwm_us" and log.throttle.outputs == tuple(range(8))
    np.testing.assert_allclose(log.voltage[1], short.voltage_v, rtol=1e-6)


def test_fifo_gap_starts_a_new_block(tmp_path, short):
    data = bytearray(write_ulog(short, tmp_path / "s.ulg").read_bytes())
    pos, kept, dropped = 16, [], 0
    while pos < len(data):  # drop the 100th gyro message (subscription 0)
        size, kind = struct.unpack_from("<HB", data, pos)
        msg = data[pos:pos + 3 + size]
        is_gyro = chr(kind) == "D" and struct.unpack_from("<H", msg, 3)[0] == 0
        dropped += is_gyro
        if not (is_gyro and dropped == 100):
            kept.append(bytes(msg))
        pos += 3 + size
    path = tmp_path / "gap.ulg"
    path.write_bytes(bytes(data[:16]) + b"".join(kept))
    log = read_vibration_log(path)
    assert [blk.n for blk in log.blocks] == [99 * 4, short.time_s.size // 4 * 4 - 100 * 4]
    assert log.blocks[1].t0_s - log.blocks[0].t0_s == pytest.approx(100 * 4 / 2000.0)


def test_batch_sampler_batches_are_blocks(tmp_path, falcon):
    s = spoolup(falcon, levels=(0.5,), hold_s=2.5)
    mul = 938.0
    log = read_vibration_log(write_dataflash(s, tmp_path / "s.bin", mul=mul, per_level=2))
    assert log.gyro_source == "ISBH/ISBD" and [b.n for b in log.blocks] == [1024, 1024]
    first = (s.time_s.size - 2048) // 2
    assert log.blocks[0].t0_s == pytest.approx(first / 2000.0, abs=1e-6)  # from RCOU's start
    np.testing.assert_allclose(log.blocks[0].xyz_rad_s, s.gyro[first:first + 1024],
                               atol=0.5 / mul + 1e-12)
    assert log.throttle.source == "RCOU" and log.throttle.kind == "pwm_us"


def test_real_ardupilot_batch_sampler():
    """The real ArduPilot sample holds one gyro batch (ISBH N 0, 1024 samples at 2000.3 Hz,
    mul 938) of which 18 ISBD records (576 samples) made it into the file."""
    from pymavlink import DFReader

    path = shared_data("logs", "ardupilot", "backend_log_80k.bin")
    log = read_vibration_log(path)
    assert log.gyro_source == "ISBH/ISBD" and len(log.blocks) == 1
    b = log.blocks[0]
    assert b.n == 576 and b.rate_hz == pytest.approx(2000.315, abs=1e-3)
    reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    first = reader.recv_match(type="ISBD")
    np.testing.assert_allclose(b.xyz_rad_s[:32, 0], np.asarray(first.x, float) / 938.0)
    assert float(np.abs(b.xyz_rad_s).max()) < 35.0  # inside the +-2000 deg/s range
    assert log.throttle.source == "RCOU" and set(log.throttle.values.ravel()) == {1120.0}


def test_real_px4_sample_falls_back_to_sensor_combined():
    """The real PX4 sample has no sensor_gyro_fifo or sensor_gyro: sensor_combined at
    ~248 Hz, said in a note; its actuator_outputs (900 us, disarmed) is the throttle."""
    log = read_vibration_log(shared_data("logs", "px4", "sample.ulg"))
    assert log.gyro_source == "sensor_combined"
    assert log.rate_hz == pytest.approx(248.5, abs=0.5)
    assert sum(b.n for b in log.blocks) > 15000
    assert any("sensor_combined" in n and "not seen" in n for n in log.notes)
    assert log.throttle.source == "actuator_outputs"


def test_csv_through_a_mapping(tmp_path, short):
    path, cols = write_csv(short, tmp_path / "s.csv")
    log = read_vibration_log(path, cols)
    assert log.gyro_source == "table" and log.blocks[0].n == short.time_s.size
    np.testing.assert_allclose(log.blocks[0].xyz_rad_s, short.gyro, atol=1e-7)
    assert log.throttle.kind == "pwm_us" and log.throttle.outputs == tuple(range(8))


def test_no_gyro_or_throttle_is_named(tmp_path, short):
    no_gyro = write_ulog(short, tmp_path / "nogyro.ulg", with_gyro=False)
    with pytest.raises(InputError, match="sensor_gyro_fifo, sensor_gyro, sensor_combined") as e:
        read_vibration_log(no_gyro)
    assert e.value.file == str(no_gyro)
    no_out = write_ulog(short, tmp_path / "noout.ulg", with_outputs=False)
    with pytest.raises(InputError, match="throttle.*actuator_outputs, actuator_motors") as e:
        read_vibration_log(no_out)
    assert "noout.ulg" in str(e.value)
    path, cols = write_csv(short, tmp_path / "s.csv", every=10)
    gyro_only = ",".join(c for c in cols.split(",") if not c.startswith("motor_"))
    with pytest.raises(InputError, match="motor_N columns"):
        read_vibration_log(path, gyro_only)
    motors_only = ",".join(c for c in cols.split(",") if "_rate=" not in c)
    with pytest.raises(InputError, match="roll_rate, pitch_rate and yaw_rate"):
        read_vibration_log(path, motors_only)
    with pytest.raises(InputError, match="column mapping"):
        read_vibration_log(path)


def test_blocks_split_at_gaps_and_drop_short_runs():
    t = np.r_[np.arange(200) / 1000.0, 0.5 + np.arange(10) / 1000.0,
              1.0 + np.arange(100) / 1000.0]
    blocks = blocks_from_samples(t, np.zeros((t.size, 3)))
    assert [b.n for b in blocks] == [200, 100] and 10 < MIN_BLOCK_SAMPLES
    assert [b.t0_s for b in blocks] == [0.0, 1.0]


def test_sensor_gyro_and_actuator_motors(tmp_path, short):
    params = {f"PWM_MAIN_MIN{m + 1}": 1100 for m in range(8)} | {
        f"PWM_MAIN_MAX{m + 1}": 1900 for m in range(8)}
    log = read_vibration_log(write_ulog(short, tmp_path / "g.ulg", gyro="sensor_gyro",
                                        throttle="motors", params=params))
    assert log.gyro_source == "sensor_gyro" and log.blocks[0].n == short.time_s.size
    np.testing.assert_allclose(log.blocks[0].xyz_rad_s, short.gyro, rtol=1e-6, atol=1e-9)
    assert log.throttle.kind == "command" and log.parameters["PWM_MAIN_MIN3"] == 1100
    assert any("sensor_gyro at 2000 Hz" in n for n in log.notes)


@pytest.mark.parametrize("gyro, source", [("gyr", "GYR"), ("imu", "IMU")])
def test_ardupilot_fast_gyro_and_ctun(tmp_path, short, gyro, source):
    log = read_vibration_log(write_dataflash(short, tmp_path / "g.bin", gyro=gyro, ctun=True))
    assert log.gyro_source == source and len(log.blocks) == 1
    np.testing.assert_allclose(log.blocks[0].xyz_rad_s, short.gyro, rtol=1e-6, atol=1e-9)
    assert log.blocks[0].rate_hz == pytest.approx(2000.0, rel=1e-6)
    assert log.throttle.source == "CTUN.ThO" and log.throttle.kind == "thrust"
    assert any("IMU at 2000 Hz" in n for n in log.notes) == (gyro == "imu")


def test_batch_numbers_that_wrap_keep_their_own_data(tmp_path, falcon):
    """ISBH.N is a uint16 that wraps on long logs: each ISBD belongs to the latest header of
    its N (here every batch is N 0)."""
    s = spoolup(falcon, levels=(0.5,), hold_s=2.5)
    log = read_vibration_log(write_dataflash(s, tmp_path / "w.bin", per_level=2, wrap=1))
    first = (s.time_s.size - 2048) // 2
    assert [b.n for b in log.blocks] == [1024, 1024]
    for k, b in enumerate(log.blocks):
        a = first + 1024 * k
        np.testing.assert_allclose(b.xyz_rad_s, s.gyro[a:a + 1024], atol=0.5 / 938 + 1e-12)


def test_post_filter_sources_are_said(tmp_path, short):
    log = read_vibration_log(write_dataflash(short, tmp_path / "p.bin", per_level=1,
                                             params={"INS_LOG_BAT_OPT": 2.0}))
    assert any("post-filter batches" in n for n in log.notes)
    log = read_vibration_log(write_dataflash(short, tmp_path / "i.bin", gyro="imu"))
    assert any("IMU holds the filtered gyro" in n for n in log.notes)


def _decoded_both_ways(path):
    """The records through the numpy gather and through pymavlink's own decoding."""
    from pymavlink import DFReader

    from rotortune.logs import vibration

    fast = vibration._records_fast(DFReader.DFReader_binary(str(path), zero_time_base=False))
    slow = vibration._records(_NoIndex(DFReader.DFReader_binary(str(path),
                                                                zero_time_base=False)))
    return fast, slow


class _NoIndex:
    """A reader without pymavlink's index: `_records` decodes message by message."""

    def __init__(self, reader):
        self._reader = reader

    def __getattr__(self, name):
        if name == "offsets":
            raise AttributeError(name)
        return getattr(self._reader, name)


@pytest.mark.parametrize("which", ["real", "batches", "gyr"])
def test_numpy_gather_equals_pymavlink(tmp_path, short, which):
    if which == "real":
        path = shared_data("logs", "ardupilot", "backend_log_80k.bin")
    else:
        path = write_dataflash(short, tmp_path / "x.bin", gyro="isb" if which == "batches"
                               else "gyr", ctun=which == "gyr", per_level=1,
                               params={"MOT_SPIN_MIN": 0.12})
    fast, slow = _decoded_both_ways(path)
    assert fast is not None and slow["notes"] == []
    for name in ("GYR", "IMU", "RCOU", "CTUN", "BAT"):
        np.testing.assert_array_equal(np.asarray(fast[name], float).reshape(-1),
                                      np.asarray(slow[name], float).reshape(-1))
    assert fast["ISBH"] == slow["ISBH"]
    assert [(a[0], a[1]) for a in fast["ISBD"]] == [(b[0], b[1]) for b in slow["ISBD"]]
    for a, b in zip(fast["ISBD"], slow["ISBD"]):
        np.testing.assert_array_equal(np.stack(a[2:]), np.stack(b[2:]))
    assert fast["PARM"].keys() == slow["PARM"].keys()
    assert all(fast["PARM"][k] == pytest.approx(v, rel=1e-6) for k, v in slow["PARM"].items())
    assert len(fast["PARM"]) == {"real": 1077, "batches": 1, "gyr": 1}[which]
