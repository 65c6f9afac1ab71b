"""ArduPilot DataFlash (.bin) logs (pymavlink DFReader) as a `Log`.

Reads ATT, RATE, PIDR/PIDP/PIDY, RCOU, BAT, CTUN, ARM and MODE (``armed``,
``flight_mode``, ``altitude_hold`` by ArduCopter's mode numbers) and PARM; a log cut inside
a record (a crash, a copy stopped early) is read up to its last whole record, with a note.
TimeUS is validated (`clean_streams`): records out of order or far beyond the rest of the log
are dropped with a note.
"""
from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.logs.log import Log, clean_streams

DEG = math.pi / 180.0

#: message -> [(log column, canonical field, factor to SI)]; factor None: from the log's FMTU
_MAP: dict[str, list[tuple[str, str, float | None]]] = {
    "ATT": [("Roll", "roll_rad", DEG), ("DesRoll", "roll_sp_rad", DEG),
            ("Pitch", "pitch_rad", DEG), ("DesPitch", "pitch_sp_rad", DEG),
            ("Yaw", "yaw_rad", DEG), ("DesYaw", "yaw_sp_rad", DEG)],
    "RATE": [("R", "roll_rate_rad_s", DEG), ("RDes", "roll_rate_sp_rad_s", DEG),
             ("P", "pitch_rate_rad_s", DEG), ("PDes", "pitch_rate_sp_rad_s", DEG),
             ("Y", "yaw_rate_rad_s", DEG), ("YDes", "yaw_rate_sp_rad_s", DEG),
             ("ROut", "roll_out", 1.0), ("POut", "pitch_out", 1.0), ("YOut", "yaw_out", 1.0)],
    "BAT": [("Volt", "voltage_v", 1.0)],
    "CTUN": [("Alt", "altitude_m", 1.0), ("DAlt", "altitude_sp_m", 1.0),
             ("CRt", "vertical_speed_m_s", None), ("DCRt", "vertical_speed_sp_m_s", None),
             ("ThO", "thrust_out", 1.0)],
    "RCOU": [(f"C{i + 1}", f"motor_{i}", 1.0) for i in range(8)],
    # events, held until the next: arming (1 armed, 0 disarmed) and the flight mode
    "ARM": [("ArmState", "armed", 1.0)],
    "MODE": [("Mode", "flight_mode", 1.0)],
}
_EVENTS = ("ARM", "MODE")
#: ArduCopter modes whose vertical axis is the pilot's throttle, not a held altitude:
#: STABILIZE 0, ACRO 1, DRIFT 11, FLIP 14
_COPTER_NO_ALTITUDE_HOLD = (0, 1, 11, 14)
for _msg, _axis in (("PIDR", "roll"), ("PIDP", "pitch"), ("PIDY", "yaw")):
    # PID_TUNING target/actual are rad/s in Copter 4.x; P/I/D/FF are the terms' outputs
    _MAP[_msg] = [("Tar", f"{_axis}_pid_target_rad_s", 1.0),
                  ("Act", f"{_axis}_pid_actual_rad_s", 1.0),
                  ("P", f"{_axis}_pid_p", 1.0), ("I", f"{_axis}_pid_i", 1.0),
                  ("D", f"{_axis}_pid_d", 1.0), ("FF", f"{_axis}_pid_ff", 1.0)]

_CLIMB_UNITS = {"cm/s": 0.01, "m/s": 1.0, "": 0.01}  # CRt/DCRt are climb rates (up)


def read_dataflash(path: str | Path) -> Log:
    """Read an ArduPilot DataFlash binary log.

    Angles deg -> rad, rates deg/s -> rad/s, ``RCOU`` channels as ``motor_0..7`` in PWM us,
    ``CTUN`` climb rates (up, cm/s) -> ``vertical_speed[_sp]_m_s`` (NED, down, m/s). Only
    instance 0 of ``BAT``. Times are in s from the first record read. Records whose TimeUS is
    out of order, or far before or beyond the rest of the log, are dropped with a note;
    `InputError` when no usable record remains.

    Examples
    --------
    A log of one ``PARM`` and five ``ATT`` records at 400 Hz, written record by record (each
    one ``0xA3 0x95``, its message id, its packed fields; ``FMT`` records define them):

    >>> import struct, tempfile
    >>> def record(msg_id, fmt, *values):
    ...     return bytes.fromhex("a395") + bytes([msg_id]) + struct.pack("<" + fmt, *values)
    >>> def fmt_record(msg_id, name, fmt, columns):
    ...     length = 3 + struct.calcsize("<" + fmt.replace("N", "16s"))
    ...     return record(128, "BB4s16s64s", msg_id, length, name, fmt.encode(), columns)
    >>> data = (fmt_record(64, b"PARM", "QNf", b"TimeUS,Name,Value")
    ...         + fmt_record(65, b"ATT", "Qff", b"TimeUS,Roll,DesRoll")
    ...         + record(64, "Q16sf", 0, b"ATC_RAT_RLL_P", 0.135)
    ...         + b"".join(record(65, "Qff", 1_000_000 + 2500 * k, 0.1 * k, 1.0)
    ...                    for k in range(5)))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = Path(tmp) / "00000001.BIN"
    ...     _ = path.write_bytes(data)
    ...     log = read_dataflash(path)
    >>> log.format, list(log.streams), round(log.streams["ATT"].rate_hz, 3)
    ('dataflash', ['ATT'], 400.0)
    >>> log.axes()["roll"], round(log.parameters["ATC_RAT_RLL_P"], 3)
    (('roll_sp_rad', 'roll_rad'), 0.135)
    >>> log.streams["ATT"].fields["roll_rad"].round(5)  # 0.1 deg steps, in rad
    array([0.     , 0.00175, 0.00349, 0.00524, 0.00698])
    """
    from pymavlink import DFReader

    path = Path(path)
    chatter = io.StringIO()  # pymavlink prints what it skips; it becomes notes instead
    with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
        try:
            reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
        except Exception as exc:  # noqa: BLE001 -- pymavlink raises anything on bad files
            raise InputError(f"not a readable DataFlash log ({exc})", file=path) from None
        log = _read(reader, path)
    said = [ln.strip() for ln in chatter.getvalue().splitlines() if ln.strip()]
    if said:
        log.notes.extend(f"pymavlink: {ln}" for ln in said[:5])
        if len(said) > 5:
            log.notes.append(f"pymavlink: ... {len(said) - 5} more messages")
    return log


