"""Tests of rotortune.bench.table: bench files of every dialect read into SI columns.

Every input is written into tmp_path from the documented format; expected SI values are worked
out by hand (1 gf = 0.00980665 N, 1 kgf = 9.80665 N, 1 g = 9.80665 m/s²).
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from rotortune.bench.table import ColumnMap, ColumnSpec, read_bench_file
from rotortune.core.errors import InputError

# The full Tyto Robotics / RCbenchmark / Flight Stand header, trailing comma included.
FULL_HEADER = (
    "Time (s),ESC signal (µs),Servo 1 (µs),Servo 2 (µs),Servo 3 (µs),AccX (g),AccY (g),"
    "AccZ (g),Torque (N·m),Thrust (N),Voltage (V),Current (A),Motor Electrical Speed (RPM),"
    "Motor Optical Speed (RPM),Electrical Power (W),Mechanical Power (W),Motor Efficiency (%),"
    "Propeller Mech. Efficiency (N/W),Overall Efficiency (N/W),Vibration (g),App message,"
)
# Rows of that header: time, esc, 3 servos, acc xyz, torque, thrust, V, A, rpm, optical rpm,
# electrical and mechanical power, motor efficiency, two efficiencies, vibration, message.
FULL_ROWS = [
    "0.0,1000,,,,0.01,0.02,-1.0,0.001,0.02,12.0,0.1,0,0,1.2,0,0,0,0,0.05,,",
    "2.0,1500,,,,0.02,0.03,-1.01,0.05,2.0,11.8,5.0,9000,0,59,40,67,0.03,0.03,0.5,,",
    "4.0,2000,,,,0.5,0.03,-1.02,0.1,5.0,11.5,12.0,15000,0,138,100,72,0.05,0.04,0.9,,",
]
G = 9.80665


def write(path: Path, text: str, *, encoding: str = "utf-8", newline: str = "\n") -> Path:
    """Write `text` (lines joined by "\\n") with the given encoding and line ending."""
    path.write_bytes(text.replace("\n", newline).encode(encoding))
    return path


def table_text(header: str, rows: list[str]) -> str:
    return "\n".join([header, *rows]) + "\n"


def small(header: str = "Time (s),ESC signal (µs),Thrust (N),Voltage (V)",
          rows: tuple[str, ...] = ("0,1000,0.0,12.0", "1,1500,1.0,11.9", "2,2000,3.0,11.8")):
    return table_text(header, list(rows))


@contextmanager
def raises_input_error(*parts: str):
    """Expect one InputError whose message contains every one of `parts`."""
    with pytest.raises(InputError) as info:
        yield info
    msg = str(info.value)
    for part in parts:
        assert part in msg, f"{part!r} not in {msg!r}"


# --- Tyto / RCbenchmark / Flight Stand CSV ---------------------------------------------------


def test_full_tyto_header_read_into_si_columns(tmp_path):
    p = write(tmp_path / "full.csv", table_text(FULL_HEADER, FULL_ROWS))
    t = read_bench_file(p)
    c = t.columns
    assert set(c) == {"time_s", "esc_us", "acc_x_m_s2", "acc_y_m_s2", "acc_z_m_s2", "torque_nm",
                      "thrust_n", "voltage_v", "current_a", "rpm", "vibration_m_s2"}
    assert len(t) == 3
    assert t.lines.tolist() == [2, 3, 4]
    np.testing.assert_allclose(c["time_s"], [0.0, 2.0, 4.0], rtol=0, atol=0)
    np.testing.assert_allclose(c["esc_us"], [1000.0, 1500.0, 2000.0], rtol=0, atol=0)
    np.testing.assert_allclose(c["thrust_n"], [0.02, 2.0, 5.0], rtol=1e-15)
    np.testing.assert_allclose(c["torque_nm"], [0.001, 0.05, 0.1], rtol=1e-15)
    np.testing.assert_allclose(c["voltage_v"], [12.0, 11.8, 11.5], rtol=1e-15)
    np.testing.assert_allclose(c["current_a"], [0.1, 5.0, 12.0], rtol=1e-15)
    np.testing.assert_allclose(c["rpm"], [0.0, 9000.0, 15000.0], rtol=0, atol=0)
    # 0.5 g = 4.903325 m/s², -1 g = -9.80665 m/s²
    np.testing.assert_allclose(c["acc_x_m_s2"], [0.0980665, 0.196133, 4.903325], rtol=1e-14)
    np.testing.assert_allclose(c["acc_z_m_s2"], [-9.80665, -9.9047165, -10.002783], rtol=1e-14)
    np.testing.assert_allclose(c["vibration_m_s2"], [0.4903325, 4.903325, 8.825985], rtol=1e-14)
    notes = "\n".join(t.notes)
    assert "format: Tyto/RCbenchmark CSV" in notes
    ignored = next(n for n in t.notes if n.startswith("ignored columns:"))
    for h in ("Servo 1 (µs)", "Servo 2 (µs)", "Servo 3 (µs)", "Electrical Power (W)",
              "Mechanical Power (W)", "Motor Efficiency (%)", "Propeller Mech. Efficiency (N/W)",
              "Overall Efficiency (N/W)", "App message"):
        assert h in ignored
    assert ", ," not in ignored and not ignored.endswith(", ")  # trailing comma is no column
    assert "column 'Motor Optical Speed (RPM)' is all zero (no sensor): ignored" in t.notes
    assert "acc_x [g] x9.80665 -> m/s²" in notes
    assert not t.coaxial
    assert t.headers["thrust_n"] == "Thrust (N)"


@pytest.mark.parametrize("unit, value, expected_n", [
    ("N", "2.5", 2.5),
    ("kgf", "0.5", 0.5 * G),  # 4.903325 N
    ("gf", "100", 0.980665),
])
def test_thrust_unit_converted_to_newton(tmp_path, unit, value, expected_n):
    header = (f"Time (s),ESC signal (µs),Thrust ({unit}),Voltage (V),"
              f"Overall Efficiency ({unit}/W),Propeller Mech. Efficiency ({unit}/W)")
    p = write(tmp_path / "t.csv", table_text(header, ["0,1000,0,12,0,0",
                                                      f"1,1800,{value},12,0.5,0.7"]))
    t = read_bench_file(p)
    assert t.columns["thrust_n"][1] == pytest.approx(expected_n, rel=1e-14)
    notes = "\n".join(t.notes)
    if unit == "N":
        assert "thrust [N]" in notes
    else:
        assert f"thrust [{unit}] x{expected_n / float(value):.6g} -> N" in notes
    assert f"Overall Efficiency ({unit}/W)" in notes  # efficiencies ignored, listed


@pytest.mark.parametrize("us", ["µs", "us", "\u03bcs"])
def test_esc_signal_in_microseconds_any_spelling(tmp_path, us):
    p = write(tmp_path / "e.csv", small(f"Time (s),ESC signal ({us}),Thrust (N),Voltage (V)"))
    t = read_bench_file(p)
    np.testing.assert_array_equal(t.columns["esc_us"], [1000.0, 1500.0, 2000.0])
    assert f"esc [{us}]" in "\n".join(t.notes)


@pytest.mark.parametrize("unit, factor", [
    ("N·m", 1.0),           # U+00B7 middle dot
    ("N\u22c5m", 1.0),      # U+22C5 dot operator
    ("N-m", 1.0),
    ("Nm", 1.0),
    ("N.m", 1.0),
    ("kgf·cm", G / 100.0),  # 0.0980665 N·m per kgf·cm
    ("N·mm", 1e-3),
])
def test_torque_unit_spellings(tmp_path, unit, factor):
    header = f"Time (s),ESC signal (µs),Torque ({unit}),Thrust (N),Voltage (V)"
    p = write(tmp_path / "q.csv", table_text(header, ["0,1000,0.0,0.0,12", "1,1500,0.05,1.0,12",
                                                      "2,2000,0.12,3.0,12"]))
    t = read_bench_file(p)
    np.testing.assert_allclose(t.columns["torque_nm"], np.array([0.0, 0.05, 0.12]) * factor,
                               rtol=1e-14)
    assert t.headers["torque_nm"] == f"Torque ({unit})"


def test_utf8_byte_order_mark_is_noted_and_does_not_hide_the_first_column(tmp_path):
    p = write(tmp_path / "bom.csv", small(), encoding="utf-8-sig")
    assert p.read_bytes().startswith(b"\xef\xbb\xbf")
    t = read_bench_file(p, require=("esc", "thrust", "time"))
    np.testing.assert_array_equal(t.columns["time_s"], [0.0, 1.0, 2.0])
    assert "UTF-8 with byte-order mark" in t.notes


def test_latin1_file_with_single_byte_micro_sign(tmp_path):
    text = small("Time (s),ESC signal (µs),Torque (N·m),Thrust (gf),Voltage (V)",
                 ("0,1000,0.0,0,12.0", "1,1500,0.02,100,11.9", "2,2000,0.05,250,11.8"))
    p = write(tmp_path / "latin1.csv", text, encoding="latin-1")
    raw = p.read_bytes()
    assert b"(\xb5s)" in raw and b"N\xb7m" in raw  # µ and · as single bytes
    t = read_bench_file(p)
    # Windows-1252 agrees with Latin-1 on 0xA0-0xFF
    assert "not UTF-8 (byte 0xB5 on line 1): decoded as Windows-1252" in t.notes
    np.testing.assert_array_equal(t.columns["esc_us"], [1000.0, 1500.0, 2000.0])
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.980665, 2.4516625], rtol=1e-14)
    np.testing.assert_allclose(t.columns["torque_nm"], [0.0, 0.02, 0.05], rtol=1e-15)


def test_cr_only_line_endings_keep_line_numbers(tmp_path):
    p = write(tmp_path / "cr.csv", small(), newline="\r")
    assert b"\n" not in p.read_bytes()
    t = read_bench_file(p)
    assert "CR-only line endings" in t.notes
    assert t.lines.tolist() == [2, 3, 4]
    np.testing.assert_array_equal(t.columns["thrust_n"], [0.0, 1.0, 3.0])


def test_crlf_line_endings(tmp_path):
    p = write(tmp_path / "crlf.csv", small(), newline="\r\n")
    t = read_bench_file(p)
    assert t.lines.tolist() == [2, 3, 4]
    np.testing.assert_array_equal(t.columns["voltage_v"], [12.0, 11.9, 11.8])


def test_trailing_comma_on_header_and_rows(tmp_path):
    p = write(tmp_path / "tc.csv", small("Time (s),ESC signal (µs),Thrust (N),Voltage (V),",
                                         ("0,1000,0.0,12.0,", "1,1500,1.0,11.9,",
                                          "2,2000,3.0,11.8,")))
    t = read_bench_file(p)
    np.testing.assert_array_equal(t.columns["voltage_v"], [12.0, 11.9, 11.8])
    assert not any(n.startswith("ignored columns") for n in t.notes)


def test_app_message_rows_skipped_with_a_note(tmp_path):
    header = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Current (A),App message,"
    rows = [",,,,,Tare complete,",
            "0.5,1000,0.01,12.0,0.1,,",
            '1.0,1500,1.5,11.9,3.0,"Step 2, holding",',
            ",,,,,Test finished,"]
    p = write(tmp_path / "msg.csv", table_text(header, rows))
    t = read_bench_file(p)
    assert t.lines.tolist() == [3, 4]
    np.testing.assert_array_equal(t.columns["thrust_n"], [0.01, 1.5])
    np.testing.assert_array_equal(t.columns["current_a"], [0.1, 3.0])
    assert "2 rows without measurements skipped" in t.notes
    assert "ignored columns: App message" in t.notes


def test_extra_columns_of_particular_tests_ignored_and_listed(tmp_path):
    header = ("Time (s),ESC signal (µs),Thrust (kgf),Voltage (V),90% settling time (s),"
              "Max acceleration (RPM/s),Airspeed (m/s),Temperature (°C),Comment")
    rows = ["0,1000,0.00,12.0,0.31,15000,0.0,24.5,start",
            "1,1500,0.25,11.9,n/a,16000,3.2,25.0,",  # text in an ignored column is no error
            "2,2000,0.60,11.8,0.28,,3.5,26.1,end"]
    p = write(tmp_path / "extra.csv", table_text(header, rows))
    t = read_bench_file(p, require=("esc", "thrust", "time"))
    assert set(t.columns) == {"time_s", "esc_us", "thrust_n", "voltage_v"}
    np.testing.assert_array_equal(t.columns["time_s"], [0.0, 1.0, 2.0])  # not the settling time
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.25 * G, 0.6 * G], rtol=1e-14)
    assert ("ignored columns: 90% settling time (s), Max acceleration (RPM/s), Airspeed (m/s), "
            "Temperature (°C), Comment") in t.notes


def test_stand_without_torque_cell(tmp_path):
    t = read_bench_file(write(tmp_path / "nt.csv", small()))
    assert not t.has("torque_nm")
    assert t.has("thrust_n")


def test_reversed_thrust_and_torque_signs_flipped_with_notes(tmp_path):
    header = "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["1000,0.001,0.01,12", "1300,-0.02,-0.8,12", "1600,-0.05,-2.0,12",
            "1900,-0.09,-3.5,12"]
    t = read_bench_file(write(tmp_path / "neg.csv", table_text(header, rows)))
    np.testing.assert_allclose(t.columns["thrust_n"], [-0.01, 0.8, 2.0, 3.5], rtol=1e-15)
    np.testing.assert_allclose(t.columns["torque_nm"], [-0.001, 0.02, 0.05, 0.09], rtol=1e-15)
    notes = "\n".join(t.notes)
    assert "thrust negative at high signal" in notes and "sign flipped" in notes
    assert "torque negative at high signal (mounting)" in notes


def test_positive_signs_left_alone(tmp_path):
    header = "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["1000,0.0,0.0,12", "1500,0.03,1.0,12", "2000,0.08,3.0,12"]
    t = read_bench_file(write(tmp_path / "pos.csv", table_text(header, rows)))
    np.testing.assert_array_equal(t.columns["thrust_n"], [0.0, 1.0, 3.0])
    np.testing.assert_array_equal(t.columns["torque_nm"], [0.0, 0.03, 0.08])
    assert not any("flipped" in n for n in t.notes)


def test_only_torque_sign_flipped(tmp_path):
    header = "ESC signal (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["1000,0.0,0.0,12", "1500,-0.03,1.0,12", "2000,-0.08,3.0,12"]
    t = read_bench_file(write(tmp_path / "q.csv", table_text(header, rows)))
    np.testing.assert_array_equal(t.columns["thrust_n"], [0.0, 1.0, 3.0])
    np.testing.assert_array_equal(t.columns["torque_nm"], [0.0, 0.03, 0.08])
    assert not any(n.startswith("thrust negative") for n in t.notes)
    assert any(n.startswith("torque negative") for n in t.notes)


@pytest.mark.parametrize("upper, lower", [("ESC signal 1", "ESC signal 2"), ("ESC A", "ESC B"),
                                          ("ESC upper", "ESC lower")])
def test_coaxial_header_two_esc_signals(tmp_path, upper, lower):
    header = f"Time (s),{upper} (µs),{lower} (µs),Torque (N·m),Thrust (N),Voltage (V)"
    rows = ["0,1000,1000,0.0,0.0,16", "1,1800,1200,0.06,5.0,16", "2,1200,1800,-0.05,4.5,16"]
    t = read_bench_file(write(tmp_path / "coax.csv", table_text(header, rows)))
    assert t.coaxial
    np.testing.assert_array_equal(t.columns["esc_us"], [1000.0, 1800.0, 1200.0])
    np.testing.assert_array_equal(t.columns["esc_lower_us"], [1000.0, 1200.0, 1800.0])
    # net torque is left as recorded here: its sign is checked on differential duties later
    np.testing.assert_array_equal(t.columns["torque_nm"], [0.0, 0.06, -0.05])


def test_comment_and_blank_lines_before_header(tmp_path):
    text = "# exported by a bench script\n\n" + small()
    t = read_bench_file(write(tmp_path / "c.csv", text))
    assert t.header_line == 3
    assert t.lines.tolist() == [4, 5, 6]


# --- column mappings ---------------------------------------------------------------------------


def test_column_map_parse_command_line_syntax():
    m = ColumnMap.parse("esc=PWM:us,thrust=F:kgf,voltage=V:V")
    assert dict(m.columns) == {"esc": ColumnSpec("PWM", "us"), "thrust": ColumnSpec("F", "kgf"),
                               "voltage": ColumnSpec("V", "V")}
    assert m.delimiter is None and m.decimal == "."


def test_column_map_parse_index_and_unit_from_header():
    m = ColumnMap.parse(" esc = 1 : us , thrust=Thrust (kgf), voltage=3:V,")
    assert m.columns["esc"] == ColumnSpec(1, "us")
    assert m.columns["thrust"] == ColumnSpec("Thrust (kgf)", None)
    assert m.columns["voltage"] == ColumnSpec(3, "V")


@pytest.mark.parametrize("text, part", [
    ("esc,thrust=F:kgf", "'esc' is not QUANTITY=COLUMN[:UNIT]"),
    ("speed=F:kgf", "unknown quantity 'speed'"),
    ("esc=0:us,thrust=2:N", "1-based"),
])
def test_column_map_parse_errors(text, part):
    with raises_input_error(part, "parameter 'columns'") as info:
        ColumnMap.parse(text)
    assert info.value.parameter == "columns"


def test_mapped_csv_with_units(tmp_path):
    text = table_text("Time,PWM,F,V,Note", ["0.0,1100,0.20,16.4,a", "0.5,1500,1.50,16.1,b",
                                            "1.0,1900,3.10,15.7,c"])
    p = write(tmp_path / "mapped.csv", text)
    t = read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=F:kgf,voltage=V:V"))
    assert set(t.columns) == {"esc_us", "thrust_n", "voltage_v"}
    np.testing.assert_array_equal(t.columns["esc_us"], [1100.0, 1500.0, 1900.0])
    np.testing.assert_allclose(t.columns["thrust_n"], [1.96133, 14.709975, 30.400615],
                               rtol=1e-14)
    np.testing.assert_array_equal(t.columns["voltage_v"], [16.4, 16.1, 15.7])
    assert "thrust [kgf] x9.80665 -> N" in "\n".join(t.notes)
    assert t.headers == {"esc_us": "PWM", "thrust_n": "F", "voltage_v": "V"}


def test_mapped_unit_read_from_header(tmp_path):
    p = write(tmp_path / "m.csv", table_text("PWM (ms),Force (gf),Vbat (mV)",
                                             ["1.0,0,12000", "1.5,100,11950"]))
    t = read_bench_file(p, ColumnMap.parse("esc=PWM (ms),thrust=Force (gf),voltage=Vbat (mV)"))
    np.testing.assert_allclose(t.columns["esc_us"], [1000.0, 1500.0], rtol=1e-15)
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.980665], rtol=1e-14)
    np.testing.assert_allclose(t.columns["voltage_v"], [12.0, 11.95], rtol=1e-14)


def test_headerless_whitespace_table_by_index(tmp_path):
    text = "1100   0.20\t16.4  7\n1500 1.50 16.1 8\n\n  1900  3.10  15.7 9\n"
    p = write(tmp_path / "log.txt", text)
    t = read_bench_file(p, ColumnMap.parse("esc=1:us,thrust=2:kgf,voltage=3:V"))
    assert t.lines.tolist() == [1, 2, 4]
    np.testing.assert_array_equal(t.columns["esc_us"], [1100.0, 1500.0, 1900.0])
    np.testing.assert_allclose(t.columns["thrust_n"], [1.96133, 14.709975, 30.400615],
                               rtol=1e-14)
    np.testing.assert_array_equal(t.columns["voltage_v"], [16.4, 16.1, 15.7])
    assert "separator whitespace" in t.notes


def test_tab_separated_tyto_export_with_spaces_in_names(tmp_path):
    header = "Time (s)\tESC signal (µs)\tThrust (kgf)\tVoltage (V)\tApp message"
    rows = ["0\t1000\t0\t12.0\t", "1\t1500\t0.25\t11.9\tTare complete",
            "2\t2000\t0.6\t11.8\t"]
    t = read_bench_file(write(tmp_path / "tab.tsv", table_text(header, rows)))
    assert "separator '\\t'" in t.notes
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.25 * G, 0.6 * G], rtol=1e-14)
    np.testing.assert_array_equal(t.columns["voltage_v"], [12.0, 11.9, 11.8])


def test_semicolon_separator_with_decimal_comma(tmp_path):
    text = table_text("PWM;F;V", ["1100;0,2;16,4", "1500;1,5;16,1", "1900;3,1;15,7"])
    p = write(tmp_path / "eu.csv", text)
    t = read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=F:kgf,voltage=V:V"))
    np.testing.assert_allclose(t.columns["thrust_n"], [1.96133, 14.709975, 30.400615],
                               rtol=1e-14)
    np.testing.assert_array_equal(t.columns["voltage_v"], [16.4, 16.1, 15.7])
    assert "separator ';'" in t.notes
    assert "decimal comma" in t.notes


def test_yaml_column_map_with_delimiter_and_decimal(tmp_path):
    mapping = write(tmp_path / "map.yaml", (
        "columns:\n"
        "  esc: {column: 1, unit: us}\n"
        "  thrust: {column: Schub, unit: gf}\n"
        "  voltage: Spannung (V)\n"
        "delimiter: ';'\n"
        "decimal: ','\n"))
    m = ColumnMap.parse(str(mapping))
    assert m == ColumnMap.from_yaml(mapping)
    assert dict(m.columns) == {"esc": ColumnSpec(1, "us"), "thrust": ColumnSpec("Schub", "gf"),
                               "voltage": ColumnSpec("Spannung (V)", None)}
    assert m.delimiter == ";" and m.decimal == ","
    # integers only in the first rows: the decimal comma comes from the mapping, not detection
    text = table_text("PWM;Schub;Spannung (V)", ["1000;0;12", "1500;100;12", "1800;250,5;11,5"])
    t = read_bench_file(write(tmp_path / "de.csv", text), m)
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.980665, 2.456565825],
                               rtol=1e-14)
    np.testing.assert_array_equal(t.columns["voltage_v"], [12.0, 12.0, 11.5])
    assert "decimal comma" in t.notes


def test_yaml_column_map_without_extension(tmp_path):
    mapping = write(tmp_path / "bench_columns", "columns:\n  esc: {column: 1, unit: us}\n"
                                                "  thrust: {column: 2, unit: N}\n")
    assert ColumnMap.parse(str(mapping)).columns["thrust"] == ColumnSpec(2, "N")


@pytest.mark.parametrize("text, part", [
    ("columns: [esc, thrust]\n", "expected a mapping with a 'columns' section"),
    ("esc: 1\n", "expected a mapping with a 'columns' section"),
    ("columns:\n  esc: {unit: us}\n", "field 'columns.esc'"),
    ("columns:\n  esc: {column: 0, unit: us}\n", "1-based"),
    ("columns:\n  esc: {column: 1, unit: us}\ndecimal: ';'\n", "field 'decimal'"),
    ("columns: {esc: [1, 2\n", "not valid YAML"),
])
def test_yaml_column_map_errors_name_the_file(tmp_path, text, part):
    mapping = write(tmp_path / "map.yaml", text)
    with raises_input_error(str(mapping), part):
        ColumnMap.from_yaml(mapping)


def test_yaml_column_map_not_found(tmp_path):
    with raises_input_error(str(tmp_path / "nope.yaml"), "column mapping file not found"):
        ColumnMap.parse(str(tmp_path / "nope.yaml"))


def test_mapped_duty_in_percent(tmp_path):
    p = write(tmp_path / "d.csv", table_text("D,F,V", ["0,0,12", "50,1.0,12", "100,2.5,12"]))
    t = read_bench_file(p, ColumnMap.parse("duty=D:%,thrust=F:N,voltage=V:V"))
    np.testing.assert_allclose(t.columns["duty"], [0.0, 0.5, 1.0], rtol=1e-15)
    assert "esc_us" not in t.columns


# --- bad input -----------------------------------------------------------------------------------


def test_empty_file(tmp_path):
    p = write(tmp_path / "empty.csv", "")
    with raises_input_error(str(p), "file is empty"):
        read_bench_file(p)


def test_blank_lines_only(tmp_path):
    p = write(tmp_path / "blank.csv", "\n  \n\r\n")
    with raises_input_error(str(p), "empty"):
        read_bench_file(p)


def test_comments_only(tmp_path):
    p = write(tmp_path / "c.csv", "# nothing here\n# yet\n")
    with raises_input_error(str(p), "no table rows"):
        read_bench_file(p)


def test_header_without_data_rows(tmp_path):
    p = write(tmp_path / "h.csv", "Time (s),ESC signal (µs),Thrust (N),Voltage (V)\n")
    with raises_input_error(str(p), "no data rows"):
        read_bench_file(p)


@pytest.mark.parametrize("header, want", [
    ("Time (s),ESC signal (µs),Voltage (V)", "Thrust"),
    ("Time (s),Thrust (N),Voltage (V)", "ESC signal"),
])
def test_missing_required_column(tmp_path, header, want):
    p = write(tmp_path / "m.csv", table_text(header, ["0,1000,12"]))
    with raises_input_error(f"{p}:1", "missing column", want):
        read_bench_file(p)


def test_missing_column_names_the_header_line_after_comments(tmp_path):
    p = write(tmp_path / "m.csv",
              "# bench v2\n\nTime (s),ESC signal (µs),Voltage (V)\n0,1000,12\n")
    with raises_input_error(f"{p}:3", "missing column"):
        read_bench_file(p)


def test_non_numeric_cell(tmp_path):
    p = write(tmp_path / "n.csv", small(rows=("0,1000,0.0,12.0", "1,1500,1.0,11.9",
                                              "2,2000,abc,11.8")))
    with raises_input_error(f"{p}:4", "column 'Thrust (N)'", "'abc' is not a number"):
        read_bench_file(p)


@pytest.mark.parametrize("cell", ["NaN", "nan", "inf", "-Infinity"])
def test_nan_or_infinite_cell(tmp_path, cell):
    p = write(tmp_path / "nan.csv", small(rows=("0,1000,0.0,12.0", f"1,1500,1.0,{cell}")))
    with raises_input_error(f"{p}:3", "column 'Voltage (V)'", f"'{cell}'", "not a finite"):
        read_bench_file(p)


def test_empty_cell_in_a_used_column(tmp_path):
    p = write(tmp_path / "e.csv", small(rows=("0,1000,0.0,12.0", "1,1500,,11.9",
                                              "2,2000,3.0,11.8")))
    with raises_input_error(f"{p}:3", "column 'Thrust (N)'", "empty cell"):
        read_bench_file(p)


def test_required_column_entirely_empty(tmp_path):
    p = write(tmp_path / "e.csv", small(rows=("0,1000,,12.0", "1,1500,,11.9")))
    with raises_input_error(str(p), "column 'Thrust (N)'", "empty"):
        read_bench_file(p)


def test_optional_column_entirely_empty_is_ignored(tmp_path):
    header = "Time (s),ESC signal (µs),Thrust (N),Voltage (V),Current (A)"
    p = write(tmp_path / "e.csv", table_text(header, ["0,1000,0.0,12.0,", "1,1500,1.0,11.9,"]))
    t = read_bench_file(p)
    assert "current_a" not in t.columns
    assert "column 'Current (A)' is empty: ignored" in t.notes


def test_row_with_too_few_fields(tmp_path):
    p = write(tmp_path / "f.csv", small(rows=("0,1000,0.0,12.0", "1,1500")))
    with raises_input_error(f"{p}:3", "row has 2 fields, the header has 4"):
        read_bench_file(p)


def test_headerless_row_with_too_few_fields(tmp_path):
    p = write(tmp_path / "f.txt", "1100 0.2 16.4\n1500 1.5\n")
    with raises_input_error(f"{p}:2", "column 'column 3'", "2 fields"):
        read_bench_file(p, ColumnMap.parse("esc=1:us,thrust=2:kgf,voltage=3:V"))


@pytest.mark.parametrize("name, text, part", [
    ("notes.yaml", "columns:\n  thrust: F\n", "not a table"),
    ("readme.txt", "Bench\nThis file has no table in it\n", "not a table"),
    ("page.html", "<html><body><p>hello, world</p></body></html>\n", "not a bench table"),
])
def test_file_that_is_not_a_table(tmp_path, name, text, part):
    p = write(tmp_path / name, text)
    with raises_input_error(f"{p}:1", part):
        read_bench_file(p)


def test_binary_file(tmp_path):
    p = tmp_path / "log.bin"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)))
    with raises_input_error(str(p), "binary file"):
        read_bench_file(p)


def test_file_not_found(tmp_path):
    p = tmp_path / "missing.csv"
    with raises_input_error(str(p), "file not found"):
        read_bench_file(p)


def test_folder_instead_of_file(tmp_path):
    with raises_input_error(str(tmp_path), "folder"):
        read_bench_file(tmp_path)


def test_unknown_unit_in_header(tmp_path):
    p = write(tmp_path / "u.csv", small("Time (s),ESC signal (µs),Thrust (lbs),Voltage (V)"))
    with raises_input_error(f"{p}:1", "column 'Thrust (lbs)'", "unit 'lbs'", "kgf", "gf"):
        read_bench_file(p)


def test_unknown_unit_in_mapping(tmp_path):
    p = write(tmp_path / "u.csv", table_text("PWM,F,V", ["1500,1,12"]))
    with raises_input_error(str(p), "column 'F'", "unit 'stone' is not a known force unit"):
        read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=F:stone,voltage=V:V"))


def test_headerless_table_without_mapping(tmp_path):
    p = write(tmp_path / "h.txt", "1100 0.2 16.4\n1500 1.5 16.1\n")
    with raises_input_error(f"{p}:1", "no header row", "--columns"):
        read_bench_file(p)


def test_mapping_names_a_missing_column(tmp_path):
    p = write(tmp_path / "m.csv", table_text("PWM,F,V", ["1500,1,12"]))
    with raises_input_error(f"{p}:1", "column 'Force'", "missing column", "PWM, F, V"):
        read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=Force:kgf"))


def test_mapping_index_beyond_the_header(tmp_path):
    p = write(tmp_path / "m.csv", table_text("PWM,F,V", ["1500,1,12"]))
    with raises_input_error(f"{p}:1", "column 7 does not exist", "3 columns"):
        read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=7:kgf"))


def test_mapping_by_name_on_a_headerless_table(tmp_path):
    p = write(tmp_path / "h.txt", "1100 0.2 16.4\n1500 1.5 16.1\n")
    with raises_input_error(str(p), "column 'PWM'", "no header row"):
        read_bench_file(p, ColumnMap.parse("esc=PWM:us,thrust=2:kgf"))


def test_mapping_without_a_unit(tmp_path):
    p = write(tmp_path / "h.txt", "1100 0.2 16.4\n1500 1.5 16.1\n")
    with raises_input_error(str(p), "column 'column 2'", "no unit for thrust"):
        read_bench_file(p, ColumnMap.parse("esc=1:us,thrust=2,voltage=3:V"))


def test_mapping_without_thrust(tmp_path):
    p = write(tmp_path / "m.csv", table_text("PWM,F,V", ["1500,1,12"]))
    with raises_input_error("the column mapping has no 'thrust'"):
        read_bench_file(p, ColumnMap.parse("esc=PWM:us,voltage=V:V"))


# --- what recording programs write before and around the table (issue 13) ----------------------


def test_preamble_before_tyto_header_skipped_with_a_note(tmp_path):
    text = "Time: 2024-05-01 10:22\nRCbenchmark 1580 v1.4\n" + small()
    p = write(tmp_path / "pre.csv", text)
    t = read_bench_file(p, require=("esc", "thrust", "time"))
    assert t.header_line == 3
    assert t.lines.tolist() == [4, 5, 6]
    np.testing.assert_array_equal(t.columns["thrust_n"], [0.0, 1.0, 3.0])
    (note,) = [n for n in t.notes if n.startswith("preamble")]
    assert note == ("preamble: 2 lines before the table skipped (line 1: 'Time: 2024-05-01 "
                    "10:22'; line 2: 'RCbenchmark 1580 v1.4')")
    # a data error still names its real line
    bad = write(tmp_path / "bad.csv", "Time: 2024-05-01 10:22\n" + small(
        rows=("0,1000,0.0,12.0", "1,1500,x,11.9")))
    with raises_input_error(f"{bad}:4", "'x' is not a number"):
        read_bench_file(bad)


def test_preamble_with_two_fields_before_a_wider_header(tmp_path):
    # "Date,2024-05-01" has two fields: fewer than the header below it, so not the header
    text = "Date,2024-05-01\nOperator,J. Doe\n" + small()
    t = read_bench_file(write(tmp_path / "pre2.csv", text))
    assert t.header_line == 3 and t.lines.tolist() == [4, 5, 6]
    assert any(n.startswith("preamble: 2 lines") for n in t.notes)


def test_preamble_skipped_with_a_column_mapping(tmp_path):
    text = "Time: 2024-05-01 10:22\nPWM,F,V\n1100,0.2,16.4\n1500,1.5,16.1\n"
    t = read_bench_file(write(tmp_path / "m.csv", text),
                        ColumnMap.parse("esc=PWM:us,thrust=F:kgf,voltage=V:V"))
    assert t.lines.tolist() == [3, 4]
    np.testing.assert_array_equal(t.columns["esc_us"], [1100.0, 1500.0])
    assert any(n.startswith("preamble: 1 line before the table skipped (line 1: 'Time:")
               for n in t.notes)
    # a headerless whitespace table after a key-value line, mapped by index
    text = "Time: 2024-05-01 10:22\n1100 0.2 16.4\n1500 1.5 16.1\n"
    t = read_bench_file(write(tmp_path / "w.txt", text),
                        ColumnMap.parse("esc=1:us,thrust=2:kgf,voltage=3:V"))
    assert t.lines.tolist() == [2, 3]
    assert any(n.startswith("preamble: 1 line") for n in t.notes)


def test_no_preamble_note_on_a_plain_file(tmp_path):
    t = read_bench_file(write(tmp_path / "plain.csv", small()))
    assert not any(n.startswith("preamble") for n in t.notes)


CP1252_HEADER = ("Time (s),ESC signal (µs),Throttle (‰),Thrust (gf),Voltage (V),"
                 "Motor temperature (°C)")
CP1252_ROWS = ["0,1000,0,0,12.0,21.5", "1,1500,500,100,11.9,22.0", "2,2000,1000,250,11.8,23.0"]


def test_windows_1252_header_decoded_and_noted(tmp_path):
    p = write(tmp_path / "cp.csv", table_text(CP1252_HEADER, CP1252_ROWS), encoding="cp1252")
    raw = p.read_bytes()
    assert b"(\x89)" in raw and b"(\xb0C)" in raw and b"(\xb5s)" in raw  # single bytes
    with pytest.raises(UnicodeDecodeError):
        raw.decode("utf-8")
    t = read_bench_file(p)
    assert "not UTF-8 (byte 0xB5 on line 1): decoded as Windows-1252" in t.notes
    ignored = next(n for n in t.notes if n.startswith("ignored columns:"))
    assert ignored == "ignored columns: Throttle (‰), Motor temperature (°C)"
    np.testing.assert_allclose(t.columns["thrust_n"], [0.0, 0.980665, 2.4516625], rtol=1e-14)
    # the per-mille column mapped as duty: 500 ‰ = 0.5
    m = ColumnMap.parse("duty=Throttle (‰),thrust=Thrust (gf),voltage=Voltage (V)")
    t = read_bench_file(p, m)
    np.testing.assert_allclose(t.columns["duty"], [0.0, 0.5, 1.0], rtol=1e-15)


def test_error_quoting_a_windows_1252_header_shows_the_characters(tmp_path):
    header = "Time (s),ESC signal (µs),Thrust (‰),Voltage (V)"  # a per-mille thrust: no unit
    p = write(tmp_path / "cp.csv", small(header), encoding="cp1252")
    with pytest.raises(InputError) as err:
        read_bench_file(p)
    msg = str(err.value)
    assert "column 'Thrust (‰)'" in msg and "unit '‰' is not a known force unit" in msg
    assert "\x89" not in msg and msg.isprintable()
    # missing column: the header listed in the message reads as written
    p = write(tmp_path / "cp2.csv", table_text("PWM (µs),F (gf),Temp (°C)", ["1500,1,20"]),
              encoding="cp1252")
    with raises_input_error("the header has: PWM (µs), F (gf), Temp (°C)"):
        read_bench_file(p, ColumnMap.parse("esc=PWM (µs),thrust=Force:gf"))


def test_byte_no_windows_encoding_maps_is_shown_as_an_escape(tmp_path):
    # 0x81 is undefined in Windows-1252: Latin-1 maps it to an invisible control character
    p = tmp_path / "odd.csv"
    p.write_bytes(b"Time (s),ESC signal (us),Thrust (\x81),Voltage (V)\n0,1000,0,12\n")
    with pytest.raises(InputError) as err:
        read_bench_file(p)
    msg = str(err.value)
    assert "column 'Thrust (\\x81)'" in msg and "\x81" not in msg
    t_notes: list[str] = []
    from rotortune.core.text_table import decode_table
    decode_table(p, t_notes)
    assert t_notes == ["not UTF-8 (byte 0x81 on line 1) nor Windows-1252: decoded as Latin-1; "
                       "control characters in headers are shown as \\x escapes"]
