"""`Log`, `Stream`, format detection and input errors, on small synthetic files."""
from __future__ import annotations

import numpy as np
import pytest

from rotortune.core.errors import InputError
from rotortune.logs import Log, LogColumns, Stream, detect_format, read_log


def make_log() -> Log:
    t_a = np.arange(0, 101) * 0.01  # 100 Hz, 0..1 s
    t_b = 0.25 + np.arange(0, 31) * 0.02  # 50 Hz, 0.25..0.85 s
    a = Stream.from_arrays(t_a, {"roll_rad": 2 * t_a})
    b = Stream.from_arrays(t_b, {"roll_sp_rad": 3 * t_b})
    return Log(source="x", format="csv", streams={"a": a, "b": b})


def test_stream_rate_and_gaps():
    t = np.r_[np.arange(10) * 0.1, 2.0 + np.arange(5) * 0.1]
    s = Stream.from_arrays(t, {"x": t})
    assert s.rate_hz == pytest.approx(10)
    assert len(s.gaps) == 1
    assert s.gaps[0] == pytest.approx((0.9, 1.1))


def test_resample_overlap_exact_time_base():
    log = make_log()
    out = log.resample(40.0)
    t = out["time_s"]
    np.testing.assert_array_equal(t, 0.25 + np.arange(t.size) / 40.0)
    assert t[-1] <= 0.85 + 1e-12 and t.size == 25
    np.testing.assert_allclose(out["roll_rad"], 2 * t)
    np.testing.assert_allclose(out["roll_sp_rad"], 3 * t)
    win = log.resample(10.0, t0=0.5, t1=0.7, fields=["a.roll_rad"])
    np.testing.assert_allclose(win["time_s"], [0.5, 0.6, 0.7])
    assert log.axes() == {"roll": ("roll_sp_rad", "roll_rad")}


def test_resample_errors():
    log = make_log()
    with pytest.raises(InputError, match="no field 'pitch_rad'"):
        log.resample(10.0, fields=["pitch_rad"])
    with pytest.raises(InputError, match="do not overlap"):
        log.resample(10.0, t0=2.0)


def test_empty_file(tmp_path):
    p = tmp_path / "empty.ulg"
    p.write_bytes(b"")
    with pytest.raises(InputError, match="empty log file") as e:
        read_log(p)
    assert e.value.file == str(p)


def test_random_bytes(tmp_path):
    p = tmp_path / "noise.bin"
    p.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(InputError, match="unknown log format") as e:
        read_log(p)
    assert str(p) in str(e.value)


def test_dataflash_magic_then_garbage(tmp_path):
    p = tmp_path / "bad.bin"
    p.write_bytes(b"\xa3\x95"
                  + np.random.default_rng(1).integers(0, 256, 2000, dtype=np.uint8).tobytes())
    with pytest.raises(InputError) as e:  # nothing usable, but it must end, not hang
        read_log(p)
    assert e.value.file == str(p)


def test_bad_ulog(tmp_path):
    p = tmp_path / "bad.ulg"
    p.write_bytes(b"ULog\x01\x12\x35" + b"\x00" * 20)
    with pytest.raises(InputError) as e:
        read_log(p)
    assert e.value.file == str(p)


def test_csv_needs_mapping(tmp_path):
    p = tmp_path / "log.csv"
    p.write_text("t;angle\n0;1,5\n20;2,5\n")
    assert detect_format(p) == "csv"
    with pytest.raises(InputError, match="column mapping"):
        read_log(p)
    log = read_log(p, columns="time=t:ms,roll=angle:deg")
    np.testing.assert_allclose(log.streams["table"].fields["roll_rad"], np.radians([1.5, 2.5]))


def test_csv_missing_column_and_bad_cell(tmp_path):
    p = tmp_path / "log.csv"
    p.write_text("time,roll\n0,0.1\n0.01,oops\n")
    with pytest.raises(InputError, match="no column 'pitch'") as e:
        read_log(p, columns="time=time:s,pitch=pitch:rad")
    assert e.value.column == "pitch"
    with pytest.raises(InputError, match="not a number") as e:
        read_log(p, columns="time=time:s,roll=roll:rad")
    assert e.value.line == 3 and e.value.column == "roll"


def test_mapping_errors():
    with pytest.raises(InputError, match="needs a 'time'"):
        LogColumns.parse("roll=r:deg")
    with pytest.raises(InputError, match="unknown log quantity"):
        LogColumns.parse("time=t:s,rol=r:deg")
    with pytest.raises(InputError, match="unit 'furlong'"):
        LogColumns.parse("time=t:s,roll=r:furlong")
    cols = LogColumns.parse("time=t:ms,motor_0=m0:us,altitude=h:cm")
    assert LogColumns.factor("altitude", "cm") == ("altitude_m", 0.01)
    assert cols.mapping["motor_0"] == ("m0", "us")


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such log file"):
        read_log(tmp_path / "nope.ulg")
