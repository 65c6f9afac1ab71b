"""Bench files read into one table of named SI columns.

Reads Tyto Robotics / RCbenchmark / Flight Stand CSV exports by their headers, and any CSV or
whitespace table through a column mapping. Everything found or assumed on the way (encoding,
units, sign flips, ignored columns) is recorded in the table's notes.
"""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.core.text_table import decode_table, is_number, split_table
from rotortune.core.units import SI_UNIT, factor_to_si, known_units
from rotortune.core.yamlfile import read_yaml

#: canonical quantity -> (dimension, SI column name)
QUANTITIES: dict[str, tuple[str, str]] = {
    "time": ("time", "time_s"),
    "esc": ("pwm", "esc_us"),
    "esc_lower": ("pwm", "esc_lower_us"),
    "duty": ("duty", "duty"),
    "duty_lower": ("duty", "duty_lower"),
    "thrust": ("force", "thrust_n"),
    "torque": ("torque", "torque_nm"),
    "voltage": ("voltage", "voltage_v"),
    "voltage_lower": ("voltage", "voltage_lower_v"),
    "current": ("current", "current_a"),
    "current_lower": ("current", "current_lower_a"),
    "rpm": ("speed", "rpm"),
    "rpm_optical": ("speed", "rpm_optical"),
    "acc_x": ("acceleration", "acc_x_m_s2"),
    "acc_y": ("acceleration", "acc_y_m_s2"),
    "acc_z": ("acceleration", "acc_z_m_s2"),
    "vibration": ("acceleration", "vibration_m_s2"),
    "gyro_x": ("rate", "gyro_x_rad_s"),
    "gyro_y": ("rate", "gyro_y_rad_s"),
    "gyro_z": ("rate", "gyro_z_rad_s"),
}

# Tyto/RCbenchmark header names (lower case, before the unit) -> quantity.
_TYTO_NAMES: list[tuple[str, str]] = [
    (r"time", "time"),
    (r"esc( signal)?( ?(1|a|upper|top))?", "esc"),
    (r"esc( signal)? ?(2|b|lower|bottom)", "esc_lower"),
    (r"thrust", "thrust"),
    (r"torque", "torque"),
    (r"voltage( ?(1|a|upper|top))?", "voltage"),
    (r"voltage ?(2|b|lower|bottom)", "voltage_lower"),
    (r"current( ?(1|a|upper|top))?", "current"),
    (r"current ?(2|b|lower|bottom)", "current_lower"),
    (r"motor electrical speed", "rpm"),
    (r"motor optical speed", "rpm_optical"),
    (r"acc ?x", "acc_x"),
    (r"acc ?y", "acc_y"),
    (r"acc ?z", "acc_z"),
    (r"vibration", "vibration"),
    (r"gyro ?x", "gyro_x"),
    (r"gyro ?y", "gyro_y"),
    (r"gyro ?z", "gyro_z"),
]
_HEADER_RE = re.compile(r"^(?P<name>.*?)\s*\((?P<unit>[^()]*)\)\s*$")
# Quantities a bench file needs for fitting; the rest are optional.
_REQUIRED = ("esc", "thrust")


@dataclass(frozen=True)
class ColumnSpec:
    """Where one quantity is in a table and in which unit."""

    column: str | int  # header name, or 1-based column index
    unit: str | None = None  # None: taken from the header's "(unit)"


