"""Flight and stand logs (PX4 ULog, ArduPilot DataFlash, CSV tables) as one `Log` object.

`read_log(path, columns=None)`  -- detect the format and read it
`Log`, `Stream`                 -- named SI streams, parameters, notes; `axes`, `resample`
`LogColumns`, `EFREI_1DOF`      -- column mapping for text tables
`read_ulog`, `read_dataflash`, `read_table_log` -- the readers, one per format
"""
from __future__ import annotations

from pathlib import Path

from rotortune.core.errors import InputError
from rotortune.logs.dataflash import read_dataflash
from rotortune.logs.log import AXIS_PAIRS, Log, Stream
from rotortune.logs.table import EFREI_1DOF, LogColumns, read_table_log
from rotortune.logs.ulog import read_ulog

__all__ = [
    "AXIS_PAIRS", "EFREI_1DOF", "Log", "LogColumns", "Stream", "detect_format", "read_dataflash",
    "read_log", "read_table_log", "read_ulog",
]

ULOG_MAGIC = b"ULog"
DATAFLASH_MAGIC = b"\xa3\x95"
BLACKBOX_MAGIC = b"H Product:Blackbox flight data recorder"


def detect_format(path: str | Path) -> str:
    """``"ulog"``, ``"dataflash"`` or ``"csv"`` from the first bytes of `path`.

    Raises
    ------
    InputError
        For a missing or empty file, a Betaflight blackbox log (named as such), or content
        that is none of these.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such log file", file=path)
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if not head:
        raise InputError("empty log file", file=path)
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_MAGIC):
        return "dataflash"
    if head.startswith(BLACKBOX_MAGIC):
        raise InputError(
            "a Betaflight/Cleanflight/INAV blackbox log (.bbl/.bfl, 'H Product:Blackbox' "
            "header): rotortune does not read this format; decode it to CSV with "
            "blackbox_decode and give the CSV with --columns", file=path)
    if _looks_like_text(head):
        return "csv"
    raise InputError(
        "unknown log format: not a PX4 ULog ('ULog' header), an ArduPilot DataFlash log "
        "(0xA3 0x95) or a text table", file=path)


def _looks_like_text(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    control = sum(1 for b in head if b < 32 and b not in (9, 10, 13))
    if control:
        return False
    first = head.replace(b"\r", b"\n").split(b"\n", 1)[0]
    return any(sep in first for sep in (b",", b";", b"\t"))


def read_log(path: str | Path, columns: LogColumns | str | None = None) -> Log:
    """Read a flight or stand log, whatever its format.

    Parameters
    ----------
    path : str or Path
        A PX4 ``.ulg``, an ArduPilot DataFlash ``.bin`` or a text table.
    columns : LogColumns or str, optional
        Column mapping, required for text tables (see `LogColumns.parse`).

    Examples
    --------
    >>> log = read_log("trip.csv", columns=EFREI_1DOF)  # doctest: +SKIP
    >>> from rotortune.pipeline.reference import stand_log_path
    >>> path, columns = stand_log_path("kruk")  # the bundled (synthetic) stand log
    >>> log = read_log(path, columns)
    >>> log.format, round(log.duration_s, 2), sorted(log.axes())
    ('csv', 8.0, ['pitch'])
    >>> log.axes()
    {'pitch': ('pitch_sp_rad', 'pitch_rad')}
    """
    path = Path(path)
    fmt = detect_format(path)
    if fmt == "ulog":
        log = read_ulog(path)
    elif fmt == "dataflash":
        log = read_dataflash(path)
    else:
        if columns is None:
            raise InputError(
                "a text table log needs a column mapping, e.g. columns=\"time=Time (ms):ms,"
                "pitch_sp=Setpoint (deg):deg,pitch=Angle (deg):deg\"", file=path)
        log = read_table_log(path, columns)
    if not log.streams:
        raise InputError("the log has none of the streams rotortune reads "
                         "(attitude, rates, setpoints, outputs)", file=path)
    return log
