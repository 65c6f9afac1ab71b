"""Bench files as rigs write them, end to end through `rotortune bench fit` (issue 13).

A preamble line, a Windows-1252 header, a run that broke off and restarted, a sweep to
2200 us and no torque cell, each noted in the fit report's assumptions; the real RCbenchmark
1520 recordings (../shared/data) rewritten the way another bench PC would write them read back
to the same numbers as the originals.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cases import shared_data
from rotortune.bench.data import load_bench
from rotortune.cli import app

runner = CliRunner()
HEADER = "Time (s),ESC signal (µs),Thrust (gf),Voltage (V),Current (A),Motor temperature (°C)"


def sweep(signals, volt, t0=0.0, dead=False):
    """Rows of a sweep; `dead`: the ESC has cut out (thrust and current collapsed)."""
    rows = []
    for k, us in enumerate(signals):
        d = (us - 1000) / 1200
        f, i = (2.0, 0.1) if dead else (900 * d * d * volt / 12, 0.5 + 25 * d ** 3)
        rows.append(f"{t0 + 2 * k:g},{us:g},{f:.5g},{volt - 0.4 * d:.4g},{i:.4g},"
                    f"{25 + 10 * d:.3g}")
    return rows


def rig_file(path, volt):
    """A 1000-2200 us sweep whose ESC cuts out at 1900 us, re-armed and swept again."""
    up = list(range(1050, 2201, 50))
    first = sweep(up[:17], volt)  # to 1850 us
    cut = sweep([1900, 1950], volt, t0=40, dead=True)
    rows = first + cut + sweep(up, volt, t0=60)
    text = "Time: 2024-05-01 10:22\n" + "\n".join([HEADER, *rows]) + "\n"
    path.write_bytes(text.encode("cp1252"))
    return path


def test_bench_fit_reports_what_it_assumed(tmp_path):
    files = [rig_file(tmp_path / f"rig_{v}v.csv", v) for v in (11.1, 12.6)]
    r = runner.invoke(app, ["bench", "fit", *map(str, files), "--out",
                            str(tmp_path / "m.json"), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    a = s["assumptions"]
    assert s["rows"] == 2 * (17 + 24)
    assert any(x.startswith("PWM range 1000-2200 us inferred from the data") for x in a)
    for name in ("rig_11.1v.csv", "rig_12.6v.csv"):
        assert (f"{name}: preamble: 1 line before the table skipped (line 1: 'Time: "
                "2024-05-01 10:22')") in a
        assert f"{name}: not UTF-8 (byte 0xB5 on line 2): decoded as Windows-1252" in a
        assert f"{name}: ignored columns: Motor temperature (°C)" in a
        assert any(x.startswith(f"{name}: ESC cut-out at line 20") and "restarted at line 22"
                   in x for x in a)
    assert any(x.startswith("warning: no torque column") for x in a)
    assert s["torque"] is None
    # the human-readable summary puts the warning in front
    r = runner.invoke(app, ["bench", "fit", *map(str, files), "--out",
                            str(tmp_path / "m2.json")])
    assert r.exit_code == 0, r.output
    assert "warning: no torque column: the unit's reaction torque" in r.output
    assert r.output.index("warning: no torque") < r.output.index("import notes")


def test_bench_fit_with_an_assumed_torque_per_thrust(tmp_path):
    files = [rig_file(tmp_path / f"rig_{v}v.csv", v) for v in (11.1, 12.6)]
    r = runner.invoke(app, ["bench", "fit", *map(str, files), "--out",
                            str(tmp_path / "m.json"), "--torque-per-thrust", "0.016", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["torque"] is not None and s["torque"]["r2"] > 0.999
    assert not any(x.startswith("warning: no torque column") for x in s["assumptions"])
    assert any("reaction torque taken as 0.016 m x thrust (--torque-per-thrust, assumed, "
               "not measured)" in x for x in s["assumptions"])


def test_pwm_range_given_on_the_command_line_is_not_overridden(tmp_path):
    f = rig_file(tmp_path / "rig.csv", 12.6)
    r = runner.invoke(app, ["bench", "fit", str(f), "--pwm-range", "1000,2000"])
    assert r.exit_code != 0
    assert "outside the PWM range 1000-2000 us (set the range with --pwm-range)" in r.output


@pytest.mark.parametrize("name", ["a1_7.csv", "c3_11.csv"])
def test_real_rcbenchmark_file_rewritten_with_a_preamble_in_windows_1252(tmp_path, name):
    src = shared_data("bench", "rcbenchmark-1520", name)
    text = src.read_bytes().decode("utf-8-sig")
    assert "µs" in text
    moved = tmp_path / name
    moved.write_bytes(("Time: 2024-05-01 10:22\r\nRCbenchmark 1520\r\n"
                       + text.replace("\n", "\r\n")).encode("cp1252"))
    ref, got = load_bench(src), load_bench(moved)
    for attr in ("duty", "thrust_n", "voltage_v", "current_a"):
        np.testing.assert_array_equal(getattr(got, attr), getattr(ref, attr))
    np.testing.assert_array_equal(got.lines, ref.lines + 2)
    notes = "\n".join(got.assumptions)
    assert "preamble: 2 lines before the table skipped" in notes
    assert "decoded as Windows-1252" in notes