@dataclass(frozen=True)
class ColumnMap:
    """A column mapping for tables that are not Tyto/RCbenchmark exports.

    Parameters
    ----------
    columns : mapping of quantity -> ColumnSpec
        Quantities are the keys of `QUANTITIES` (``esc``, ``thrust``, ``voltage`` ...).
    delimiter : str or None
        Field separator; None detects ``;``, tab, ``,`` or whitespace.
    decimal : str
        Decimal mark, ``.`` or ``,``.
    """

    columns: Mapping[str, ColumnSpec]
    delimiter: str | None = None
    decimal: str = "."

    @classmethod
    def parse(cls, text: str) -> ColumnMap:
        """Parse ``qty=COLUMN[:UNIT],...`` or the path of a YAML mapping file (errors name
        the parameter ``columns``, the mapping's name wherever it is passed on).

        Examples
        --------
        >>> m = ColumnMap.parse("esc=PWM:us,thrust=Force:kgf,voltage=3:V")
        >>> m.columns["voltage"]
        ColumnSpec(column=3, unit='V')
        """
        path = Path(text)
        if text.endswith((".yaml", ".yml")) or (path.suffix == "" and path.is_file()):
            return cls.from_yaml(path)
        columns: dict[str, ColumnSpec] = {}
        for item in filter(None, (s.strip() for s in text.split(","))):
            if "=" not in item:
                raise InputError(f"'{item}' is not QUANTITY=COLUMN[:UNIT]",
                                 parameter="columns")
            qty, _, rest = item.partition("=")
            unit: str | None
            col, sep, unit = rest.rpartition(":")
            if not sep:
                col, unit = rest, None
            if qty.strip() in columns:
                raise InputError(f"duplicated quantity: {qty.strip()} is mapped to column "
                                 f"'{columns[qty.strip()].column}' and to column "
                                 f"'{col.strip()}'; map it once", parameter="columns")
            columns[qty.strip()] = _spec(col.strip(), unit, field=qty.strip(),
                                         parameter="columns")
        return cls(_checked(columns, parameter="columns"))

    @classmethod
    def from_yaml(cls, path: str | Path) -> ColumnMap:
        """Read a mapping file: ``columns: {thrust: {column: F, unit: kgf}, ...}``."""
        path = Path(path)
        doc, _ = read_yaml(path, "column mapping file not found")
        if not isinstance(doc, dict) or not isinstance(doc.get("columns"), dict):
            raise InputError("expected a mapping with a 'columns' section", file=path)
        columns = {}
        for qty, spec in doc["columns"].items():
            if isinstance(spec, dict):
                if "column" not in spec:
                    raise InputError("expected 'column' (name or 1-based index)", file=path,
                                     field=f"columns.{qty}")
                columns[qty] = _spec(spec["column"], spec.get("unit"), field=f"columns.{qty}",
                                     file=path)
            else:
                columns[qty] = _spec(spec, None, field=f"columns.{qty}", file=path)
        decimal = doc.get("decimal", ".")
        if decimal not in (".", ","):
            raise InputError("decimal must be '.' or ','", file=path, field="decimal")
        return cls(_checked(columns, field=str(path)), doc.get("delimiter"), decimal)


def _spec(col, unit, *, field: str, file=None, parameter=None) -> ColumnSpec:
    if isinstance(col, str) and col.isdigit():
        col = int(col)
    if isinstance(col, int) and col < 1:
        raise InputError("column index is 1-based", file=file, field=field, parameter=parameter)
    unit = None if unit is None else str(unit).strip()
    return ColumnSpec(col, unit or None)


def _checked(columns: dict[str, ColumnSpec], *, field: str | None = None,
             parameter: str | None = None) -> dict[str, ColumnSpec]:
    for qty in columns:
        if qty not in QUANTITIES:
            raise InputError(f"unknown quantity '{qty}' (known: {', '.join(QUANTITIES)})",
                             field=field, parameter=parameter)
    return columns


@dataclass
class BenchTable:
    """One bench file as named SI columns.

    Attributes
    ----------
    path : str
        The file read.
    columns : dict of str -> ndarray
        SI columns named by `QUANTITIES` (``esc_us``, ``thrust_n``, ``torque_nm`` ...).
    lines : ndarray of int
        1-based line number in the file of every row, for messages.
    notes : list of str
        What was found or assumed: format, encoding, units, sign flips, ignored columns.
    headers : dict of str -> str
        SI column name -> the column as the file names it, for messages.
    header_line : int
        1-based line of the header row (comments and blank lines may precede it).
    """

    path: str
    columns: dict[str, np.ndarray]
    lines: np.ndarray
    notes: list[str] = field(default_factory=list)
    headers: dict[str, str] = field(default_factory=dict)
    header_line: int = 1

    def __len__(self) -> int:
        return len(self.lines)

    def has(self, name: str) -> bool:
        """True if the SI column `name` (e.g. ``torque_nm``) is present."""
        return name in self.columns

    @property
    def coaxial(self) -> bool:
        """True for a two-motor (coaxial) recording."""
        return "esc_lower_us" in self.columns or "duty_lower" in self.columns


