"""Tests of rotortune.bench.data: bench files cleaned and combined into fit-ready `BenchData`.

Hand-made files carry one fault each (ESC cut-out, saturated load cell, tare offset, supply
current limit) with the rows to drop known in advance; the real RCbenchmark 1520 recordings in
../shared/data are checked against their raw cells read independently with the csv module.
"""
from __future__ import annotations

import csv
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from rotortune.bench import synthetic as syn
from rotortune.bench.data import BenchData, iter_levels, load_bench
from rotortune.bench.table import ColumnMap
from rotortune.core.errors import InputError

GF = 9.80665e-3  # N per gram-force
SHARED_DATA = Path(__file__).resolve().parents[3] / "shared" / "data"
HEADER = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Current (A)"


def shared_data(*parts: str) -> Path:
    """A path under ../shared/data (beside the repository), or skip when it is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared real recordings not available: {path} is absent")
    return path


def write(path: Path, header: str, rows: list[str]) -> Path:
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return path


@contextmanager
def raises_input_error(*parts: str):
    """Expect one InputError whose message contains every one of `parts`."""
    with pytest.raises(InputError) as info:
        yield info
    msg = str(info.value)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"


def notes_of(data: BenchData) -> str:
    return "\n".join(data.assumptions)


MOTOR = syn.MotorPropeller(kv_rpm_per_v=2400, resistance_ohm=0.08, no_load_current_a=1.0,
                           thrust_coeff=1e-6, torque_coeff=1.5e-8).scaled_to(4.0, 11.1)


# --- duty conversion -------------------------------------------------------------------------


def test_esc_signal_converted_to_duty(tmp_path):
    p = write(tmp_path / "d.csv", HEADER, ["0,1100,0.2,12.0,0.5", "2,1350,1.0,11.9,2.0",
                                           "4,1600,2.0,11.8,4.0", "6,2000,4.0,11.6,8.0"])
    d = load_bench(p)
    assert d.kind == "single" and d.n_motors == 1
    assert d.duty.shape == (4, 1)
    np.testing.assert_allclose(d.duty[:, 0], [0.1, 0.35, 0.6, 1.0], rtol=1e-15)
    np.testing.assert_array_equal(d.thrust_n, [0.2, 1.0, 2.0, 4.0])
    np.testing.assert_array_equal(d.voltage_v, [12.0, 11.9, 11.8, 11.6])
    np.testing.assert_array_equal(d.current_a, [0.5, 2.0, 4.0, 8.0])
    assert d.torque_nm is None
    np.testing.assert_array_equal(d.lines, [2, 3, 4, 5])
    np.testing.assert_array_equal(d.run, [0, 0, 0, 0])
    assert d.sources == (str(p),)
    np.testing.assert_allclose(d.inputs(), np.column_stack([d.duty[:, 0], d.voltage_v]))
    assert set(d.outputs()) == {"thrust_n", "current_a"}
    assert "d.csv: format: Tyto/RCbenchmark CSV" in d.assumptions


def test_custom_pwm_range(tmp_path):
    p = write(tmp_path / "d.csv", HEADER, ["0,1100,0.0,12.0,0.0", "2,1500,1.0,11.9,2.0",
                                           "4,1900,3.0,11.8,6.0"])
    d = load_bench(p, pwm_us=(1100.0, 1900.0))
    np.testing.assert_allclose(d.duty[:, 0], [0.0, 0.5, 1.0], rtol=1e-15)


def test_esc_signal_outside_pwm_range(tmp_path):
    p = write(tmp_path / "r.csv", HEADER, ["0,1100,0.2,12.0,0.5", "2,1500,1.0,11.9,2.0",
                                           "4,2100,3.0,11.8,6.0"])
    with raises_input_error(f"{p}:4", "column 'ESC signal (µs)'", "2100",
                            "outside the PWM range 1000-2000 us"):
        load_bench(p)


def test_esc_signal_below_pwm_range(tmp_path):
    p = write(tmp_path / "r.csv", HEADER, ["0,900,0.0,12.0,0.0", "2,1500,1.0,11.9,2.0"])
    with raises_input_error(f"{p}:2", "column 'ESC signal (µs)'", "900"):
        load_bench(p)


def test_duty_column_outside_unit_range(tmp_path):
    p = write(tmp_path / "d.csv", "D,F,V", ["0.2,0.5,12", "0.8,2.0,12", "1.2,3.0,12"])
    with raises_input_error(f"{p}:4", "column 'D'", "1.2", "duty outside [0, 1]"):
        load_bench(p, columns=ColumnMap.parse("duty=D,thrust=F:N,voltage=V:V"))


def test_mapped_duty_in_percent_is_used_as_is(tmp_path):
    p = write(tmp_path / "d.csv", "D,F,V", ["20,0.5,12", "50,2.0,12", "80,3.0,12"])
    d = load_bench(p, columns=ColumnMap.parse("duty=D:%,thrust=F:N,voltage=V:V"))
    np.testing.assert_allclose(d.duty[:, 0], [0.2, 0.5, 0.8], rtol=1e-15)


@pytest.mark.parametrize("pwm", [(2000.0, 1000.0), (1500.0, 1500.0)])
def test_invalid_pwm_range(tmp_path, pwm):
    p = write(tmp_path / "d.csv", HEADER, ["0,1500,1.0,12,1"])
    with raises_input_error("field 'pwm_us'", "max must exceed min"):
        load_bench(p, pwm_us=pwm)


# --- runs that break off -----------------------------------------------------------------------


def test_esc_cut_out_rows_dropped(tmp_path):
    rows = ["0,1100,0.5,12.0,0.5", "2,1300,1.5,11.9,2.0", "4,1500,3.0,11.8,4.0",
            "6,1700,4.5,11.7,6.0",
            "8,1800,0.1,12.0,0.1",  # cut-out: thrust and current collapse, signal still high
            "10,1900,0.05,12.0,0.1"]
    d = load_bench(write(tmp_path / "cut.csv", HEADER, rows))
    np.testing.assert_array_equal(d.lines, [2, 3, 4, 5])
    np.testing.assert_array_equal(d.thrust_n, [0.5, 1.5, 3.0, 4.5])
    assert ("cut.csv: ESC cut-out at line 6: thrust fell from 4.5 to 0.1 N while the signal "
            "stayed high; 2 rows dropped") in d.assumptions


def test_esc_cut_out_detected_without_current_column(tmp_path):
    rows = ["1100,0.5,12.0", "1400,2.0,11.9", "1700,4.0,11.8", "1700,0.2,12.0", "1700,0.1,12.0"]
    d = load_bench(write(tmp_path / "cut.csv", "ESC signal (µs),Thrust (N),Voltage (V)", rows),
                   settle_s=0)
    np.testing.assert_array_equal(d.lines, [2, 3, 4])
    assert "ESC cut-out at line 5" in notes_of(d)


def test_thrust_falling_with_the_signal_is_no_cut_out(tmp_path):
    rows = ["0,1200,1.0,12.0,1.0", "2,1600,3.0,11.8,4.0", "4,1900,4.5,11.6,7.0",
            "6,1500,2.2,11.9,3.0", "8,1100,0.4,12.0,0.4"]  # a down sweep after the up sweep
    d = load_bench(write(tmp_path / "updown.csv", HEADER, rows))
    assert len(d) == 5
    assert "dropped" not in notes_of(d)


def test_saturated_load_cell_repeats_dropped(tmp_path):
    rows = ["0,1100,0.5,12.0,0.5", "2,1300,1.5,11.9,2.0", "4,1500,3.0,11.8,4.0",
            "6,1700,4.9,11.7,6.0", "8,1800,4.9,11.6,7.0", "10,1900,4.9,11.5,8.0"]
    d = load_bench(write(tmp_path / "sat.csv", HEADER, rows))
    np.testing.assert_array_equal(d.lines, [2, 3, 4, 5])
    np.testing.assert_array_equal(d.thrust_n, [0.5, 1.5, 3.0, 4.9])
    assert ("sat.csv: thrust_n repeats 4.9 from line 5 to 7 while the signal changes "
            "(saturated sensor): 2 rows dropped") in d.assumptions


def test_saturated_torque_cell_repeats_dropped(tmp_path):
    header = "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["1100,0.01,0.5,12", "1300,0.03,1.5,12", "1500,0.06,3.0,12", "1700,0.08,4.5,12",
            "1800,0.08,5.2,12", "1900,0.08,5.8,12"]
    d = load_bench(write(tmp_path / "qsat.csv", header, rows))
    np.testing.assert_array_equal(d.lines, [2, 3, 4, 5])
    np.testing.assert_array_equal(d.torque_nm, [0.01, 0.03, 0.06, 0.08])
    assert "torque_nm repeats 0.08 from line 5 to 7" in notes_of(d)


def test_dead_zone_zeros_and_coarse_readings_are_not_saturation(tmp_path):
    # a motor that does not spin below 1150 us reads exactly zero; a 0.01 N·m torque resolution
    # repeats low readings: both are measurements, not a saturated cell
    header = "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V),Current (A)"
    rows = ["1000,0,0,12,0", "1050,0,0,12,0", "1100,0,0,12,0", "1200,0.01,1.0,12,1",
            "1300,0.01,2.0,12,2", "1400,0.01,3.0,12,3", "1500,0.02,4.0,12,4"]
    d = load_bench(write(tmp_path / "dz.csv", header, rows))
    assert len(d) == 7
    np.testing.assert_array_equal(d.thrust_n, [0, 0, 0, 1.0, 2.0, 3.0, 4.0])
    assert "saturated" not in notes_of(d)


def test_tare_offset_at_zero_signal_removed_and_rows_dropped(tmp_path):
    header = "Time (s),ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["0,1000,0.004,0.30,12.0", "1,1000,0.004,0.30,12.0", "2,1300,0.024,1.80,11.9",
            "4,1500,0.054,3.30,11.8", "6,1700,0.084,4.80,11.7"]
    d = load_bench(write(tmp_path / "tare.csv", header, rows))
    np.testing.assert_array_equal(d.lines, [4, 5, 6])
    np.testing.assert_allclose(d.thrust_n, [1.5, 3.0, 4.5], rtol=1e-14)
    np.testing.assert_allclose(d.torque_nm, [0.02, 0.05, 0.08], rtol=1e-12)
    assert ("tare.csv: tare offset +0.3 N at zero signal removed from thrust_n; 2 zero-signal "
            "rows dropped") in d.assumptions
    assert "tare offset +0.004 N·m at zero signal removed from torque_nm" in notes_of(d)


def test_negligible_zero_signal_reading_is_kept(tmp_path):
    rows = ["0,1000,0.01,12.0,0.0", "2,1300,1.5,11.9,2.0", "4,1500,3.0,11.8,4.0"]
    d = load_bench(write(tmp_path / "z.csv", HEADER, rows))
    np.testing.assert_array_equal(d.thrust_n, [0.01, 1.5, 3.0])
    assert "tare" not in notes_of(d)


def test_supply_current_limit_rows_dropped(tmp_path):
    rows = ["0,1100,0.5,12.0,0.5", "2,1300,1.5,11.9,2.0", "4,1500,3.0,11.8,4.0",
            "6,1700,4.5,11.6,6.0",
            "8,1800,4.2,10.5,6.1",  # supply sags, thrust falls while the signal rises
            "10,1900,3.9,9.5,6.1"]
    d = load_bench(write(tmp_path / "cl.csv", HEADER, rows))
    np.testing.assert_array_equal(d.lines, [2, 3, 4, 5])
    assert ("cl.csv: run broke off at line 6: thrust fell from 4.5 to 4.2 N while the signal "
            "rose, supply sagged to 10.5 V from 11.7 V (supply current limit); 2 rows dropped"
            ) in d.assumptions


def test_transient_samples_after_each_step_dropped(tmp_path):
    rows, t = [], 0.0
    for us, f in ((1200, 1.0), (1400, 2.0), (1600, 3.0)):
        for k in range(5):  # 4 Hz: the first two samples of a step are within 0.5 s
            rows.append(f"{t:.2f},{us},{f + (0.5 if k == 0 else 0.0):.3f},12.0,{f}")
            t += 0.25
    d = load_bench(write(tmp_path / "settle.csv", HEADER, rows))
    np.testing.assert_array_equal(d.lines, [4, 5, 6, 9, 10, 11, 14, 15, 16])
    np.testing.assert_array_equal(d.thrust_n, [1.0] * 3 + [2.0] * 3 + [3.0] * 3)
    assert "6 samples within 0.5 s of a step change (transient) dropped" in notes_of(d)
    assert len(load_bench(tmp_path / "settle.csv", settle_s=0)) == 15


def test_nothing_left_after_cleaning(tmp_path):
    p = write(tmp_path / "idle.csv", HEADER, ["0,1000,0.3,12.0,0.0", "1,1000,0.3,12.0,0.0"])
    with raises_input_error(str(p), "no usable rows left after cleaning"):
        load_bench(p)


# --- the real RCbenchmark 1520 recordings --------------------------------------------------------


def raw_cells(path: Path) -> list[dict[str, str]]:
    """The file's rows as header -> cell, read with the csv module (the independent reference)."""
    with open(path, encoding="utf-8-sig", newline="") as f:
        return list(csv.DictReader(f))


