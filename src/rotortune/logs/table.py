"""CSV/text stand and flight logs read through a column mapping (`LogColumns`) as a `Log`.

Handles ``,``/``;``/tab separators, decimal commas, UTF-8 (with or without BOM) and Latin-1
headers (the EFREI stand writes ``°`` as byte 0xB0).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.core.text_table import decode_table, split_table
from rotortune.core.units import factor_to_si, known_units
from rotortune.logs.log import Log, Stream

#: mapping quantity -> (canonical field, unit quantity of rotortune.units, default unit)
QUANTITIES: dict[str, tuple[str, str, str]] = {
    "time": ("time_s", "time", "s"),
    **{a: (f"{a}_rad", "angle", "rad") for a in ("roll", "pitch", "yaw")},
    **{f"{a}_sp": (f"{a}_sp_rad", "angle", "rad") for a in ("roll", "pitch", "yaw")},
    **{f"{a}_rate": (f"{a}_rate_rad_s", "rate", "rad/s") for a in ("roll", "pitch", "yaw")},
    **{f"{a}_rate_sp": (f"{a}_rate_sp_rad_s", "rate", "rad/s") for a in ("roll", "pitch", "yaw")},
    "altitude": ("altitude_m", "length", "m"),
    "altitude_sp": ("altitude_sp_m", "length", "m"),
    "vertical_speed": ("vertical_speed_m_s", "velocity", "m/s"),
    "vertical_speed_sp": ("vertical_speed_sp_m_s", "velocity", "m/s"),
    "voltage": ("voltage_v", "voltage", "V"),
    # a rig controller's logged terms: the error, its running sum, its change per sample
    **{f"pid_{t}": (f"pid_{t}_rad", "angle", "rad") for t in ("error", "integral", "derivative")},
}
_LENGTH = {"m": 1.0, "cm": 0.01, "mm": 1e-3}
_VELOCITY = {"m/s": 1.0, "cm/s": 0.01}
_MOTOR = re.compile(r"motor_(\d+)$")


@dataclass(frozen=True)
class LogColumns:
    """Which table column holds which log quantity, and in which unit.

    `mapping` is quantity -> (column header, unit). Quantities: ``time`` (s, ms, us; required),
    ``roll``/``pitch``/``yaw`` and ``*_sp`` (deg, rad), ``*_rate`` and ``*_rate_sp`` (deg/s,
    rad/s), ``altitude[_sp]`` (m, cm, mm; up), ``vertical_speed[_sp]`` (m/s, cm/s; NED down),
    ``voltage`` (V, mV), ``motor_N`` (``us`` for PWM, empty or ``1`` for 0..1, ``%``),
    ``pid_error``/``pid_integral``/``pid_derivative`` (a rig controller's logged terms: the
    error, its running sum over the samples, its change per sample; deg or rad).

    Examples
    --------
    The EFREI 1-DOF stand (arm angle controlled as pitch):

    >>> cols = LogColumns.parse(
    ...     "time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,pitch=Position Angulaire X (°):deg")
    >>> cols.mapping["time"]
    ('Time (ms)', 'ms')
    """

    mapping: dict[str, tuple[str, str]]

    @classmethod
    def parse(cls, spec: str) -> LogColumns:
        """``quantity=column:unit,...`` (the unit after the last ``:``; may be omitted)."""
        mapping: dict[str, tuple[str, str]] = {}
        for item in (p.strip() for p in spec.split(",")):
            if not item:
                continue
            qty, eq, rest = item.partition("=")
            if not eq or not rest.strip():
                raise InputError(f"column mapping item '{item}' is not quantity=column:unit",
                                 field="columns")
            column, colon, unit = rest.rpartition(":")
            if not colon:
                column, unit = rest, ""
            mapping[qty.strip()] = (column.strip(), unit.strip())
        return cls.from_mapping(mapping)

    @classmethod
    def from_mapping(cls, mapping: dict[str, tuple[str, str]]) -> LogColumns:
        """Validated `LogColumns` from a dict quantity -> (column, unit)."""
        cols = cls(mapping=dict(mapping))
        if "time" not in cols.mapping:
            raise InputError("column mapping needs a 'time' column", field="columns.time")
        for qty, (_, unit) in cols.mapping.items():
            cols.factor(qty, unit)  # raise early on unknown quantities/units
        return cols

    @staticmethod
    def factor(qty: str, unit: str) -> tuple[str, float]:
        """Canonical field name and factor to SI for `qty` given in `unit`."""
        where = f"columns.{qty}"
        if (m := _MOTOR.match(qty)) is not None:
            u = unit.strip().lower().replace("\u00b5", "u")
            table = {"us": 1.0, "": 1.0, "1": 1.0, "%": 0.01}
            if u not in table:
                raise InputError(f"unit '{unit}' for {qty}: use us, 1 or %", field=where)
            return f"motor_{m.group(1)}", table[u]
        if qty not in QUANTITIES:
            raise InputError(
                f"unknown log quantity '{qty}' (known: {', '.join(QUANTITIES)}, motor_N)",
                field=where)
        name, kind, default = QUANTITIES[qty]
        unit = unit or default
        if kind == "length" or kind == "velocity":
            table = _LENGTH if kind == "length" else _VELOCITY
            if unit.lower() not in table:
                raise InputError(f"unit '{unit}' for {qty}: use {', '.join(table)}", field=where)
            return name, table[unit.lower()]
        try:
            return name, factor_to_si(kind, unit)
        except KeyError:
            raise InputError(f"unit '{unit}' for {qty}: use {', '.join(known_units(kind))}",
                             field=where) from None


#: The EFREI 1-DOF stand (shared/data/stand/efrei-1dof): arm angle as pitch, 50 Hz.
EFREI_1DOF = LogColumns.parse(
    "time=Time (ms):ms,pitch_sp=Consigne Angle (°):deg,pitch=Position Angulaire X (°):deg,"
    "pid_error=Erreur P (°):deg,pid_integral=Erreur I (°):deg,pid_derivative=Erreur D (°):deg")


def _key(header: str) -> str:
    return " ".join(header.replace("\ufeff", "").split()).casefold()


def read_table_log(path: str | Path, columns: LogColumns | str) -> Log:
    """Read a text table log through `columns` (a `LogColumns` or its ``parse`` string).

    One stream ``table``; time is made relative to the first row.
    """
    path = Path(path)
    if isinstance(columns, str):
        columns = LogColumns.parse(columns)
    read_notes: list[str] = []
    text = decode_table(path, read_notes, "a log table")
    header_line, header, rows, sep = split_table(path, text, None, read_notes)
    if header is None:
        raise InputError("the table has no header row: a log table is mapped by column names",
                         file=path, line=header_line)
    decimal_comma = sep != ","
    index = {_key(h): j for j, h in enumerate(header)}

    picks = []
    for qty, (col, unit) in columns.mapping.items():
        j = index.get(_key(col))
        if j is None:
            raise InputError(
                f"no column '{col}' for {qty} (columns: {', '.join(h.strip() for h in header)})",
                file=path, line=header_line, column=col)
        name, factor = LogColumns.factor(qty, unit)
        picks.append((name, j, factor, col))

    values: list[list[float]] = [[] for _ in picks]
    lines = []
    for line, row in rows:
        lines.append(line)
        for v, (_name, j, factor, col) in zip(values, picks):
            cell = row[j].strip() if j < len(row) else ""
            if decimal_comma:
                cell = cell.replace(",", ".")
            try:
                x = float(cell) if cell else math.nan
            except ValueError:
                raise InputError(f"'{row[j].strip()}' is not a number", file=path, line=line,
                                 column=col) from None
            v.append(x * factor)
    data = {name: np.asarray(v, dtype=float) for v, (name, *_rest) in zip(values, picks)}
    t = data.pop("time_s")
    if t.size == 0:
        raise InputError("table has a header but no rows", file=path)
    if not np.all(np.isfinite(t)):
        bad = int(np.nonzero(~np.isfinite(t))[0][0])
        raise InputError("empty time cell", file=path, column=columns.mapping["time"][0],
                         line=lines[bad])
    if np.any(np.diff(t) < 0):
        bad = int(np.nonzero(np.diff(t) < 0)[0][0]) + 1
        raise InputError("time goes backwards", file=path, column=columns.mapping["time"][0],
                         line=lines[bad])
    notes = read_notes + ["column mapping: " + ", ".join(
        f"{q}={c}:{u}" for q, (c, u) in columns.mapping.items())]
    if t[0] != 0:
        notes.append(f"time made relative to the first row ({t[0]:g} s)")
    if any(n.startswith("motor_") for n in data):
        notes.append("motor_i as given by the mapping: PWM us, or 0..1")
    stream = Stream.from_arrays(t - t[0], data)
    return Log(source=path, format="csv", streams={"table": stream}, notes=notes)