def read_bench_file(path: str | Path, columns: ColumnMap | None = None, *,
                    require: tuple[str, ...] = _REQUIRED, min_columns: int = 2) -> BenchTable:
    """Read a bench recording into a `BenchTable`.

    Parameters
    ----------
    path : str or Path
        A Tyto/RCbenchmark/Flight Stand CSV export, or any table when `columns` is given.
    columns : ColumnMap, optional
        Where each quantity is and its unit, for files that are not Tyto exports.
    require : tuple of str
        Quantities the file must have: ``esc`` and ``thrust`` for fitting; a vibration log
        for noise estimation needs none.
    min_columns : int
        1 for one-column recordings (a load cell read at a fixed rate, `rotortune.bench.lag`).

    Lines before the table (a ``Time: <date>`` line, a title) are skipped with a note;
    a file that is not UTF-8 is read as Windows-1252 (``‰``, ``°``, ``µ``), with a note.

    Raises
    ------
    InputError
        Empty file, not a table, missing column, non-numeric or NaN cell; the message names
        the file, the line and the column.
    """
    path = Path(path)
    notes: list[str] = []
    text = decode_table(path, notes, "a bench table")
    delimiter = columns.delimiter if columns and columns.delimiter else None
    header_line, header, rows, _ = split_table(path, text, delimiter, notes,
                                               min_columns=min_columns)
    if columns is None:
        located = _locate_tyto(path, header, header_line, notes, require)
        decimal = "."
        unit_line = {q: header_line for q in located}
    else:
        located = _locate_mapped(path, header, header_line, columns)
        decimal = columns.decimal
        # a unit written in the mapping has no line in the file; one read from the header has
        unit_line = {q: header_line for q, s in columns.columns.items()
                     if s.unit is None and header is not None}
        for qty in require:
            alt = {"esc": "duty"}.get(qty)
            if qty not in located and alt not in located:
                raise InputError(f"the column mapping has no '{qty}'", parameter="columns")
    decimal = _detect_decimal(rows, located, decimal, notes)
    data, lines, headers = _parse_cells(path, header, rows, located, decimal, notes, require,
                                        unit_line)
    table = BenchTable(str(path), data, lines, notes, headers,
                       header_line if header is not None else 1)
    _normalise_signs(table)
    return table


def _locate_tyto(path: Path, header, header_line: int, notes: list[str],
                 require) -> dict[str, tuple[int, str, str]]:
    """quantity -> (0-based column, header text, unit) from a Tyto-style header."""
    if header is None:
        raise InputError("no header row: give a column mapping (--columns) with column "
                         "indices and units", file=path, line=header_line)
    located: dict[str, tuple[int, str, str]] = {}
    ignored = []
    for i, h in enumerate(header):
        m = _HEADER_RE.match(h)
        name, unit = (m["name"], m["unit"]) if m else (h, "")
        key = re.sub(r"\s+", " ", name.strip().lower())
        qty = next((q for pattern, q in _TYTO_NAMES if re.fullmatch(pattern, key)), None)
        if qty is None:
            if h:
                ignored.append(h)
            continue
        if qty in located:
            raise InputError(f"duplicated columns: '{located[qty][1]}' (column "
                             f"{located[qty][0] + 1}) and '{h}' (column {i + 1}) are both "
                             f"{qty}; keep one (or pick one with --columns)", file=path,
                             line=header_line, column=h)
        located[qty] = (i, h, unit)
    if not located:
        raise InputError("not a bench table: no column of the first row is a known bench "
                         "quantity (expected a Tyto/RCbenchmark header such as 'ESC signal "
                         "(µs)', 'Thrust (N)'; for other tables give --columns)", file=path,
                         line=header_line)
    for qty in require:
        if qty not in located:
            want = {"esc": "an 'ESC signal (µs)'", "thrust": "a 'Thrust (N|kgf|gf)'",
                    "time": "a 'Time (s)'"}.get(qty, f"a '{qty}'")
            raise InputError(f"missing column: expected {want} column in the header "
                             "(or give a column mapping with --columns)", file=path,
                             line=header_line)
    notes.append("format: Tyto/RCbenchmark CSV")
    if ignored:
        notes.append("ignored columns: " + ", ".join(ignored))
    return located


