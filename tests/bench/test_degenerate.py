"""Degenerate bench files are refused before anything is fitted or written.

One test per cause (constant thrust, absurd or non-finite values, non-positive supply voltage,
thrust falling with duty, units mixed within a column, duplicated quantity columns, constant
IMU columns for `bench noise`, constant RPM for `bench lag`), each asserting the InputError
names the reason, the file and the column/line, and that no output file appeared; then one
command-line test per family: exit code 1, one message, no model file.
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.bench.data import load_bench
from rotortune.bench.lag import fit_motor_lag
from rotortune.bench.noise import estimate_noise
from rotortune.bench.table import ColumnMap, read_bench_file
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.pipeline.bench import fit_files, lag_from_file, noise_from_file

HEADER = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Current (A)"
ESC = list(range(1000, 2001, 50))  # 21 steps, duty 0 .. 1


def write(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


def thrust_of(us: float) -> float:
    d = (us - 1000) / 1000
    return 0.05 + 10.0 * d * d


def good_rows(thrust=thrust_of, volt=lambda us: 12.0) -> list[str]:
    current = lambda us: 0.5 + 20 * ((us - 1000) / 1000) ** 2  # noqa: E731
    return [f"{2 * k},{us},{thrust(us):.6g},{volt(us):.6g},{current(us):.4g}"
            for k, us in enumerate(ESC)]


@contextmanager
def refused(*parts: str, out: Path | None = None):
    """Expect one InputError whose message contains every part; `out` must not exist after."""
    with pytest.raises(InputError) as info:
        yield info
    msg = str(info.value)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"
    if out is not None:
        assert not out.exists(), f"{out} was written"


def fit(path: Path, tmp_path: Path, **kw):
    out = tmp_path / "model.json"
    return out, lambda: fit_files([path], out, **kw)


# --- causes, through the library --------------------------------------------------------------


def test_good_file_still_fits(tmp_path):
    p = write(tmp_path / "good.csv", HEADER, good_rows())
    out, run = fit(p, tmp_path)
    run()
    assert out.exists()


def test_constant_thrust_refused(tmp_path):
    p = write(tmp_path / "flat.csv", HEADER, good_rows(thrust=lambda us: 0.7))
    out, run = fit(p, tmp_path)
    with refused(str(p), "column 'Thrust (N)'", "thrust is constant", "while the signal changes",
                 out=out):
        run()


def test_absurd_thrust_refused_with_line(tmp_path):
    rows = good_rows()
    rows[6] = rows[6].replace(f",{thrust_of(ESC[6]):.6g},", ",1e300,")
    p = write(tmp_path / "huge.csv", HEADER, rows)
    out, run = fit(p, tmp_path)
    with refused(f"{p}:8", "column 'Thrust (N)'", "1e+300 N is outside what a bench can record",
                 out=out):
        run()


def test_overflow_after_unit_conversion_refused(tmp_path):
    rows = [r.split(",") for r in good_rows()]
    rows[3][2] = "1e308"  # finite as read, inf once kgf -> N
    p = write(tmp_path / "ovf.csv", HEADER.replace("Thrust (N)", "Thrust (kgf)"),
              [",".join(r) for r in rows])
    with refused(f"{p}:5", "column 'Thrust (kgf)'", "not finite after conversion to N"):
        read_bench_file(p)


@pytest.mark.parametrize("cell", ["nan", "inf", "-inf"])
def test_non_finite_cell_refused_with_line(tmp_path, cell):
    rows = [r.split(",") for r in good_rows()]
    rows[2][4] = cell
    p = write(tmp_path / "nf.csv", HEADER, [",".join(r) for r in rows])
    with refused(f"{p}:4", "column 'Current (A)'", "not a finite number"):
        load_bench(p)


@pytest.mark.parametrize("volt", ["-12.0", "0"])
def test_non_positive_supply_voltage_refused_with_line(tmp_path, volt):
    rows = [r.split(",") for r in good_rows()]
    rows[9][3] = volt
    p = write(tmp_path / "neg.csv", HEADER, [",".join(r) for r in rows])
    out, run = fit(p, tmp_path)
    with refused(f"{p}:11", "column 'Voltage (V)'", "the supply voltage must be positive",
                 out=out):
        run()


def test_thrust_falling_with_duty_refused(tmp_path):
    p = write(tmp_path / "falls.csv", HEADER, good_rows(thrust=lambda us: 12.0 - thrust_of(us)))
    out, run = fit(p, tmp_path)
    with refused(str(p), "column 'Thrust (N)'", "thrust falls as duty rises", out=out):
        run()


def test_dip_within_noise_is_accepted(tmp_path):
    # the ESC dead zone: a few low steps wobble by 0.02 N around zero before thrust rises
    dip = {1050: 0.03, 1100: 0.01, 1150: 0.02}
    p = write(tmp_path / "dip.csv", HEADER,
              good_rows(thrust=lambda us: dip.get(us, thrust_of(us))))
    data = load_bench(p)
    assert len(data) == len(ESC)
    # no warning about the thrust (the file's missing torque column has its own)
    assert not any("warning" in a and "torque" not in a for a in data.assumptions)


def test_units_mixed_within_thrust_column_refused_at_the_change(tmp_path):
    # the first 12 steps written in kgf, the rest in N, under a "Thrust (kgf)" header
    def thrust(us):
        return thrust_of(us) / 9.80665 if us < 1600 else thrust_of(us)

    p = write(tmp_path / "mixed.csv", HEADER.replace("Thrust (N)", "Thrust (kgf)"),
              good_rows(thrust=thrust))
    out, run = fit(p, tmp_path)
    # 1600 us is the 13th step: line 14
    with refused(f"{p}:14", "column 'Thrust (kgf)'", "change unit", "line 13", out=out):
        run()


def test_real_steep_rise_is_not_taken_for_mixed_units(tmp_path):
    # thrust from zero: the first steps grow by large factors, but below 2 % of the maximum
    data = load_bench(write(tmp_path / "steep.csv", HEADER,
                            good_rows(thrust=lambda us: 10.0 * ((us - 1000) / 1000) ** 2)))
    assert len(data) == len(ESC)


def test_duplicated_quantity_columns_refused_naming_both(tmp_path):
    header = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Thrust (kgf)"
    rows = [f"{r.rsplit(',', 1)[0]},{float(r.split(',')[2]) / 9.80665:.6g}" for r in good_rows()]
    p = write(tmp_path / "dup.csv", header, rows)
    out, run = fit(p, tmp_path)
    with refused(f"{p}:1", "duplicated columns", "'Thrust (N)' (column 3)",
                 "'Thrust (kgf)' (column 5)", out=out):
        run()


def test_duplicated_quantity_in_column_mapping_refused():
    with refused("duplicated quantity", "'F1'", "'F2'"):
        ColumnMap.parse("esc=PWM:us,thrust=F1:N,thrust=F2:kgf")


# --- bench noise ------------------------------------------------------------------------------

NOISE_HEADER = "Time (s),ESC signal (µs),AccX (g),AccY (g),GyroX (deg/s)"


def noise_rows(acc_y=None) -> list[str]:
    rng = np.random.default_rng(1)
    rows = []
    for k in range(200):
        ay = rng.normal(0, 0.01) if acc_y is None else acc_y
        rows.append(f"{k * 0.01:.2f},{1000 if k < 100 else 1500},{rng.normal(0, 0.01):.5f},"
                    f"{ay:.5f},{rng.normal(0, 0.2):.4f}")
    return rows


def test_noise_of_live_columns_still_estimated(tmp_path):
    p = write(tmp_path / "vib.csv", NOISE_HEADER, noise_rows())
    est = estimate_noise(read_bench_file(p, require=()))
    assert all(v > 0 for v in est.std.values())


def test_noise_constant_imu_column_refused(tmp_path):
    p = write(tmp_path / "stuck.csv", NOISE_HEADER, noise_rows(acc_y=0.0))
    out = tmp_path / "noise.yaml"
    with refused(str(p), "column 'AccY (g)'", "column is constant", out=out):
        noise_from_file(p, out=out)


def test_noise_non_finite_imu_cell_refused(tmp_path):
    rows = noise_rows()
    rows[7] = ",".join(rows[7].split(",")[:2] + ["inf"] + rows[7].split(",")[3:])
    p = write(tmp_path / "inf.csv", NOISE_HEADER, rows)
    out = tmp_path / "noise.yaml"
    with refused(f"{p}:9", "column 'AccX (g)'", "not a finite number", out=out):
        noise_from_file(p, out=out)


# --- bench lag --------------------------------------------------------------------------------

LAG_HEADER = "Time (s),ESC signal (µs),Motor Electrical Speed (RPM)"


def test_lag_constant_rpm_refused(tmp_path):
    rows = [f"{k * 0.005:.3f},{1200 if (k // 200) % 2 == 0 else 1700},4000" for k in range(800)]
    p = write(tmp_path / "lag.csv", LAG_HEADER, rows)
    with refused(str(p), "column 'Motor Electrical Speed (RPM)'", "rpm is constant",
                 "no step in the response"):
        fit_motor_lag(read_bench_file(p, require=("time",)))
    with refused("no step in the response"):
        lag_from_file(p)


# --- command line: one message, exit code 1, no model file ------------------------------------


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.mark.parametrize("case", ["constant", "absurd", "voltage", "falls", "mixed", "duplicate"])
def test_cli_bench_fit_json_refuses_degenerate_files(tmp_path, case):
    header, rows = HEADER, good_rows()
    if case == "constant":
        rows = good_rows(thrust=lambda us: 0.7)
    elif case == "absurd":
        rows[4] = ",".join(rows[4].split(",")[:2] + ["1e300"] + rows[4].split(",")[3:])
    elif case == "voltage":
        rows[4] = ",".join(rows[4].split(",")[:3] + ["-11.1"] + rows[4].split(",")[4:])
    elif case == "falls":
        rows = good_rows(thrust=lambda us: 12.0 - thrust_of(us))
    elif case == "mixed":
        header = HEADER.replace("Thrust (N)", "Thrust (kgf)")
        rows = good_rows(thrust=lambda us: thrust_of(us) / (9.80665 if us < 1600 else 1))
    else:
        header = HEADER + ",Thrust (gf)"
        rows = [r + ",0" for r in rows]
    p = write(tmp_path / f"{case}.csv", header, rows)
    out = tmp_path / "model.json"
    result = cli("bench", "fit", str(p), "--out", str(out), "--json")
    assert result.exit_code == 1, result.output
    assert not out.exists()
    assert "Traceback" not in result.output
    assert p.name in result.output


def test_cli_bench_noise_refuses_constant_column(tmp_path):
    p = write(tmp_path / "stuck.csv", NOISE_HEADER, noise_rows(acc_y=0.0))
    out = tmp_path / "noise.yaml"
    result = cli("bench", "noise", str(p), "--out", str(out), "--json")
    assert result.exit_code == 1, result.output
    assert not out.exists()
    assert "AccY (g)" in result.output


def test_cli_bench_lag_refuses_constant_rpm(tmp_path):
    rows = [f"{k * 0.005:.3f},{1200 if (k // 200) % 2 == 0 else 1700},4000" for k in range(800)]
    p = write(tmp_path / "lag.csv", LAG_HEADER, rows)
    result = cli("bench", "lag", str(p), "--json")
    assert result.exit_code == 1, result.output
    assert "no step in the response" in result.output
