"""Corrupt, truncated and implausible logs: validated timestamps, notes, clean stdout.

The damaged files are made in tmp_path from the real PX4 sample (../shared/data; skipped when
absent) and from small DataFlash logs written record by record.
"""
from __future__ import annotations

import json
import random
import struct
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cases import shared_data
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.logs import read_log
from rotortune.logs.log import MAX_DURATION_S, clean_streams

runner = CliRunner()
HUGE_US = 60_798_594_980 * 10**6  # the duration, as a timestamp in us


def _px4() -> bytes:
    return shared_data("logs", "px4", "sample.ulg").read_bytes()


def _messages(data: bytes) -> list[tuple[int, int, str]]:
    """(offset, body size, type) of every whole ULog message after the 16-byte header."""
    out, pos = [], 16
    while pos + 3 <= len(data):
        size, kind = struct.unpack_from("<HB", data, pos)
        if pos + 3 + size > len(data):
            break
        out.append((pos, size, chr(kind)))
        pos += 3 + size
    return out


def _attitude_data(data: bytes) -> list[int]:
    """Offsets of the vehicle_attitude data messages (subscription id 0 in the sample)."""
    subs = {struct.unpack_from("<H", data, p + 4)[0]: data[p + 6:p + 3 + s].decode()
            for p, s, k in _messages(data) if k == "A"}
    att = next(i for i, name in subs.items() if name == "vehicle_attitude")
    return [p for p, _, k in _messages(data)
            if k == "D" and struct.unpack_from("<H", data, p + 3)[0] == att]


def _set_timestamp(data: bytearray, offset: int, t_us: int) -> None:
    struct.pack_into("<Q", data, offset + 5, t_us)  # header (3), msg_id (2), timestamp


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


def _assert_plausible(log) -> None:
    assert 0 < log.duration_s < 70
    for name, s in log.streams.items():
        assert np.all(np.diff(s.time_s) >= 0), name
        assert s.time_s[0] >= 0 and s.time_s[-1] < 70, name