REAL_FILES = ["a1_7.csv", "a1_11.csv", "c3_7.csv", "c3_11.csv", "k6_7.csv", "k6_11.csv"]


@pytest.mark.parametrize("name", REAL_FILES)
def test_real_rcbenchmark_file(name):
    path = shared_data("bench", "rcbenchmark-1520", name)
    raw = raw_cells(path)
    assert len(raw) == 11
    d = load_bench(path)
    three_s = name.endswith("_11.csv")
    kept = 9 if three_s else 11
    assert len(d) == kept
    np.testing.assert_array_equal(d.lines, np.arange(2, 2 + kept))
    ref = raw[:kept]
    us = np.array([float(r["ESC signal (µs)"]) for r in ref])
    np.testing.assert_array_equal(us, [1050, 1145, 1240, 1335, 1430, 1525, 1620, 1715, 1810,
                                       1905, 2000][:kept])
    np.testing.assert_allclose(d.duty[:, 0], (us - 1000.0) / 1000.0, rtol=1e-14)
    np.testing.assert_allclose(d.thrust_n, [float(r["Thrust (gf)"]) * GF for r in ref],
                               rtol=1e-14)
    np.testing.assert_array_equal(d.voltage_v, [float(r["Voltage (V)"]) for r in ref])
    np.testing.assert_array_equal(d.current_a, [float(r["Current (A)"]) for r in ref])
    assert d.torque_nm is None  # this stand model has no torque cell
    notes = notes_of(d)
    assert f"{name}: UTF-8 with byte-order mark" in d.assumptions
    assert "thrust [gf] x0.00980665 -> N" in notes
    assert "Motor Optical Speed (RPM)' is all zero" in notes
    if three_s:
        # 3S: the supply current limit at the last two steps (1905 and 2000 us)
        volts = [float(r["Voltage (V)"]) for r in raw]
        assert 9.2 < volts[9] < 9.4 and 8.1 < volts[10] < 8.4
        assert float(raw[9]["Thrust (gf)"]) < float(raw[8]["Thrust (gf)"])
        assert d.voltage_v.min() > 10.7 and d.voltage_v.max() < 11.2
        (note,) = [n for n in d.assumptions if "supply current limit" in n]
        assert note.startswith(f"{name}: run broke off at line 11:")
        assert note.endswith("2 rows dropped")
    else:
        assert 7.1 < d.voltage_v.min() and d.voltage_v.max() < 7.5
        assert "dropped" not in notes