def _locate_mapped(path: Path, header, header_line: int, columns: ColumnMap):
    located: dict[str, tuple[int, str, str]] = {}
    for qty, spec in columns.columns.items():
        if isinstance(spec.column, int):
            idx = spec.column - 1
            if header is not None and idx >= len(header):
                raise InputError(f"column {spec.column} does not exist: the header has "
                                 f"{len(header)} columns", file=path, line=header_line,
                                 column=qty)
            text = header[idx] if header is not None else f"column {spec.column}"
        else:
            if header is None:
                raise InputError("the table has no header row: map columns by 1-based index",
                                 file=path, line=header_line, column=spec.column)
            if spec.column not in header:
                raise InputError(f"missing column: expected a column named '{spec.column}' "
                                 f"for {qty}; the header has: {', '.join(header)}",
                                 file=path, line=header_line, column=spec.column)
            idx, text = header.index(spec.column), spec.column
        unit = spec.unit
        if unit is None:
            m = _HEADER_RE.match(text)
            unit = m["unit"] if m else ("" if QUANTITIES[qty][0] == "duty" else None)
        if unit is None:
            raise InputError(f"no unit for {qty}: write it in the mapping as "
                             f"{qty}=COLUMN:UNIT", file=path, column=text)
        located[qty] = (idx, text, unit)
    return located


def _detect_decimal(rows, located, decimal: str, notes: list[str]) -> str:
    if decimal == ",":
        notes.append("decimal comma")
        return ","
    sample = [r[1][i] for r in rows[:20] for i, _, _ in located.values() if i < len(r[1])]
    if sample and any("," in c and "." not in c for c in sample) and all(
            is_number(c) or not c.strip() for c in sample):
        notes.append("decimal comma")
        return ","
    return "."


def _parse_cells(path: Path, header, rows, located, decimal: str, notes: list[str], require,
                 unit_line: dict[str, int]):
    """Parse the located columns of every row into SI float arrays.

    Returns the SI columns, the line of every row and SI name -> column text.
    """
    n_cols = len(header) if header is not None else None
    values: dict[str, list[float]] = {q: [] for q in located}
    lines = []
    skipped = 0
    for line_no, fields in rows:
        cells = {}
        for qty, (idx, _text, _) in located.items():
            cells[qty] = fields[idx].strip() if idx < len(fields) else None
        if all(c in (None, "") for c in cells.values()):
            skipped += 1  # e.g. a row that only carries an "App message"
            continue
        if n_cols is not None and len(fields) < n_cols and any(c is None for c in cells.values()):
            raise InputError(f"row has {len(fields)} fields, the header has {n_cols}",
                             file=path, line=line_no)
        for qty, cell in cells.items():
            text = located[qty][1]
            if cell is None:
                raise InputError(f"row has {len(fields)} fields, expected a value in column "
                                 f"{located[qty][0] + 1}", file=path, line=line_no, column=text)
            if cell == "":
                values[qty].append(math.nan)
                continue
            try:
                v = float(cell.replace(",", ".") if decimal == "," else cell)
            except ValueError:
                raise InputError(f"'{cell}' is not a number", file=path, line=line_no,
                                 column=text) from None
            if not math.isfinite(v):
                raise InputError(f"'{cell}' is not a finite number (NaN/inf)", file=path,
                                 line=line_no, column=text)
            values[qty].append(v)
        lines.append(line_no)
    if not lines:
        raise InputError("header but no data rows", file=path)
    if skipped:
        notes.append(f"{skipped} rows without measurements skipped")
    data: dict[str, np.ndarray] = {}
    headers: dict[str, str] = {}
    units_found = []
    for qty, vals in values.items():
        idx, text, unit = located[qty]
        arr = np.asarray(vals, dtype=float)
        empty = np.isnan(arr)
        if empty.all():
            if qty in require:
                raise InputError("column is empty", file=path, column=text)
            notes.append(f"column '{text}' is empty: ignored")
            continue
        if empty.any():
            first = int(np.argmax(empty))
            raise InputError("empty cell, expected a number", file=path, line=lines[first],
                             column=text)
        dim, name = QUANTITIES[qty]
        try:
            factor = factor_to_si(dim, unit)
        except KeyError:
            raise InputError(f"unit '{unit}' is not a known {dim} unit (expected one of: "
                             f"{', '.join(known_units(dim))})", file=path,
                             line=unit_line.get(qty), column=text) from None
        if qty in ("rpm", "rpm_optical") and not np.any(arr):
            notes.append(f"column '{text}' is all zero (no sensor): ignored")
            continue
        with np.errstate(over="ignore"):  # overflow: refused just below
            si = arr * factor
        _check_range(path, name, text, si, arr, lines, SI_UNIT[dim])
        data[name] = si
        headers[name] = text
        units_found.append(f"{qty} [{unit or '1'}]" if factor == 1.0
                           else f"{qty} [{unit}] x{factor:.6g} -> {SI_UNIT[dim]}")
    notes.append("units: " + ", ".join(units_found))
    return data, np.asarray(lines, dtype=int), headers


