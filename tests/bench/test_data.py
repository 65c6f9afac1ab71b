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
