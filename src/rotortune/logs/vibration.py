"""High-rate gyro recordings of a spool-up or tethered hover as gyro blocks and motor throttle.

A vibration spectrum needs the gyro at its own rate, unlike `rotortune.logs.Log`'s streams:
this module reads the rates as contiguous blocks of evenly spaced samples (a new block at
every gap), with the throttle the motors ran at and the battery voltage, from

- PX4 ULog: ``sensor_gyro_fifo`` (the driver's FIFO, several samples a message: ``x[i] *
  scale`` rad/s, ``samples`` valid, ``dt`` us apart, ``timestamp_sample`` the last one), else
  ``sensor_gyro`` (x, y, z rad/s), else ``sensor_combined`` (``gyro_rad``: the IMU's averaged
  gyro at a few hundred Hz, said in a note); throttle from ``actuator_outputs`` (PWM us),
  ``actuator_motors`` (commands 0..1), ``vehicle_thrust_setpoint`` (-``xyz[2]``) or
  ``actuator_controls_0`` (``control[3]``); voltage from ``battery_status``;
- ArduPilot DataFlash: ``GYR`` (sensor-rate raw gyro, ``INS_RAW_LOG_OPT``), else the batch
  sampler's ``ISBH``/``ISBD`` (``INS_LOG_BAT_MASK``: batches of ``smp_cnt`` samples from
  ``SampleUS`` at ``smp_rate``, values ``x / mul`` rad/s, type 1 = gyro), else ``IMU``
  (``GyrX/Y/Z``); throttle from ``RCOU`` (PWM us), else ``CTUN.ThO``; voltage from ``BAT``;
- a text table through a `LogColumns` mapping: ``roll_rate``, ``pitch_rate``, ``yaw_rate``
  (the gyro's x, y, z), ``motor_N`` (PWM us, or 0..1 / %) and optionally ``voltage``.

Examples
--------
>>> t = np.array([0.0, 0.001, 0.002, 0.003, 0.010, 0.011, 0.012])
>>> blocks = blocks_from_samples(t, np.zeros((7, 3)), min_samples=2)
>>> [(round(b.t0_s, 3), b.n, round(b.rate_hz)) for b in blocks]
[(0.0, 4, 1000), (0.01, 3, 1000)]
"""
from __future__ import annotations

import contextlib
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError
from rotortune.logs import detect_format
from rotortune.logs.table import LogColumns, read_table_log

#: a sample interval beyond this many times the median (or under its reciprocal) ends a block
BLOCK_GAP = 1.5
#: blocks with fewer samples are not kept (too short for any spectrum)
MIN_BLOCK_SAMPLES = 64

#: the throttle kinds a log gives: per-motor PWM (us), per-motor duty (0..1), per-motor
#: normalised command (PX4 actuator_motors, 0..1 of the output range), collective thrust (0..1)
THROTTLE_KINDS = ("pwm_us", "duty", "command", "thrust")

PX4_GYRO = ("sensor_gyro_fifo", "sensor_gyro", "sensor_combined")
PX4_THROTTLE = ("actuator_outputs", "actuator_motors", "vehicle_thrust_setpoint",
                "actuator_controls_0")
ARDU_GYRO = ("GYR", "ISBH/ISBD", "IMU")
ARDU_THROTTLE = ("RCOU", "CTUN.ThO")


