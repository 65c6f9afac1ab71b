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


# --- load-cell recordings without the command (issue 13) ---------------------------------------
# A first-order-plus-dead-time thrust, written as a falling load-cell reading at a fixed rate:
# y(t) = y1 + (y0 - y1) exp(-(t - T - d) / tau) after T + d, exactly sampled, plus noise.

CELL_HZ = 1000.0
TAU_UP, TAU_DOWN, CELL_DEAD = 0.040, 0.065, 0.025  # s
STEPS_AT = (0.5, 1.7)  # s: thrust 100 gf -> 600 gf, then back to 100 gf


def fopdt_thrust(t, steps, levels, taus, dead):
    """Thrust (gf) through `levels` with a step at each time of `steps` (exact solution)."""
    y = np.full_like(t, levels[0], dtype=float)
    for T, y0, y1, tau in zip(steps, levels[:-1], levels[1:], taus):
        on = t >= T + dead
        start = y[np.argmax(on)] if on.any() else y0  # the level reached when it starts
        y = np.where(on, y1 + (start - y1) * np.exp(-(t - T - dead) / tau), y)
    return y


def load_cell_file(path, *, header="Load cell (g)", preamble="", noise_g=3.0, seed=0):
    t = np.arange(int(3.0 * CELL_HZ)) / CELL_HZ
    thrust = fopdt_thrust(t, STEPS_AT, (100.0, 600.0, 100.0), (TAU_UP, TAU_DOWN), CELL_DEAD)
    reading = 2000.0 - thrust + noise_g * np.random.default_rng(seed).standard_normal(len(t))
    lines = ([preamble] if preamble else []) + ([header] if header else [])
    path.write_text("\n".join(lines + [f"{v:.3f}" for v in reading]) + "\n", encoding="utf-8")
    return path, t, -reading


def test_load_cell_step_without_command_recovers_tau_and_dead_time(tmp_path):
    from rotortune.bench.lag import read_step_file

    path, _, _ = load_cell_file(tmp_path / "cell.txt", preamble="Time: 2024-05-01 10:22")
    table = read_step_file(path)
    assert table.columns.keys() == {"thrust_n"}
    assert any(n.startswith("preamble: 1 line") for n in table.notes)
    assert "one-column recording 'Load cell (g)': the thrust reading, x0.00980665 -> N" \
        in table.notes
    lag = fit_motor_lag(table, step_at_s=STEPS_AT, invert=True, rate_hz=CELL_HZ)
    assert lag.sample_rate_hz == CELL_HZ
    assert [s.direction for s in lag.steps] == ["up", "down"]
    # noise 3 gf on a 500 gf step at 1 kHz (20 seeds: tau within 0.6 %, dead time within
    # 0.21 ms): tau within 2 %, dead time within 1 ms
    assert lag.rise_s == pytest.approx(TAU_UP, rel=0.02)
    assert lag.fall_s == pytest.approx(TAU_DOWN, rel=0.02)
    for s in lag.steps:
        assert s.dead_s == pytest.approx(CELL_DEAD, abs=0.001)
        assert s.t0_s in STEPS_AT and math.isnan(s.signal_from)
    assert lag.dead_s == pytest.approx(CELL_DEAD, abs=0.001)
    # levels of the inverted reading: -(2000 - 100 gf) and -(2000 - 600 gf), in N
    assert lag.steps[0].y_from == pytest.approx(-1900 * 0.00980665, abs=0.01)
    assert lag.steps[0].y_to == pytest.approx(-1400 * 0.00980665, abs=0.01)
    assert any("--invert" in n for n in lag.notes)
    assert any("no command column: steps at the given times" in n for n in lag.notes)
    # not inverted, the rising thrust reads as a step down: the time constants swap
    plain = fit_motor_lag(table, step_at_s=STEPS_AT, rate_hz=CELL_HZ)
    assert [s.direction for s in plain.steps] == ["down", "up"]
    assert plain.fall_s == pytest.approx(TAU_UP, rel=0.02)


def test_dead_time_fit_matches_a_brute_force_least_squares_reference():
    """The fit of one step against scipy's brute-force grid over (tau, dead), the levels
    solved by linear least squares at every grid point (an independent search)."""
    from scipy.optimize import brute

    from rotortune.bench.lag import _fit_step

    t = np.arange(1200) / CELL_HZ
    y = fopdt_thrust(t, (0.3,), (1.0, 6.0), (TAU_UP,), CELL_DEAD)
    y = y + 0.05 * np.random.default_rng(4).standard_normal(len(t))

    def sse(p):
        tau, dead = p
        e = np.exp(-np.maximum(t - 0.3 - dead, 0.0) / tau)
        basis = np.column_stack([e, 1 - e])
        coef = np.linalg.lstsq(basis, y, rcond=None)[0]
        return float(np.sum((basis @ coef - y) ** 2))

    grid = (slice(0.030, 0.050, 0.0002), slice(0.015, 0.035, 0.0002))
    ref = brute(sse, grid, finish=None)
    tau, dead, y0, y1, resid, bounds = _fit_step(t, y, 0.3, 1 / CELL_HZ, dead_min=0.0)
    assert bounds == []
    assert tau == pytest.approx(ref[0], abs=0.0004)
    assert dead == pytest.approx(ref[1], abs=0.0004)
    assert sse((tau, dead)) <= sse(ref) + 1e-9  # at least as good as the grid's best
    assert (y0, y1) == pytest.approx((1.0, 6.0), abs=0.01)
    # and both near the truth
    assert tau == pytest.approx(TAU_UP, rel=0.03) and dead == pytest.approx(CELL_DEAD, abs=1e-3)