def _read(reader, path: Path) -> Log:

    rows: dict[str, list[list[float]]] = {m: [] for m in _MAP}
    times: dict[str, list[float]] = {m: [] for m in _MAP}
    params: dict[str, float] = {}
    first_us: float | None = None
    last_offset = -1
    reader_note: str | None
    while True:
        try:
            msg = reader.recv_msg()
        except Exception as exc:  # noqa: BLE001 -- a damaged record: keep what came before it
            reader_note = f"stopped reading at byte {reader.offset}: {exc}"
            break
        else:
            reader_note = None
        if msg is None or reader.offset <= last_offset:  # end, or no progress: never loop forever
            break
        last_offset = reader.offset
        mtype = msg.get_type()
        t_us = getattr(msg, "TimeUS", None)
        if t_us is not None and first_us is None:
            first_us = float(t_us)
        if mtype == "PARM":
            params[str(msg.Name)] = float(msg.Value)
        elif mtype in _MAP and t_us is not None:
            if mtype == "BAT" and getattr(msg, "Inst", 0) != 0:
                continue
            rows[mtype].append([float(getattr(msg, col, math.nan)) for col, _, _ in _MAP[mtype]])
            times[mtype].append(float(t_us))

    notes: list[str] = []
    left = int(reader.data_len - reader.offset)
    if reader_note:
        notes.append(f"damaged log: {reader_note}")
    elif left > 0:
        notes.append(f"truncated log: the last {left} bytes are an incomplete record, "
                     f"read up to byte {reader.offset} of {reader.data_len}")

    raw: dict[str, tuple[np.ndarray, dict]] = {}
    for mtype, spec in _MAP.items():
        if not rows[mtype]:
            if mtype not in _EVENTS:
                notes.append(f"message {mtype} not in the log")
            continue
        a = np.asarray(rows[mtype], dtype=float)
        fields = {}
        for j, (col, name, factor) in enumerate(spec):
            if factor is None:  # climb rate: unit from the log's own FMTU, sign up -> down
                unit = _unit(reader, mtype, col)
                factor = -_CLIMB_UNITS.get(unit, 0.01)
            fields[name] = a[:, j] * factor
        if mtype == "ARM":
            fields["armed"] = (fields["armed"] > 0).astype(float)
        if mtype == "MODE":
            fields["altitude_hold"] = (~np.isin(fields["flight_mode"],
                                                _COPTER_NO_ALTITUDE_HOLD)).astype(float)
        raw[mtype] = (np.asarray(times[mtype], dtype=float), fields)
    try:
        streams = clean_streams(raw, first_us, notes, what="TimeUS values", scale=1e-6)
    except InputError as exc:
        raise InputError(exc.message, file=path) from None
    if raw and not streams:
        why = "; ".join(n for n in notes if "not in the log" not in n)
        raise InputError(f"DataFlash log has no record with a plausible TimeUS in "
                         f"{', '.join(raw)} ({why})", file=path)
    if "RCOU" in streams:
        notes.append("RCOU: motor_i as PWM us")
    if "ATT" in streams:
        notes.append("ATT: yaw_rad/yaw_sp_rad are headings in [0, 2 pi)")
    if not streams and not params:
        raise InputError("DataFlash log has no ATT, RATE, RCOU, BAT, CTUN or PARM records",
                         file=path)
    return Log(source=path, format="dataflash", streams=streams, parameters=params, notes=notes)


def _unit(reader, mtype: str, col: str) -> str:
    try:
        fmt = reader.formats[reader.name_to_id[mtype]]
        return str(fmt.get_unit(col)).replace("\u00b5", "u")
    except Exception:  # noqa: BLE001 -- no FMTU for it: default unit
        return ""