# SI column -> (lowest, highest) value a bench can record; beyond is a corrupt cell or a
# wrong unit, never a measurement (the largest stands measure ~5 kN, ~500 N·m, ~1 kV). The
# sign of the supply voltage is checked where it is fitted against (`bench.data`).
_LIMITS: dict[str, tuple[float, float]] = {
    "thrust_n": (-1e5, 1e5), "torque_nm": (-1e4, 1e4), "voltage_v": (-1e4, 1e4),
    "current_a": (-1e4, 1e4), "voltage_lower_v": (-1e4, 1e4),
    "current_lower_a": (-1e4, 1e4), "rpm": (-1e6, 1e6), "rpm_optical": (-1e6, 1e6),
    "esc_us": (0.0, 1e5), "esc_lower_us": (0.0, 1e5), "time_s": (-1e9, 1e9),
    "acc_x_m_s2": (-1e5, 1e5), "acc_y_m_s2": (-1e5, 1e5), "acc_z_m_s2": (-1e5, 1e5),
    "vibration_m_s2": (-1e5, 1e5), "gyro_x_rad_s": (-1e4, 1e4), "gyro_y_rad_s": (-1e4, 1e4),
    "gyro_z_rad_s": (-1e4, 1e4),
}
def _check_range(path: Path, name: str, text: str, si: np.ndarray, raw: np.ndarray,
                 lines: list[int], unit: str) -> None:
    """Refuse a non-finite (overflowed) or physically absurd value; name its first line."""
    lo, hi = _LIMITS.get(name, (-math.inf, math.inf))
    bad = ~np.isfinite(si) | (si < lo) | (si > hi)
    if not bad.any():
        return
    i = int(np.argmax(bad))
    if not math.isfinite(si[i]):
        msg = f"{raw[i]:g} is not finite after conversion to {unit} (overflow)"
    else:
        msg = (f"{si[i]:g} {unit} is outside what a bench can record ({lo:g} to {hi:g} "
               f"{unit}): a corrupt cell or a wrong unit")
    raise InputError(msg, file=path, line=int(lines[i]), column=text)


def _normalise_signs(table: BenchTable) -> None:
    """Thrust positive; single-unit torque positive (it opposes the propeller either way)."""
    c = table.columns
    drive = c.get("esc_us", c.get("duty"))
    if drive is None or "thrust_n" not in c:
        return
    if table.coaxial:
        lower = c.get("esc_lower_us", c.get("duty_lower"))
        if lower is None:  # `coaxial` means one of the two is present
            raise AssertionError("coaxial table without a lower-motor signal")
        drive = np.maximum(drive, lower)
    high = drive >= np.quantile(drive, 0.7)
    if np.median(c["thrust_n"][high]) < 0:
        c["thrust_n"] = -c["thrust_n"]
        table.notes.append("thrust negative at high signal (pusher or reversed load cell): "
                           "sign flipped")
    if "torque_nm" in c and not table.coaxial and np.median(c["torque_nm"][high]) < 0:
        c["torque_nm"] = -c["torque_nm"]
        table.notes.append("torque negative at high signal (mounting): sign flipped so "
                           "reaction torque is positive")
