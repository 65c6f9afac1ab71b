"""Tests of rotortune.bench.lag against step tests simulated with a known first-order lag.

The reference integrates the first-order ODE exactly at 2 kHz and logs every tenth sample.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from rotortune.bench.lag import fit_motor_lag
from rotortune.bench.table import BenchTable, ColumnMap, read_bench_file
from rotortune.core.errors import InputError

SIM_HZ = 2000
RISE, FALL, DEAD = 0.05, 0.08, 0.010  # s
HEADER = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Motor Electrical Speed (RPM)"


def simulate(levels, hold_samples, *, log_every=10, rpm_noise=100.0, seed=0):
    """ESC command steps through `levels`; rpm follows with a first-order lag and dead time.

    Returns logged (time, esc, rpm) and the simulation time of every command change.
    """
    cmd = np.repeat(np.asarray(levels, dtype=float), hold_samples)
    lag = round(DEAD * SIM_HZ)
    target = 5000.0 + 20.0 * (np.r_[np.full(lag, cmd[0]), cmd[:-lag]] - 1000.0)
    rpm = np.empty_like(target)
    rpm[0] = target[0]
    for i in range(1, len(rpm)):
        tau = RISE if target[i] > rpm[i - 1] else FALL
        rpm[i] = target[i] + (rpm[i - 1] - target[i]) * math.exp(-1.0 / (SIM_HZ * tau))
    t = np.arange(len(cmd)) / SIM_HZ
    changes = t[np.flatnonzero(np.diff(cmd)) + 1]
    noisy = rpm + rpm_noise * np.random.default_rng(seed).standard_normal(len(rpm))
    return t[::log_every], cmd[::log_every], noisy[::log_every], changes


def write_log(path, t, esc, rpm):
    thrust = 1e-7 * rpm ** 2
    rows = [",".join(repr(float(v)) for v in (a, b, c, 16.0, d))
            for a, b, c, d in zip(t, esc, thrust, rpm)]
    path.write_text("\n".join([HEADER, *rows]) + "\n", encoding="utf-8")
    return path


LEVELS = [1100, 1400, 1700, 1300, 1600, 1200, 1500, 1100]


def test_rise_and_fall_recovered_from_200_hz_log(tmp_path):
    # hold times not multiples of the log period: commands change between logged samples
    holds = [1600, 1603, 1607, 1601, 1605, 1600, 1609, 1600]
    t, esc, rpm, changes = simulate(LEVELS, holds)
    lag = fit_motor_lag(read_bench_file(write_log(tmp_path / "step.csv", t, esc, rpm)))
    assert lag.response == "rpm"
    assert lag.sample_rate_hz == pytest.approx(200.0)
    assert lag.rise_s == pytest.approx(RISE, rel=0.1)
    assert lag.fall_s == pytest.approx(FALL, rel=0.1)
    assert [s.direction for s in lag.steps] == ["up", "up", "down", "up", "down", "up", "down"]
    assert all(s.tau_s == pytest.approx(RISE if s.direction == "up" else FALL, rel=0.15)
               for s in lag.steps)
    for step, t_cmd in zip(lag.steps, changes):
        # logged at the first 5 ms tick at or after the command; the reference's response
        # starts moving one 2 kHz sample before DEAD has passed since the command
        assert step.t0_s == pytest.approx(math.ceil(t_cmd * 200 - 1e-9) / 200)
        want = DEAD - 1.0 / SIM_HZ - (step.t0_s - t_cmd)
        assert step.dead_s == pytest.approx(want, abs=0.0015)
    assert [s.signal_to for s in lag.steps] == [float(v) for v in LEVELS[1:]]
    assert lag.steps[0].y_to == pytest.approx(5000.0 + 20.0 * 400, abs=20.0)


def test_only_up_steps_give_no_fall(tmp_path):
    t, esc, rpm, _ = simulate([1100, 1300, 1500, 1700], 1600, seed=1)
    lag = fit_motor_lag(read_bench_file(write_log(tmp_path / "up.csv", t, esc, rpm)))
    assert lag.fall_s is None
    assert lag.rise_s == pytest.approx(RISE, rel=0.1)
    assert any("fall_s" in note for note in lag.notes)


def test_thrust_used_when_asked_or_without_rpm(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600, seed=2)
    path = write_log(tmp_path / "step.csv", t, esc, rpm)
    lag = fit_motor_lag(read_bench_file(path), signal="thrust_n")
    assert lag.response == "thrust_n"
    assert any("rpm²" in note for note in lag.notes)
    # a first-order thrust (no rpm column) is recovered like rpm
    table = read_bench_file(path)
    table.columns["thrust_n"] = table.columns.pop("rpm") * 1e-3
    lag = fit_motor_lag(table)
    assert lag.response == "thrust_n"
    assert lag.rise_s == pytest.approx(RISE, rel=0.1)
    assert lag.fall_s == pytest.approx(FALL, rel=0.1)


def test_low_sample_rate_names_rate_and_file(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600, log_every=200)  # 10 Hz
    path = write_log(tmp_path / "slow.csv", t, esc, rpm)
    with pytest.raises(InputError, match=r"sample rate 10 Hz is below 20 Hz") as err:
        fit_motor_lag(read_bench_file(path))
    assert err.value.file == str(path)


def test_no_step_change(tmp_path):
    t, esc, rpm, _ = simulate([1500], 4000)
    path = write_log(tmp_path / "flat.csv", t, esc, rpm)
    with pytest.raises(InputError, match="no step change") as err:
        fit_motor_lag(read_bench_file(path))
    assert err.value.file == str(path)


def test_no_time_column(tmp_path):
    path = tmp_path / "notime.csv"
    path.write_text("pwm,F\n" + "".join(f"{1000 + 100 * (i // 50)},{i}\n" for i in range(200)))
    table = read_bench_file(path, ColumnMap.parse("esc=pwm:us,thrust=F:N"))
    with pytest.raises(InputError, match="no time column") as err:
        fit_motor_lag(table)
    assert err.value.file == str(path)


def test_no_response_column(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600)
    path = write_log(tmp_path / "step.csv", t, esc, rpm)
    table = read_bench_file(path)
    del table.columns["rpm"]
    with pytest.raises(InputError, match="no 'rpm' column"):
        fit_motor_lag(table, signal="rpm")
    del table.columns["thrust_n"]
    with pytest.raises(InputError, match="no response column") as err:
        fit_motor_lag(table)
    assert err.value.file == str(path)
    with pytest.raises(InputError, match="unknown response"):
        fit_motor_lag(BenchTable(str(path), {"time_s": t}, np.arange(len(t))), signal="rmp")