def test_real_rcbenchmark_first_rows_by_hand():
    folder = shared_data("bench", "rcbenchmark-1520")
    d = load_bench(folder / "a1_11.csv")
    # line 2: 1050 us, 15.171654199725802 gf, 11.091128183929616 V
    assert d.duty[0, 0] == pytest.approx(0.05, rel=1e-14)
    assert d.thrust_n[0] == pytest.approx(15.171654199725802 * 0.00980665, rel=1e-14)
    assert d.voltage_v[0] == 11.091128183929616
    # line 10 (1810 us) is the last kept row: 415.77302414102036 gf
    assert d.thrust_n[-1] == pytest.approx(4.077340527, rel=1e-9)


def test_real_rcbenchmark_six_files_combined_into_two_voltage_levels():
    folder = shared_data("bench", "rcbenchmark-1520")
    paths = [folder / n for n in REAL_FILES]
    d = load_bench(paths)
    assert len(d) == 3 * 11 + 3 * 9
    assert d.sources == tuple(str(p) for p in paths)
    np.testing.assert_array_equal(np.bincount(d.run), [11, 9, 11, 9, 11, 9])
    level, level_v = d.voltage_levels()
    assert len(level_v) == 2
    assert 7.2 < level_v[0] < 7.45 and 10.9 < level_v[1] < 11.1
    for run, name in enumerate(REAL_FILES):
        assert set(level[d.run == run]) == {1 if name.endswith("_11.csv") else 0}
    assert sum("supply current limit" in a for a in d.assumptions) == 3
    levels = list(iter_levels(d))
    assert [int(mask.sum()) for _, mask in levels] == [33, 27]