def test_px4_huge_timestamp_is_dropped_with_a_note(tmp_path):
    data = bytearray(_px4())
    att = _attitude_data(data)
    _set_timestamp(data, att[len(att) // 2], HUGE_US)
    log = read_log(_write(tmp_path, "huge.ulg", data))
    _assert_plausible(log)
    assert 68 < log.duration_s < 70
    assert log.streams["vehicle_attitude"].n == 6461 - 1
    assert any(n.startswith("vehicle_attitude: dropped 1 sample") and "beyond the last "
               "plausible time" in n for n in log.notes), log.notes


def test_px4_huge_last_timestamp_is_dropped(tmp_path):
    data = bytearray(_px4())
    _set_timestamp(data, _attitude_data(data)[-1], 2**63)
    log = read_log(_write(tmp_path, "last.ulg", data))
    assert 68 < log.duration_s < 70
    assert log.streams["vehicle_attitude"].n == 6461 - 1
    assert any("vehicle_attitude" in n and "beyond" in n for n in log.notes)


def test_px4_timestamp_out_of_order_is_dropped(tmp_path):
    data = bytearray(_px4())
    att = _attitude_data(data)
    t_first = struct.unpack_from("<Q", data, att[0] + 5)[0]
    _set_timestamp(data, att[len(att) // 2], t_first + 1_000_000)  # 1 s in, mid-log
    log = read_log(_write(tmp_path, "order.ulg", data))
    _assert_plausible(log)
    assert log.streams["vehicle_attitude"].n == 6461 - 1
    assert "vehicle_attitude: dropped 1 sample with timestamps out of order" in log.notes


def test_px4_flipped_bytes_read_with_notes(tmp_path):
    data = bytearray(_px4())
    start = next(p for p, _, k in _messages(data) if k == "D")
    rng = random.Random(0)
    for _ in range(200):
        data[rng.randrange(start, len(data))] = rng.randrange(256)
    log = read_log(_write(tmp_path, "flipped.ulg", data))
    _assert_plausible(log)  # not 14.8 million years
    assert "corrupt log: pyulog found damaged messages and skipped them" in log.notes
    assert any(n.startswith("pyulog: ") for n in log.notes)  # its chatter, as notes
    assert any("dropped" in n and "beyond the last plausible time" in n for n in log.notes)


def test_px4_truncated_inside_a_message(tmp_path):
    data = _px4()
    pos, size, _ = _messages(data)[len(_messages(data)) // 2]
    log = read_log(_write(tmp_path, "cut.ulg", data[:pos + 3 + size // 2]))
    _assert_plausible(log)
    assert 20 < log.duration_s < 50
    assert any(n.startswith("truncated log: the file ends inside a message")
               for n in log.notes), log.notes


@pytest.mark.parametrize("where", ["before_data", "in_header", "in_definitions"])
def test_px4_nothing_usable_is_an_input_error(tmp_path, where):
    data = _px4()
    first_data = next(p for p, _, k in _messages(data) if k == "D")
    cut = {"before_data": first_data, "in_header": 12, "in_definitions": 200}[where]
    with pytest.raises(InputError) as exc:
        read_log(_write(tmp_path, f"{where}.ulg", data[:cut]))
    assert f"{where}.ulg" in str(exc.value)
    if where == "in_definitions":
        assert "truncated log: the file ends inside a message" in str(exc.value)


def test_cli_json_stdout_is_only_json(tmp_path):
    data = bytearray(_px4())
    start = next(p for p, _, k in _messages(data) if k == "D")
    rng = random.Random(0)
    for _ in range(200):
        data[rng.randrange(start, len(data))] = rng.randrange(256)
    path = _write(tmp_path, "flipped.ulg", data)
    r = runner.invoke(app, ["log", "info", str(path), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)  # no pyulog "Warning: ..." lines around it
    assert "Warning" not in r.stdout.split("{", 1)[0]
    assert 0 < d["duration_s"] < 70
    assert "corrupt log: pyulog found damaged messages and skipped them" in d["notes"]
    assert any(n.startswith("pyulog: Warning") for n in d["notes"])
    assert any("beyond the last plausible time" in n for n in d["notes"])


def test_cli_no_usable_data_exits_1_with_one_message(tmp_path):
    data = _px4()
    first_data = next(p for p, _, k in _messages(data) if k == "D")
    path = _write(tmp_path, "empty.ulg", data[:first_data])
    r = runner.invoke(app, ["log", "info", str(path), "--json"])
    assert r.exit_code == 1
    assert r.stdout == ""
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "empty.ulg" in lines[0], lines


# --------------------------------------------------------------------------- DataFlash
def _record(msg_id: int, fmt: str, *values) -> bytes:
    return bytes.fromhex("a395") + bytes([msg_id]) + struct.pack("<" + fmt, *values)


def _fmt_record(msg_id: int, name: bytes, fmt: str, columns: bytes) -> bytes:
    length = 3 + struct.calcsize("<" + fmt.replace("N", "16s"))
    return _record(128, "BB4s16s64s", msg_id, length, name, fmt.encode(), columns)


def _dataflash(times_us: list[int]) -> bytes:
    return (_fmt_record(64, b"PARM", "QNf", b"TimeUS,Name,Value")
            + _fmt_record(65, b"ATT", "Qff", b"TimeUS,Roll,DesRoll")
            + _record(64, "Q16sf", 1_000_000, b"ATC_RAT_RLL_P", 0.135)
            + b"".join(_record(65, "Qff", t, 0.1, 1.0) for t in times_us))


def test_dataflash_timeus_validated(tmp_path):
    times = [1_000_000 + 2500 * k for k in range(400)]  # 1 s at 400 Hz
    times[100] = 2**62  # far beyond
    times[200] = 1_000_000  # back to the start: out of order
    log = read_log(_write(tmp_path, "bad.bin", _dataflash(times)))
    att = log.streams["ATT"]
    assert att.n == 398 and np.all(np.diff(att.time_s) >= 0)
    assert log.duration_s == pytest.approx(0.9975)
    assert any(n.startswith("ATT: dropped 1 sample with TimeUS values beyond") for n in log.notes)
    assert "ATT: dropped 1 sample with TimeUS values out of order" in log.notes


def test_dataflash_all_timeus_implausible_is_an_input_error(tmp_path):
    times = [1_000_000 + k * 10**11 for k in range(5)]  # a day apart each: 4 days
    with pytest.raises(InputError, match="days.bin: implausible TimeUS values"):
        read_log(_write(tmp_path, "days.bin", _dataflash(times)))


def test_clean_logs_get_no_timestamp_notes(tmp_path):
    log = read_log(_write(tmp_path, "ok.bin", _dataflash([10**6 + 2500 * k for k in range(50)])))
    assert log.streams["ATT"].n == 50
    assert not any("dropped" in n or "plausible" in n for n in log.notes)


def test_clean_streams_rules():
    notes: list[str] = []
    t = np.r_[np.arange(100) * 0.01, 1e12]
    s = clean_streams({"a": (t, {"x": t}), "b": (np.array([5e11]), {"x": np.zeros(1)})},
                      0.0, notes)
    assert list(s) == ["a"] and s["a"].n == 100
    assert "b: no sample with plausible timestamps left: stream dropped" in notes
    # spans far apart with data in each: only the largest is kept, within MAX_DURATION_S
    notes = []
    t = np.r_[np.arange(200) * 0.01, 4 * MAX_DURATION_S + np.arange(100) * 0.01]
    s = clean_streams({"a": (t, {"x": t})}, 0.0, notes)
    assert s["a"].n == 200 and any("only the largest stretch" in n for n in notes)