def test_large_dead_time_is_found_from_the_grid_start():
    from rotortune.bench.lag import _fit_step

    t = np.arange(1500) / CELL_HZ
    y = fopdt_thrust(t, (0.2,), (0.0, 1.0), (0.030,), 0.120)  # dead time 4 times tau
    tau, dead, *_ = _fit_step(t, y, 0.2, 1 / CELL_HZ, dead_min=0.0)
    assert tau == pytest.approx(0.030, rel=1e-3) and dead == pytest.approx(0.120, abs=1e-4)


def test_headerless_load_cell_through_the_command_line(tmp_path):
    import json

    from typer.testing import CliRunner

    from rotortune.cli import app

    path, _, _ = load_cell_file(tmp_path / "raw.txt", header="")
    r = CliRunner().invoke(app, ["bench", "lag", str(path), "--rate-hz", "1000",
                                 "--step-at", "0.5,1.7", "--invert", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["rise_s"] == pytest.approx(TAU_UP, rel=0.03)
    assert d["fall_s"] == pytest.approx(TAU_DOWN, rel=0.03)
    assert d["dead_s"] == pytest.approx(CELL_DEAD, abs=0.0015)
    assert d["steps"] == 2 and [s["direction"] for s in d["step_fits"]] == ["up", "down"]
    assert all(s["dead_s"] == pytest.approx(CELL_DEAD, abs=0.0015) for s in d["step_fits"])
    assert d["step_fits"][0]["signal_from"] is None
    assert any("in the file's unit" in n for n in d["notes"])
    r = CliRunner().invoke(app, ["bench", "lag", str(path), "--rate-hz", "1000",
                                 "--step-at", "0.5,1.7", "--invert"])
    assert r.exit_code == 0 and "dead time" in r.output


def test_step_times_outside_the_recording_or_without_rate(tmp_path):
    from rotortune.bench.lag import read_step_file

    path, _, _ = load_cell_file(tmp_path / "cell.txt")
    table = read_step_file(path)
    with pytest.raises(InputError, match=r"step at 3.5 s is outside the recording") as err:
        fit_motor_lag(table, step_at_s=[3.5], rate_hz=CELL_HZ)
    assert err.value.parameter == "step_at_s"
    with pytest.raises(InputError, match="step times must increase"):
        fit_motor_lag(table, step_at_s=[1.7, 0.5], rate_hz=CELL_HZ)
    with pytest.raises(InputError, match=r"no time column.*--rate-hz"):
        fit_motor_lag(table, step_at_s=[0.5])
    with pytest.raises(InputError, match=r"no ESC signal or duty column.*--step-at"):
        fit_motor_lag(table, rate_hz=CELL_HZ)


def test_time_running_backwards_named_with_its_line(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600)
    t = t.copy()
    t[400:] -= 1.0  # the clock restarts one second back at the 401st sample (line 402)
    path = write_log(tmp_path / "back.csv", t, esc, rpm)
    with pytest.raises(InputError, match=r"time runs backwards: 1 s after 1.995 s on line 401"
                       ) as err:
        fit_motor_lag(read_bench_file(path))
    assert err.value.file == str(path) and err.value.line == 402
    assert err.value.column == "Time (s)"
    # a repeated time stamp
    t2 = np.arange(len(esc)) / 200.0
    t2[10] = t2[9]
    path = write_log(tmp_path / "rep.csv", t2, esc, rpm)
    with pytest.raises(InputError, match="time does not increase") as err:
        fit_motor_lag(read_bench_file(path))
    assert err.value.line == 12


def test_sample_rate_checked_before_the_time_order(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600, log_every=200)  # 10 Hz, and running back
    t = t.copy()
    t[20:] -= 1.0
    path = write_log(tmp_path / "slow_back.csv", t, esc, rpm)
    with pytest.raises(InputError, match=r"sample rate 10 Hz is below 20 Hz"):
        fit_motor_lag(read_bench_file(path))


def test_rate_and_time_column_together_refused(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600)
    path = write_log(tmp_path / "step.csv", t, esc, rpm)
    with pytest.raises(InputError, match="give one or the other") as err:
        fit_motor_lag(read_bench_file(path), rate_hz=200.0)
    assert err.value.parameter == "rate_hz"


def test_lag_to_dict_reports_every_step(tmp_path):
    t, esc, rpm, _ = simulate(LEVELS, 1600)
    lag = fit_motor_lag(read_bench_file(write_log(tmp_path / "step.csv", t, esc, rpm)))
    d = lag.to_dict()
    assert len(d["step_fits"]) == len(lag.steps) == 7
    assert d["dead_s"] == lag.dead_s
    assert [s["signal_to"] for s in d["step_fits"]] == [float(v) for v in LEVELS[1:]]