@dataclass(frozen=True)
class GyroBlock:
    """Contiguous gyro samples at one rate.

    Attributes
    ----------
    t0_s : float
        Time of the first sample, s from the start of the log.
    rate_hz : float
        Sample rate (the block's mean rate; samples are taken as evenly spaced).
    xyz_rad_s : ndarray, shape (n, 3)
        Angular rate about the sensor's x, y, z axes (body FRD where the board is), rad/s.
    """

    t0_s: float
    rate_hz: float
    xyz_rad_s: np.ndarray

    @property
    def n(self) -> int:
        return int(self.xyz_rad_s.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Sample times ``t0 + k / rate`` (never accumulated)."""
        return self.t0_s + np.arange(self.n) / self.rate_hz

    @property
    def duration_s(self) -> float:
        return self.n / self.rate_hz


@dataclass(frozen=True)
class Throttle:
    """What the motors were driven with, on its own time base.

    Attributes
    ----------
    time_s : ndarray, shape (m,)
    values : ndarray, shape (m, k)
        One column per motor output (``outputs``), or one column for a collective thrust.
    kind : str
        One of `THROTTLE_KINDS`.
    source : str
        The topic, message or columns it came from.
    outputs : tuple of int
        The motor output (0-based) of each column; empty for a collective thrust.
    """

    time_s: np.ndarray
    values: np.ndarray
    kind: str
    source: str
    outputs: tuple[int, ...] = ()


@dataclass(frozen=True)
class VibrationLog:
    """A high-rate gyro recording with the throttle and voltage it was made at.

    Attributes
    ----------
    source : Path
    format : str
        ``"ulog"``, ``"dataflash"`` or ``"csv"``.
    gyro_source : str
        The topic/message the gyro came from (``sensor_gyro_fifo``, ``ISBH/ISBD``, ...).
    blocks : tuple of GyroBlock
    throttle : Throttle
    voltage : (ndarray, ndarray) or None
        ``(time_s, volts)`` of the battery, where the log has it.
    parameters : dict of str -> float
        Firmware parameters the log carries.
    notes : list of str
    """

    source: Path
    format: str
    gyro_source: str
    blocks: tuple[GyroBlock, ...]
    throttle: Throttle
    voltage: tuple[np.ndarray, np.ndarray] | None = None
    parameters: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def rate_hz(self) -> float:
        """The gyro's sample rate (the median of the blocks', weighted by samples)."""
        rates = np.repeat([b.rate_hz for b in self.blocks], [b.n for b in self.blocks])
        return float(np.median(rates))

    @property
    def samples(self) -> int:
        return sum(b.n for b in self.blocks)


def blocks_from_samples(time_s, xyz, min_samples: int = MIN_BLOCK_SAMPLES) -> list[GyroBlock]:
    """Split samples (times in s, sorted; ``(n, 3)`` rates) into `GyroBlock` s at every
    interval beyond `BLOCK_GAP` times the median interval (or below its reciprocal: a
    repeated or crowded timestamp); blocks under `min_samples` samples are dropped."""
    t = np.asarray(time_s, dtype=float)
    v = np.asarray(xyz, dtype=float)
    ok = np.isfinite(t) & np.all(np.isfinite(v), axis=1)
    t, v = t[ok], v[ok]
    if t.size < 2:
        return []
    dt = np.diff(t)
    positive = dt[dt > 0]
    if not positive.size:
        return []
    med = float(np.median(positive))
    cuts = np.nonzero((dt > BLOCK_GAP * med) | (dt < med / BLOCK_GAP))[0] + 1
    out = []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, t.size]):
        if b - a < max(min_samples, 2):
            continue
        span = float(t[b - 1] - t[a])
        out.append(GyroBlock(float(t[a]), (b - a - 1) / span, v[a:b].copy()))
    return out


def read_vibration_log(path: str | Path, columns: LogColumns | str | None = None
                       ) -> VibrationLog:
    """Read a spool-up or tethered-hover recording's gyro at its own rate, with the throttle.

    Parameters
    ----------
    path : str or Path
        A PX4 ``.ulg``, an ArduPilot DataFlash ``.bin`` or a text table.
    columns : LogColumns or str, optional
        A text table's mapping: ``time``, ``roll_rate``, ``pitch_rate``, ``yaw_rate`` and
        ``motor_N`` columns (``voltage`` optional).

    Raises
    ------
    InputError
        Naming the file and what was expected, when it has no gyro stream (or none long
        enough for a spectrum) or no throttle.
    """
    path = Path(path)
    fmt = detect_format(path)
    if fmt == "ulog":
        return _read_ulog(path)
    if fmt == "dataflash":
        return _read_dataflash(path)
    if columns is None:
        raise InputError("a text table needs a column mapping, e.g. columns=\"time=t:s,"
                         "roll_rate=gx:rad/s,pitch_rate=gy:rad/s,yaw_rate=gz:rad/s,"
                         "motor_0=m0:us,...\"", file=path)
    return _read_table(path, columns)


def _checked(path: Path, fmt: str, gyro: tuple[str, list[GyroBlock]] | None, expected_gyro,
             throttle: Throttle | None, expected_throttle, **rest) -> VibrationLog:
    if gyro is None:
        raise InputError(f"no gyro stream for a vibration spectrum: expected one of "
                         f"{', '.join(expected_gyro)}", file=path)
    name, blocks = gyro
    if not blocks:
        raise InputError(f"the gyro stream {name} has no run of {MIN_BLOCK_SAMPLES} or more "
                         f"evenly spaced samples: too short or too broken for a spectrum",
                         file=path)
    if throttle is None:
        raise InputError(f"no throttle to put the spectrum against: expected one of "
                         f"{', '.join(expected_throttle)}", file=path)
    return VibrationLog(path, fmt, name, tuple(blocks), throttle, **rest)


# ------------------------------------------------------------------------------- PX4 ULog
def _read_ulog(path: Path) -> VibrationLog:
    from pyulog import ULog

    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            ulog = ULog(str(path), [*PX4_GYRO, *PX4_THROTTLE, "battery_status"])
    except Exception as exc:  # noqa: BLE001 -- pyulog raises bare exceptions on corrupt files
        raise InputError(f"not a readable ULog file ({exc})", file=path) from None
    notes: list[str] = []
    origin = float(ulog.start_timestamp)
    topics: dict[str, list] = {}
    for d in ulog.data_list:
        if "timestamp" in d.data and len(d.data["timestamp"]):
            topics.setdefault(d.name, []).append(d)

    def pick(name: str):
        inst = topics.get(name)
        if not inst:
            return None
        best = max(inst, key=lambda d: len(d.data["timestamp"]))
        if len(inst) > 1:
            notes.append(f"{name}: instance {best.multi_id} read (of "
                         f"{', '.join(str(d.multi_id) for d in inst)}: the most samples)")
        return best.data

    gyro = None
    if (d := pick("sensor_gyro_fifo")) is not None:
        gyro = ("sensor_gyro_fifo", _fifo_blocks(d, origin))
    elif (d := pick("sensor_gyro")) is not None and all(k in d for k in "xyz"):
        t = d["timestamp_sample"] if "timestamp_sample" in d else d["timestamp"]
        xyz = np.column_stack([d["x"], d["y"], d["z"]])
        gyro = ("sensor_gyro", blocks_from_samples((np.asarray(t, float) - origin) * 1e-6, xyz))
    elif (d := pick("sensor_combined")) is not None and "gyro_rad[0]" in d:
        xyz = np.column_stack([d[f"gyro_rad[{i}]"] for i in range(3)])
        gyro = ("sensor_combined",
                blocks_from_samples((np.asarray(d["timestamp"], float) - origin) * 1e-6, xyz))
    if gyro is not None and gyro[0] != "sensor_gyro_fifo":
        rate = np.median([b.rate_hz for b in gyro[1]]) if gyro[1] else math.nan
        notes.append(f"gyro from {gyro[0]} at {rate:.0f} Hz (no sensor_gyro_fifo: log it with "
                     "SDLOG_PROFILE's high-rate/raw FIFO bit); what lies above "
                     f"{rate / 2:.0f} Hz is not seen" + (
                         ", and sensor_combined's gyro is averaged over the IMU's "
                         "integration interval" if gyro[0] == "sensor_combined" else ""))

    throttle = None
    if (d := pick("actuator_outputs")) is not None:
        n_out = int(np.max(d["noutputs"])) if "noutputs" in d else 16
        cols = [i for i in range(n_out) if f"output[{i}]" in d]
        if cols:
            throttle = Throttle(_ulog_time(d, origin),
                                np.column_stack([d[f"output[{i}]"] for i in cols]).astype(float),
                                "pwm_us", "actuator_outputs", tuple(cols))
    if throttle is None and (d := pick("actuator_motors")) is not None:
        cols = [i for i in range(12) if f"control[{i}]" in d
                and np.any(np.isfinite(d[f"control[{i}]"]))]
        if cols:
            throttle = Throttle(_ulog_time(d, origin),
                                np.column_stack([d[f"control[{i}]"] for i in cols]).astype(float),
                                "command", "actuator_motors", tuple(cols))
    if throttle is None and (d := pick("vehicle_thrust_setpoint")) is not None and "xyz[2]" in d:
        throttle = Throttle(_ulog_time(d, origin), -np.asarray(d["xyz[2]"], float)[:, None],
                            "thrust", "vehicle_thrust_setpoint")
    if throttle is None and (d := pick("actuator_controls_0")) is not None \
            and "control[3]" in d:
        throttle = Throttle(_ulog_time(d, origin), np.asarray(d["control[3]"], float)[:, None],
                            "thrust", "actuator_controls_0")
    voltage = None
    if (d := pick("battery_status")) is not None:
        key = next((k for k in ("voltage_v", "voltage_filtered_v") if k in d), None)
        if key is not None:
            v = np.asarray(d[key], float)
            ok = v > 0.5
            if ok.any():
                voltage = (_ulog_time(d, origin)[ok], v[ok])
    params = {k: float(v) for k, v in ulog.initial_parameters.items()}
    return _checked(path, "ulog", gyro, PX4_GYRO, throttle, PX4_THROTTLE, voltage=voltage,
                    parameters=params, notes=notes)


def _ulog_time(d: dict, origin: float) -> np.ndarray:
    return (np.asarray(d["timestamp"], float) - origin) * 1e-6


def _fifo_blocks(d: dict, origin: float) -> list[GyroBlock]:
    """``sensor_gyro_fifo`` messages unpacked: sample j of a message of ``samples`` n at
    ``timestamp_sample - (n - 1 - j) dt``, value ``x[j] * scale``."""
    n = np.asarray(d["samples"], dtype=int)
    width = max((j + 1 for j in range(32) if f"x[{j}]" in d), default=0)
    n = np.clip(n, 0, width)
    last = (np.asarray(d["timestamp_sample"], float) - origin) * 1e-6
    dt = np.asarray(d["dt"], float) * 1e-6
    scale = np.asarray(d["scale"], float)
    j = np.arange(width)
    valid = j[None, :] < n[:, None]
    t = last[:, None] - (n[:, None] - 1 - j[None, :]) * dt[:, None]
    axes = [np.column_stack([d[f"{a}[{k}]"] for k in range(width)]).astype(float)
            * scale[:, None] for a in "xyz"]
    xyz = np.column_stack([a[valid] for a in axes])
    return blocks_from_samples(t[valid], xyz)


# ----------------------------------------------------------------------- ArduPilot DataFlash
def _read_dataflash(path: Path) -> VibrationLog:
    from pymavlink import DFReader

    chatter = io.StringIO()
    with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
        try:
            reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
        except Exception as exc:  # noqa: BLE001 -- pymavlink raises anything on bad files
            raise InputError(f"not a readable DataFlash log ({exc})", file=path) from None
        rec = _records(reader)
    notes = list(rec.pop("notes"))
    stamps = [v[0][0] for k, v in rec.items() if k in ("GYR", "IMU", "RCOU", "CTUN", "BAT")
              and v] + [h[0] for h in rec["ISBH"]]
    origin = min(stamps) if stamps else 0.0

    def rows(name: str) -> np.ndarray:
        return np.asarray(rec[name], dtype=float)

    gyro = None
    params = rec["PARM"]
    if rec["GYR"]:
        a = _instance(rows("GYR"), notes, "GYR")
        gyro = ("GYR", blocks_from_samples((a[:, 2] - origin) * 1e-6, a[:, 3:6]))
        if int(params.get("INS_RAW_LOG_OPT", 0)) & 0b1100:
            notes.append("INS_RAW_LOG_OPT asks for post-filter samples: GYR may hold the gyro "
                         "after the notches and low-pass (the lowest instance is read)")
    elif rec["ISBH"]:
        gyro = ("ISBH/ISBD", _batch_blocks(rec["ISBH"], rec["ISBD"], origin, notes))
        opt = int(params.get("INS_LOG_BAT_OPT", 0))
        if opt & 2 and not opt & 5:  # post-filter only, not at sensor rate: no raw batches
            notes.append("INS_LOG_BAT_OPT logs post-filter batches: this spectrum is the gyro "
                         "after the notches and low-pass already set")
    elif rec["IMU"]:
        a = _instance(rows("IMU"), notes, "IMU")
        gyro = ("IMU", blocks_from_samples((a[:, 0] - origin) * 1e-6, a[:, 2:5]))
        rate = np.median([b.rate_hz for b in gyro[1]]) if gyro[1] else math.nan
        notes.append(f"gyro from IMU at {rate:.0f} Hz (no GYR or batch sampler: "
                     f"INS_RAW_LOG_OPT or INS_LOG_BAT_MASK log it faster); IMU holds the "
                     f"filtered gyro, and what lies above {rate / 2:.0f} Hz is not seen")
    throttle = None
    if rec["RCOU"]:
        a = rows("RCOU")
        live = [i for i in range(a.shape[1] - 1) if np.any(a[:, i + 1] > 0)]
        if live:
            throttle = Throttle((a[:, 0] - origin) * 1e-6, a[:, [i + 1 for i in live]],
                                "pwm_us", "RCOU", tuple(live))
    if throttle is None and rec["CTUN"]:
        a = rows("CTUN")
        throttle = Throttle((a[:, 0] - origin) * 1e-6, a[:, 1:2], "thrust", "CTUN.ThO")
    voltage = None
    if rec["BAT"]:
        a = rows("BAT")
        ok = a[:, 1] > 0.5
        if ok.any():
            voltage = ((a[ok, 0] - origin) * 1e-6, a[ok, 1])
    return _checked(path, "dataflash", gyro, ARDU_GYRO, throttle, ARDU_THROTTLE,
                    voltage=voltage, parameters=dict(params), notes=notes)


#: DataFlash format characters as numpy types (LogStructure.h), and those pymavlink scales
_DF_TYPES: dict[str, object] = {
    "b": "i1", "B": "u1", "M": "u1", "h": "<i2", "H": "<u2", "c": "<i2", "C": "<u2",
    "i": "<i4", "I": "<u4", "e": "<i4", "E": "<u4", "L": "<i4", "q": "<i8", "Q": "<u8",
    "f": "<f4", "d": "<f8", "n": "S4", "N": "S16", "Z": "S64", "a": ("<i2", (32,))}
_DF_SCALE = {"c": 0.01, "C": 0.01, "e": 0.01, "E": 0.01, "L": 1e-7}
#: message -> the columns read (a missing one reads as its default)
_DF_COLUMNS = {"GYR": (("TimeUS", None), ("I", 0.0), ("SampleUS", None), ("GyrX", None),
                       ("GyrY", None), ("GyrZ", None)),
               "IMU": (("TimeUS", None), ("I", 0.0), ("GyrX", None), ("GyrY", None),
                       ("GyrZ", None)),
               "RCOU": (("TimeUS", None), *((f"C{i + 1}", 0.0) for i in range(8))),
               "CTUN": (("TimeUS", None), ("ThO", math.nan)),
               "BAT": (("TimeUS", None), ("Volt", math.nan), ("Inst", 0.0))}


def _gather(reader, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """``(file offsets, structured records)`` of every `name` record, straight from the
    file's bytes through pymavlink's index (one numpy gather, not a Python loop); None where
    the log has no such format or it has no numpy form."""
    tid = reader.name_to_id.get(name)
    if tid is None:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    fmt = reader.formats[tid]
    if any(c not in _DF_TYPES for c in fmt.format) or len(fmt.columns) != len(fmt.format):
        return None
    dtype = np.dtype([(c, _DF_TYPES[ch]) for c, ch in zip(fmt.columns, fmt.format)])
    if dtype.itemsize != fmt.len - 3:
        return None
    offs = np.asarray(reader.offsets[tid] if tid < len(reader.offsets) else [], np.int64)
    offs = offs[offs + fmt.len <= reader.data_len]
    buf = np.frombuffer(reader.data_map, dtype=np.uint8)
    raw = buf[offs[:, None] + 3 + np.arange(dtype.itemsize)[None, :]]
    rec = np.ascontiguousarray(raw).view(dtype).reshape(-1)
    return offs, rec


def _column(rec: np.ndarray, fmt, name: str, default) -> np.ndarray:
    if name not in (rec.dtype.names or ()):
        return np.full(rec.shape[0], np.nan if default is None else default)
    ch = fmt.format[fmt.columns.index(name)]
    return rec[name].astype(float) * _DF_SCALE.get(ch, 1.0)


def _records_fast(reader) -> dict | None:
    """`_records` through `_gather`; None where pymavlink keeps no index or a format has no
    numpy form."""
    if not all(hasattr(reader, a) for a in ("offsets", "data_map", "name_to_id", "formats")):
        return None
    out: dict = {}
    for name, cols in _DF_COLUMNS.items():
        got = _gather(reader, name)
        if got is None:
            return None
        _, rec = got
        fmt = reader.formats.get(reader.name_to_id.get(name))
        rows = (np.column_stack([_column(rec, fmt, c, d) for c, d in cols]) if rec.size
                else np.zeros((0, len(cols))))
        if name == "BAT":
            rows = rows[rows[:, 2] == 0][:, :2]
        out[name] = list(rows)
    heads, data = _gather(reader, "ISBH"), _gather(reader, "ISBD")
    parm = _gather(reader, "PARM")
    if heads is None or data is None or parm is None:
        return None
    (h_off, h), (d_off, d) = heads, data
    out["ISBH"] = [(float(r["TimeUS"]), int(r["N"]), int(r["type"]), int(r["instance"]),
                    float(r["mul"]), int(r["smp_cnt"]), float(r["SampleUS"]),
                    float(r["smp_rate"])) for r in h] if h.size else []
    out["ISBD"] = []
    if h.size and d.size:
        order = np.argsort(h_off)
        owner = np.searchsorted(h_off[order], d_off, side="right") - 1
        for k, r in zip(owner, d):  # the latest header before it, of the same N
            if k >= 0 and int(h["N"][order[k]]) == int(r["N"]):
                out["ISBD"].append((int(order[k]), int(r["seqno"]), r["x"].astype(float),
                                    r["y"].astype(float), r["z"].astype(float)))
    _, p = parm
    out["PARM"] = ({r["Name"].split(b"\0")[0].decode(errors="replace"): float(r["Value"])
                    for r in p} if p.size else {})
    out["notes"] = []
    return out


def _records(reader) -> dict:
    """The records the vibration reader needs, as rows of floats (`_records_fast`, else
    pymavlink's own decoding, message by message)."""
    fast = _records_fast(reader)
    if fast is not None:
        return fast
    out: dict = {k: [] for k in ("GYR", "IMU", "RCOU", "CTUN", "BAT", "ISBH", "ISBD")}
    out["PARM"] = {}
    notes: list[str] = []
    latest: dict[int, int] = {}
    last = -1
    while True:
        try:
            msg = reader.recv_msg()
        except Exception as exc:  # noqa: BLE001 -- a damaged record: keep what came before
            notes.append(f"damaged log: stopped reading at byte {reader.offset}: {exc}")
            break
        if msg is None or reader.offset <= last:
            break
        last = reader.offset
        kind = msg.get_type()
        g = getattr
        if kind == "GYR":
            out[kind].append([g(msg, "TimeUS"), g(msg, "I", 0), g(msg, "SampleUS"),
                              g(msg, "GyrX"), g(msg, "GyrY"), g(msg, "GyrZ")])
        elif kind == "IMU":
            out[kind].append([g(msg, "TimeUS"), g(msg, "I", 0), g(msg, "GyrX"),
                              g(msg, "GyrY"), g(msg, "GyrZ")])
        elif kind == "RCOU":
            out[kind].append([g(msg, "TimeUS")] + [float(g(msg, f"C{i + 1}", 0) or 0)
                                                   for i in range(8)])
        elif kind == "CTUN":
            out[kind].append([g(msg, "TimeUS"), g(msg, "ThO", math.nan)])
        elif kind == "BAT" and g(msg, "Inst", 0) == 0:
            out[kind].append([g(msg, "TimeUS"), g(msg, "Volt", math.nan)])
        elif kind == "ISBH":
            latest[int(msg.N)] = len(out[kind])  # N is a uint16: it wraps on long logs
            out[kind].append((float(msg.TimeUS), int(msg.N), int(msg.type), int(msg.instance),
                              float(msg.mul), int(msg.smp_cnt), float(msg.SampleUS),
                              float(msg.smp_rate)))
        elif kind == "ISBD" and int(msg.N) in latest:  # the latest header of its N
            out[kind].append((latest[int(msg.N)], int(msg.seqno), np.asarray(msg.x, float),
                              np.asarray(msg.y, float), np.asarray(msg.z, float)))
        elif kind == "PARM":
            out["PARM"][str(msg.Name)] = float(msg.Value)
    out["notes"] = notes
    return out


def _instance(a: np.ndarray, notes: list[str], name: str) -> np.ndarray:
    """The rows of the lowest IMU instance (column 1)."""
    found = sorted(set(a[:, 1].astype(int).tolist()))
    if len(found) > 1:
        notes.append(f"{name}: IMU instance {found[0]} read (of {', '.join(map(str, found))})")
    return a[a[:, 1] == found[0]]


def _batch_blocks(headers, data, origin: float, notes: list[str]) -> list[GyroBlock]:
    """The batch sampler's gyro batches of the lowest instance, one block each."""
    gyro = [h for h in headers if h[2] == 1]
    if not gyro:
        notes.append("ISBH: the batch sampler logged no gyro batch (type 1), only "
                     "accelerometers")
        return []
    instances = sorted({h[3] for h in gyro})
    if len(instances) > 1:
        notes.append(f"ISBH: gyro instance {instances[0]} read (of "
                     f"{', '.join(map(str, instances))}; with INS_LOG_BAT_OPT's pre- and "
                     "post-filter option the higher ones are post-filter)")
    by_batch: dict[int, list] = {}
    for k, seq, x, y, z in data:
        by_batch.setdefault(k, []).append((seq, x, y, z))
    out, short = [], 0
    for k, (_t, _n, kind, inst, mul, count, sample_us, rate) in enumerate(headers):
        if kind != 1 or inst != instances[0] or k not in by_batch or mul <= 0 or rate <= 0:
            continue
        parts = sorted(by_batch[k], key=lambda p: p[0])
        seqs = [p[0] for p in parts]
        if seqs != list(range(len(seqs))):
            short += 1  # a lost ISBD inside the batch: keep the run before it
            k = next(i for i, s in enumerate(seqs) if s != i)
            parts = parts[:k]
        if not parts:
            continue
        xyz = np.column_stack([np.concatenate([p[i] for p in parts]) for i in (1, 2, 3)]) / mul
        xyz = xyz[:count]
        if xyz.shape[0] >= MIN_BLOCK_SAMPLES:
            out.append(GyroBlock((sample_us - origin) * 1e-6, rate, xyz))
    if short:
        notes.append(f"ISBD: {short} gyro batches miss a data record; kept up to the gap")
    return out


# ----------------------------------------------------------------------------- text tables
def _read_table(path: Path, columns: LogColumns | str) -> VibrationLog:
    cols = LogColumns.parse(columns) if isinstance(columns, str) else columns
    log = read_table_log(path, cols)
    s = log.streams["table"]
    names = ("roll_rate_rad_s", "pitch_rate_rad_s", "yaw_rate_rad_s")
    gyro = None
    if all(n in s.fields for n in names):
        gyro = ("table", blocks_from_samples(s.time_s, np.column_stack([s.fields[n]
                                                                         for n in names])))
    motors = sorted(int(f.split("_")[1]) for f in s.fields if f.startswith("motor_"))
    throttle = None
    if motors:
        values = np.column_stack([s.fields[f"motor_{m}"] for m in motors])
        units = {cols.mapping[f"motor_{m}"][1].strip().lower().replace("\u00b5", "u")
                 for m in motors}
        kind = "pwm_us" if units == {"us"} else "duty"
        if len(units) > 1 and "us" in units:
            raise InputError("motor_N columns mix PWM (us) with duties: give them all in one "
                             "unit", file=path, field="columns")
        throttle = Throttle(s.time_s, values, kind, "columns " + ", ".join(
            cols.mapping[f"motor_{m}"][0] for m in motors), tuple(motors))
    voltage = (s.time_s, s.fields["voltage_v"]) if "voltage_v" in s.fields else None
    return _checked(path, "csv", gyro, ("roll_rate, pitch_rate and yaw_rate columns "
                                        "(the gyro's x, y, z)",), throttle,
                    ("motor_N columns (PWM us, 0..1 or %)",), voltage=voltage,
                    notes=list(log.notes))


__all__ = ["GyroBlock", "Throttle", "VibrationLog", "blocks_from_samples",
           "read_vibration_log"]