# --- coaxial units ------------------------------------------------------------------------------

COAX_HEADER = "Time (s),ESC signal 1 (µs),ESC signal 2 (µs),Torque (N·m),Thrust (N),Voltage (V)"
# upper, lower, net torque (positive opposing the upper rotor), thrust
COAX_ROWS = [(1000, 1000, 0.0, 0.0), (1500, 1500, 0.004, 6.0), (1800, 1200, 0.06, 7.5),
             (1200, 1800, -0.05, 6.9), (1900, 1900, 0.006, 13.0)]


def coax_file(path: Path, sign: float = 1.0) -> Path:
    rows = [f"{i},{u},{lo},{sign * q:g},{f},16.0" for i, (u, lo, q, f) in enumerate(COAX_ROWS)]
    return write(path, COAX_HEADER, rows)


def test_coaxial_two_duties_net_torque_sign_checked(tmp_path):
    d = load_bench(coax_file(tmp_path / "coax.csv"), kind="coaxial")
    assert d.kind == "coaxial" and d.n_motors == 2
    assert d.duty.shape == (5, 2)
    np.testing.assert_allclose(d.duty, [[0, 0], [0.5, 0.5], [0.8, 0.2], [0.2, 0.8], [0.9, 0.9]],
                               rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(d.thrust_n, [0.0, 6.0, 7.5, 6.9, 13.0])
    np.testing.assert_array_equal(d.torque_nm, [0.0, 0.004, 0.06, -0.05, 0.006])
    assert d.inputs().shape == (5, 3)
    assert ("net torque positive opposing the upper rotor (checked on differential duties)"
            in d.assumptions)


def test_coaxial_reversed_net_torque_flipped_with_a_note(tmp_path):
    d = load_bench(coax_file(tmp_path / "coax.csv", sign=-1.0))
    assert d.kind == "coaxial"
    np.testing.assert_array_equal(d.torque_nm, [0.0, 0.004, 0.06, -0.05, 0.006])
    assert ("net torque larger when the lower rotor leads: sign flipped so it is positive "
            "opposing the upper rotor") in d.assumptions


def test_coaxial_without_differential_duties_taken_as_recorded(tmp_path):
    rows = ["0,1200,1200,-0.001,2.0,16", "1,1500,1500,-0.004,6.0,16", "2,1800,1800,-0.006,11,16"]
    d = load_bench(write(tmp_path / "coax.csv", COAX_HEADER, rows))
    np.testing.assert_array_equal(d.torque_nm, [-0.001, -0.004, -0.006])
    assert any(a.startswith("no differential duties: net torque sign taken as recorded")
               for a in d.assumptions)


def test_coaxial_synthetic_grid_with_reversed_torque(tmp_path):
    rec = syn.step_test([MOTOR, MOTOR], 11.1, seed=3)
    right = load_bench(syn.write_tyto_csv(tmp_path / "right.csv", rec))
    wrong = load_bench(syn.write_tyto_csv(tmp_path / "wrong.csv",
                                          dict(rec, torque_nm=-rec["torque_nm"])))
    assert len(right) == len(wrong) == 81
    np.testing.assert_allclose(right.torque_nm, rec["torque_nm"], atol=5e-7)
    np.testing.assert_allclose(wrong.torque_nm, right.torque_nm, atol=0)
    assert any("sign flipped" in a for a in wrong.assumptions)
    assert not any("sign flipped" in a for a in right.assumptions)


def test_kind_coaxial_on_single_motor_files(tmp_path):
    p = write(tmp_path / "single.csv", HEADER, ["0,1100,0.5,12.0,0.5", "2,1500,2.0,11.9,2.0"])
    with raises_input_error(str(p), "--kind coaxial needs two ESC signals (upper, lower)",
                            "have one"):
        load_bench(p, kind="coaxial")


def test_kind_single_on_coaxial_files(tmp_path):
    p = coax_file(tmp_path / "coax.csv")
    with raises_input_error(str(p), "--kind single needs one ESC signal", "have two"):
        load_bench(p, kind="single")


def test_mixing_single_and_coaxial_files_refused(tmp_path):
    single = write(tmp_path / "single.csv", HEADER, ["0,1100,0.5,12.0,0.5", "2,1500,2.0,11.9,2"])
    coax = coax_file(tmp_path / "coax.csv")
    with raises_input_error("files mix single-unit", "coaxial"):
        load_bench([single, coax])
    with raises_input_error("files mix single-unit"):
        load_bench([coax, single], kind="coaxial")


# --- several files -------------------------------------------------------------------------------


def test_several_batteries_and_runs_combined(tmp_path):
    files = []
    for i, (v, seed) in enumerate([(7.4, 1), (11.1, 2), (11.1, 3)]):
        rec = syn.step_test([MOTOR], v, seed=seed)
        files.append(syn.write_tyto_csv(tmp_path / f"run{i}_{v}v.csv", rec, thrust_unit="kgf"))
    d = load_bench(files)
    assert len(d) == 3 * 21
    np.testing.assert_array_equal(d.run, np.repeat([0, 1, 2], 21))
    np.testing.assert_array_equal(d.lines, np.tile(np.arange(2, 23), 3))
    assert d.sources == tuple(str(f) for f in files)
    level, level_v = d.voltage_levels()
    assert len(level_v) == 2
    np.testing.assert_array_equal(level, np.repeat([0, 1, 1], 21))
    assert level_v[0] == pytest.approx(7.4, abs=0.15)
    assert level_v[1] == pytest.approx(11.1, abs=0.2)
    for name in ("run0_7.4v.csv", "run1_11.1v.csv", "run2_11.1v.csv"):
        assert f"{name}: format: Tyto/RCbenchmark CSV" in d.assumptions
    assert "thrust [kgf] x9.80665 -> N" in notes_of(d)
    assert d.torque_nm is not None and d.current_a is not None
    hi = d.select(level == 1)
    assert len(hi) == 42 and set(hi.run) == {1, 2}
    assert hi.duty.shape == (42, 1) and hi.torque_nm.shape == (42,)


def test_voltage_levels_split_by_gap_not_by_sag():
    v = np.array([16.8, 16.6, 16.3, 16.1, 15.9, 14.8, 14.6, 14.5, 22.2, 21.9])
    n = len(v)
    d = BenchData("single", np.zeros((n, 1)), v, np.ones(n), None, None, np.zeros(n, int),
                  np.arange(n), ("x",), ())
    level, level_v = d.voltage_levels()
    np.testing.assert_array_equal(level, [1, 1, 1, 1, 1, 0, 0, 0, 2, 2])
    np.testing.assert_allclose(level_v, [14.6, 16.3, 22.05])


def test_torque_missing_in_some_files_is_noted(tmp_path):
    with_q = write(tmp_path / "q.csv", "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)",
                   ["1100,0.01,0.5,12", "1500,0.04,2.0,12"])
    without = write(tmp_path / "nq.csv", "ESC signal (µs),Thrust (N),Voltage (V)",
                    ["1100,0.5,8", "1500,1.4,8"])
    d = load_bench([with_q, without])
    assert d.torque_nm is None
    assert "torque_nm missing in some files: not fitted" in d.assumptions
    assert len(d) == 4


def test_missing_voltage_column(tmp_path):
    p = write(tmp_path / "nv.csv", "ESC signal (µs),Thrust (N)", ["1100,0.5", "1500,2.0"])
    with raises_input_error(f"{p}:1", "missing column", "Voltage (V)"):
        load_bench(p)


def test_no_files_given():
    with raises_input_error("no bench files given"):
        load_bench([])


def test_read_errors_reach_the_caller_with_the_file(tmp_path):
    good = write(tmp_path / "good.csv", HEADER, ["0,1100,0.5,12.0,0.5", "2,1500,2.0,11.9,2.0"])
    bad = write(tmp_path / "bad.csv", HEADER, ["0,1100,0.5,12.0,0.5", "2,1500,x,11.9,2.0"])
    with raises_input_error(f"{bad}:3", "column 'Thrust (N)'", "'x' is not a number"):
        load_bench([good, bad])
    with raises_input_error(str(tmp_path / "gone.csv"), "file not found"):
        load_bench([good, tmp_path / "gone.csv"])


# --- imports as rigs write them (issue 13) -----------------------------------------------------


def sweep_rows(signals, *, t0=0.0, thrust_at=None, volt=12.0, lo=1000.0, hi=2000.0):
    """Rows 'time,esc,thrust,voltage,current' of a sweep: thrust 8 N x duty², current
    2 A + 20 A x duty³ (`thrust_at`: us -> N overrides the thrust)."""
    rows = []
    for k, us in enumerate(signals):
        d = (us - lo) / (hi - lo)
        f = 8.0 * d * d if thrust_at is None else thrust_at(us)
        rows.append(f"{t0 + 2 * k:g},{us:g},{f:.6g},{volt:g},{2.0 + 20.0 * d ** 3:.6g}")
    return rows


UP = [1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900]


def test_run_that_broke_off_and_restarted_keeps_the_second_sweep(tmp_path):
    # first sweep: the ESC cuts out at 1600 us (lines 7-9: thrust and current collapse while
    # the signal stays high); the operator re-arms and sweeps again from 1100 us (line 10)
    first = sweep_rows(UP[:5])
    cut = ["10,1600,0.05,12.2,0.2", "12,1700,0.04,12.2,0.2", "14,1800,0.04,12.2,0.2"]
    second = sweep_rows(UP, t0=20)
    p = write(tmp_path / "restart.csv", HEADER, first + cut + second)
    d = load_bench(p)
    assert d.lines.tolist() == [2, 3, 4, 5, 6] + list(range(10, 19))
    np.testing.assert_allclose(d.duty[5:, 0], (np.array(UP) - 1000) / 1000, rtol=1e-14)
    np.testing.assert_allclose(d.thrust_n[5:], 8 * ((np.array(UP) - 1000) / 1000) ** 2,
                               rtol=1e-5)
    assert ("restart.csv: ESC cut-out at line 7: thrust fell from 2 to 0.05 N while the signal "
            "stayed high; 3 rows dropped (lines 7 to 9); the run restarted at line 10 (signal "
            "back to duty 0.1, thrust as before the break): its 9 rows from there are kept"
            ) in d.assumptions


def test_restart_after_a_supply_current_limit_and_a_second_break(tmp_path):
    # sweep 1 breaks at 1800 us (supply sags), sweep 2 restarts and cuts out at 1900 us
    first = sweep_rows(UP[:7])
    sag = ["14,1800,3.9,10.5,15", "16,1900,3.5,9.5,15"]
    second = sweep_rows(UP[:8], t0=20)
    dead = ["40,1900,0.02,12.2,0.1"]
    p = write(tmp_path / "twice.csv", HEADER, first + sag + second + dead)
    d = load_bench(p)
    assert d.lines.tolist() == list(range(2, 9)) + list(range(11, 19))
    notes = [a for a in d.assumptions if "dropped" in a]
    assert len(notes) == 2
    assert notes[0].startswith("twice.csv: run broke off at line 9:")
    assert "2 rows dropped (lines 9 to 10); the run restarted at line 11" in notes[0]
    assert notes[1] == ("twice.csv: ESC cut-out at line 19: thrust fell from 5.12 to 0.02 N "
                        "while the signal stayed high; 1 rows dropped")


def test_no_restart_when_the_motor_stays_dead(tmp_path):
    # after the cut-out the signal goes back down, but the rotor never spins again
    first = sweep_rows(UP[:5])
    cut = ["10,1600,0.05,12.2,0.2", "12,1700,0.04,12.2,0.2"]
    after = sweep_rows(UP[:6], t0=20, thrust_at=lambda us: 0.03)
    p = write(tmp_path / "dead.csv", HEADER, first + cut + after)
    d = load_bench(p)
    assert d.lines.tolist() == [2, 3, 4, 5, 6]
    assert ("dead.csv: ESC cut-out at line 7: thrust fell from 2 to 0.05 N while the signal "
            "stayed high; 8 rows dropped") in d.assumptions


# PWM beyond 2000 us


@pytest.mark.parametrize("lo, hi", [(1000, 2200), (1100, 2400)])
def test_pwm_range_inferred_when_consistently_beyond_2000(tmp_path, lo, hi):
    signals = np.round(np.linspace(lo, hi, 25))  # whole microseconds, as written
    # thrust rises over the ESC's real range, 1000 us to `hi`
    p = write(tmp_path / "wide.csv", HEADER, sweep_rows(signals, hi=hi))
    d = load_bench(p)
    np.testing.assert_allclose(d.duty[:, 0], (signals - 1000) / (hi - 1000), rtol=1e-12)
    n_beyond = int(np.sum(signals > 2000))
    (note,) = [a for a in d.assumptions if "inferred" in a]
    assert note == (f"PWM range 1000-{hi} us inferred from the data (no --pwm-range): "
                    f"{n_beyond} rows beyond 2000 us, every file that goes beyond ends at {hi} "
                    "us and its thrust still rises there; duty 0 taken at 1000 us, duty 1 at "
                    "the highest signal (give --pwm-range to set another range, e.g. "
                    "1100,2400)")
    # a range given is a range given: no inference
    with raises_input_error(f"{p}:", "outside the PWM range 1000-2000 us", "--pwm-range"):
        load_bench(p, pwm_us=(1000.0, 2000.0))
    d = load_bench(p, pwm_us=(float(lo), float(hi)))
    assert d.duty[0, 0] == 0.0 and d.duty[-1, 0] == 1.0
    assert not any("inferred" in a for a in d.assumptions)


def test_pwm_range_inferred_once_for_several_files(tmp_path):
    a = write(tmp_path / "a.csv", HEADER, sweep_rows(np.linspace(1000, 2200, 25), hi=2200))
    b = write(tmp_path / "b.csv", HEADER, sweep_rows(np.linspace(1000, 1800, 5), hi=2200,
                                                     volt=16.0))
    d = load_bench([a, b])
    np.testing.assert_allclose(d.duty[25:, 0], np.linspace(0, 800 / 1200, 5), rtol=1e-12)
    assert sum("inferred" in x for x in d.assumptions) == 1


@pytest.mark.parametrize("signals, thrust_at, why", [
    # one stray cell: the clean refusal, with why it was not inferred
    ([1100, 1500, 1900, 2100], None, "only 1 row beyond 2000 us"),
    # thrust flat beyond 2000 us: an ESC calibrated to 2000 us that saturates
    (list(np.linspace(1000, 2200, 25)), lambda us: 8 * (min(us, 2000) / 1000 - 1) ** 2,
     "the thrust does not rise beyond 2000 us"),
    (list(np.linspace(1000, 2600, 17)), None, "2600 us is beyond 2500 us"),
    ([950, 1500, 2100, 2150, 2200], None, "the signal also goes below 1000 us (950 us)"),
])
def test_pwm_beyond_2000_not_consistent_keeps_the_refusal(tmp_path, signals, thrust_at, why):
    p = write(tmp_path / "odd.csv", HEADER, sweep_rows(signals, thrust_at=thrust_at, hi=2200))
    with raises_input_error(str(p), "column 'ESC signal (µs)'",
                            "outside the PWM range 1000-2000 us (set the range with "
                            "--pwm-range)", why):
        load_bench(p)


def test_pwm_files_ending_at_different_signals_refused(tmp_path):
    a = write(tmp_path / "a.csv", HEADER, sweep_rows(np.linspace(1000, 2200, 13), hi=2200))
    b = write(tmp_path / "b.csv", HEADER, sweep_rows(np.linspace(1000, 2400, 15), hi=2400))
    with raises_input_error("the files end at different signals (2200 us in a.csv, 2400 us"):
        load_bench([a, b])


# Coaxial column mapping: one PWM column for both motors, lower motor's voltage and current

COAX_MAPPED = ("Time (s),Motor PWM (us),Total thrust (kgf),Upper V,Lower V,Upper A,Lower A")
COAX_MAP = ("time=Time (s),esc=Motor PWM:us,esc_lower=Motor PWM:us,thrust=Total thrust (kgf),"
            "voltage=Upper V:V,voltage_lower=Lower V:V,current=Upper A:A,"
            "current_lower=Lower A:A")


def coax_diagonal_file(path: Path) -> Path:
    rows = []
    for k, us in enumerate(UP):
        d = (us - 1000) / 1000
        rows.append(f"{2 * k},{us},{1.6 * d * d:.6g},{48.2 - 0.5 * d:.4g},{48.0 - 0.5 * d:.4g},"
                    f"{1 + 30 * d ** 3:.6g},{1 + 36 * d ** 3:.6g}")
    return write(path, COAX_MAPPED.replace("Motor PWM (us)", "Motor PWM"), rows)


def test_coaxial_one_pwm_column_drives_both_motors(tmp_path):
    p = coax_diagonal_file(tmp_path / "coax.csv")
    d = load_bench(p, columns=ColumnMap.parse(COAX_MAP))
    assert d.kind == "coaxial"
    duty = (np.array(UP) - 1000) / 1000
    np.testing.assert_allclose(d.duty, np.column_stack([duty, duty]), rtol=1e-14)
    np.testing.assert_allclose(d.thrust_n, 1.6 * duty ** 2 * 9.80665, rtol=1e-5)
    vu, vl = 48.2 - 0.5 * duty, 48.0 - 0.5 * duty
    iu, il = 1 + 30 * duty ** 3, 1 + 36 * duty ** 3
    np.testing.assert_allclose(d.voltage_v, (vu + vl) / 2, rtol=1e-4)
    # the current at the unit's voltage drawing both motors' power
    np.testing.assert_allclose(d.current_a, (vu * iu + vl * il) / ((vu + vl) / 2), rtol=1e-4)
    np.testing.assert_allclose(d.current_a, iu + il, rtol=3e-3)  # about the sum: 0.4 % apart
    assert d.torque_nm is None
    notes = notes_of(d)
    assert ("coax.csv: one ESC column ('Motor PWM') drives both motors: the unit is measured "
            "only on its duty diagonal (upper = lower); a duty split (the yaw of a "
            "differential duty) is outside the data") in d.assumptions
    assert "two supply voltages (upper 'Upper V', lower 'Lower V'): the unit's voltage is " \
           "their mean; they differ by up to 0.2 V (0.42 %)" in notes
    assert "the unit's current is both motors' current together" in notes
    assert d.assumptions[-1].startswith("warning: no torque column: the unit's reaction torque, "
                                        "and so the yaw authority it gives, is unknown")
    assert "--torque-per-thrust" in d.assumptions[-1]


def test_lower_motor_columns_need_a_coaxial_mapping(tmp_path):
    p = coax_diagonal_file(tmp_path / "coax.csv")
    single = COAX_MAP.replace("esc_lower=Motor PWM:us,", "")
    with raises_input_error(str(p), "belongs to a coaxial unit", "esc_lower"):
        load_bench(p, columns=ColumnMap.parse(single))
    no_upper = COAX_MAP.replace("current=Upper A:A,", "")
    with raises_input_error(str(p), "a lower motor's current without the upper's"):
        load_bench(p, columns=ColumnMap.parse(no_upper))


def test_torque_per_thrust_for_a_single_unit(tmp_path):
    rows = ["0,1000,0.3,12.0,0.5"] * 2 + sweep_rows(UP[2:], t0=4, thrust_at=lambda us: 0.3 + 8 * (
        us / 1000 - 1) ** 2)
    p = write(tmp_path / "nq.csv", HEADER, rows)
    d = load_bench(p, torque_per_thrust=0.015)
    # the tare offset (0.3 N) comes off thrust and the assumed torque alike
    np.testing.assert_allclose(d.torque_nm, 0.015 * d.thrust_n, rtol=1e-12)
    np.testing.assert_allclose(d.thrust_n, 8 * ((np.array(UP[2:]) - 1000) / 1000) ** 2,
                               rtol=1e-5)
    assert ("nq.csv: no torque column: reaction torque taken as 0.015 m x thrust "
            "(--torque-per-thrust, assumed, not measured): the fitted torque is this "
            "assumption") in d.assumptions
    assert not any(a.startswith("warning: no torque column") for a in d.assumptions)
    with_q = write(tmp_path / "q.csv", "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)",
                   ["1100,0.01,0.5,12", "1500,0.04,2.0,12"])
    with raises_input_error(str(with_q), "this file has 'Torque (N·m)'",
                            "parameter 'torque_per_thrust'"):
        load_bench(with_q, torque_per_thrust=0.015)
    with raises_input_error("must be positive", "parameter 'torque_per_thrust'"):
        load_bench(p, torque_per_thrust=-0.01)


def test_torque_per_thrust_for_a_coaxial_unit_split_by_the_motors_currents(tmp_path):
    """Each rotor's torque k T_i, each motor's current Q_i / Kt: the net torque
    k (T_u - T_l) comes back exactly (by hand: k T (I_u - I_l) / (I_u + I_l))."""
    k, kt = 0.012, 0.02  # m; N·m per A
    rows = []
    grid = [(u, lo) for u in (1200, 1500, 1800) for lo in (1200, 1500, 1800)]
    for n, (u, lo) in enumerate(grid):
        tu, tl = 6 * ((u - 1000) / 1000) ** 2, 5 * ((lo - 1000) / 1000) ** 2
        rows.append(f"{n},{u},{lo},{tu + tl:.9g},16.0,16.0,{k * tu / kt:.9g},{k * tl / kt:.9g}")
    p = write(tmp_path / "coax2.csv", "t,U,L,F,Vu,Vl,Iu,Il", rows)
    cmap = ColumnMap.parse("esc=U:us,esc_lower=L:us,thrust=F:N,voltage=Vu:V,"
                           "voltage_lower=Vl:V,current=Iu:A,current_lower=Il:A")
    d = load_bench(p, columns=cmap, torque_per_thrust=k)
    tu = 6 * ((np.array([g[0] for g in grid]) - 1000) / 1000) ** 2
    tl = 5 * ((np.array([g[1] for g in grid]) - 1000) / 1000) ** 2
    np.testing.assert_allclose(d.torque_nm, k * (tu - tl), rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(d.current_a, k * (tu + tl) / kt, rtol=1e-7)
    assert any("net torque taken as 0.012 m x thrust x (I_upper - I_lower)" in a
               for a in d.assumptions)
    assert "net torque positive opposing the upper rotor (checked on differential duties)" \
        in d.assumptions
    # without the motors' own currents the split is unknown
    no_split = ColumnMap.parse("esc=U:us,esc_lower=L:us,thrust=F:N,voltage=Vu:V")
    with raises_input_error(str(p), "needs each motor's current"):
        load_bench(p, columns=no_split, torque_per_thrust=k)


def test_coaxial_tyto_header_with_each_motors_voltage_and_current(tmp_path):
    header = ("Time (s),ESC signal 1 (µs),ESC signal 2 (µs),Thrust (N),Voltage 1 (V),"
              "Voltage 2 (V),Current 1 (A),Current 2 (A)")
    rows = ["0,1200,1200,2.0,16.0,16.0,1.0,1.2", "1,1500,1500,6.0,15.8,15.8,4.0,4.6",
            "2,1800,1800,11.0,15.6,15.6,9.0,10.4"]
    d = load_bench(write(tmp_path / "coax.csv", header, rows))
    assert d.kind == "coaxial"
    np.testing.assert_allclose(d.current_a, [2.2, 8.6, 19.4], rtol=1e-14)  # one supply: sum
    np.testing.assert_array_equal(d.voltage_v, [16.0, 15.8, 15.6])
    assert ("coax.csv: upper and lower duty are equal on every row: the unit is measured only "
            "on its duty diagonal (upper = lower); a duty split (the yaw of a differential "
            "duty) is outside the data") in d.assumptions
    assert "they differ by up to 0 V (0 %)" in notes_of(d)
