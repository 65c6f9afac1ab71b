"""One flight or stand log, whatever file it came from: named SI streams, parameters, notes.

Readers (`ulog`, `dataflash`, `table`) build a `Log`; everything downstream (log info, replay,
identification) reads only this object, never the file formats.

Examples
--------
>>> t = np.array([0.0, 0.01, 0.02, 0.03, 0.10, 0.11])
>>> att = Stream.from_arrays(t, {"roll_rad": 0.1 * t, "roll_sp_rad": np.full(6, 0.01)})
>>> round(att.rate_hz, 3), att.gaps[0][0], round(att.gaps[0][1], 3)  # 70 ms without samples
(100.0, 0.03, 0.07)
>>> log = Log(Path("flight.ulg"), "ulog", {"vehicle_attitude": att},
...           parameters={"MC_ROLLRATE_P": 0.15, "SYS_AUTOSTART": 4001.0})
>>> log.axes(), log.gains(), log.duration_s
({'roll': ('roll_sp_rad', 'roll_rad')}, {'MC_ROLLRATE_P': 0.15}, 0.11)
>>> r = log.resample(50.0, fields=["roll_rad"])
>>> r["time_s"], r["roll_rad"].round(4)
(array([0.  , 0.02, 0.04, 0.06, 0.08, 0.1 ]), array([0.   , 0.002, 0.004, 0.006, 0.008, 0.01 ]))
>>> try:
...     log.resample(50.0, fields=["pitch_rad"])
... except InputError as exc:
...     print(exc)
flight.ulg, field 'pitch_rad': no field 'pitch_rad' in this log (fields: roll_rad, roll_sp_rad)
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.core.errors import InputError

#: axis -> (setpoint field, measured field) pairs, the first found wins
AXIS_PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    "roll": (("roll_sp_rad", "roll_rad"), ("roll_rate_sp_rad_s", "roll_rate_rad_s")),
    "pitch": (("pitch_sp_rad", "pitch_rad"), ("pitch_rate_sp_rad_s", "pitch_rate_rad_s")),
    "yaw": (("yaw_sp_rad", "yaw_rad"), ("yaw_rate_sp_rad_s", "yaw_rate_rad_s")),
    "vertical": (("altitude_sp_m", "altitude_m"), ("vertical_speed_sp_m_s", "vertical_speed_m_s")),
}

#: log format -> parameter-name prefixes that hold controller gains
GAIN_PREFIXES: dict[str, tuple[str, ...]] = {
    "ulog": ("MC_", "MPC_"),
    "dataflash": ("ATC_", "PSC_", "MOT_"),
    "csv": (),
}

GAP_FACTOR = 3.0  # a sample interval this many times the median is a gap
#: angles that wrap at +-pi: unwrapped on their own samples before any interpolation (a
#: heading crossing 0/360 deg interpolated first sweeps through every heading in between)
WRAPPED = frozenset({"yaw_rad", "yaw_sp_rad"})
#: state fields (1/0 or a mode number) that hold until the next sample: never interpolated
HELD = frozenset({"armed", "altitude_hold", "flight_mode"})

#: timestamp validation (`clean_streams`): samples are grouped into spans that no gap longer
#: than SPLIT_GAP_S interrupts; a span with fewer than MIN_SPAN_SAMPLES samples (and under 1 %
#: of the largest) is corrupt timestamps, not data; a log longer than MAX_DURATION_S is corrupt
SPLIT_GAP_S = 10.0
MIN_SPAN_SAMPLES = 20
MAX_DURATION_S = 3 * 86400.0


@dataclass(frozen=True)
class Stream:
    """Samples of one message/topic on its own time base.

    Attributes
    ----------
    time_s : ndarray, shape (n,)
        Sample times in s from the start of the log, non-decreasing.
    fields : dict of str -> ndarray, shape (n,)
        Canonical SI field names (``roll_rad``, ``voltage_v``, ...) to values.
    rate_hz : float
        Median sample rate (nan with fewer than two distinct times).
    gaps : list of (float, float)
        ``(t_start_s, duration_s)`` of every interval longer than 3x the median interval.
    """

    time_s: np.ndarray
    fields: dict[str, np.ndarray]
    rate_hz: float
    gaps: list[tuple[float, float]]

    @classmethod
    def from_arrays(cls, time_s, fields: dict[str, np.ndarray]) -> Stream:
        """Build a stream, sorting by time and computing its rate and gaps."""
        t = np.asarray(time_s, dtype=float)
        cols = {k: np.asarray(v, dtype=float) for k, v in fields.items()}
        if t.size > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind="stable")
            t = t[order]
            cols = {k: v[order] for k, v in cols.items()}
        rate, gaps = math.nan, []
        if t.size > 1:
            dt = np.diff(t)
            positive = dt[dt > 0]
            if positive.size:
                med = float(np.median(positive))
                rate = 1.0 / med
                idx = np.nonzero(dt > GAP_FACTOR * med)[0]
                gaps = [(float(t[i]), float(dt[i])) for i in idx]
        return cls(time_s=t, fields=cols, rate_hz=rate, gaps=gaps)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time_s.size)

    @property
    def mean_rate_hz(self) -> float:
        """Samples per second over the stream's span (above the median rate when jittery)."""
        span = float(self.time_s[-1] - self.time_s[0]) if self.n > 1 else 0.0
        return (self.n - 1) / span if span > 0 else math.nan


@dataclass(frozen=True)
class Log:
    """A log from any source, as named SI streams.

    Attributes
    ----------
    source : Path
        The file read.
    format : str
        ``"ulog"``, ``"dataflash"`` or ``"csv"``.
    streams : dict of str -> Stream
        Source message/topic name (``vehicle_attitude``, ``ATT``, ``table``) to its samples,
        in priority order: where two streams carry the same field, the first one is used.
    parameters : dict of str -> float
        Firmware parameters the log carries (empty for tables).
    notes : list of str
        What the reader noticed: missing topics, truncation, output units.
    """

    source: Path
    format: str
    streams: dict[str, Stream]
    parameters: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def find(self, name: str) -> tuple[str, str]:
        """``(stream, field)`` holding `name` (``field`` or ``stream.field``); KeyError if none."""
        if name in self.fields_index():
            return self.fields_index()[name], name
        stream, _, fld = name.rpartition(".")
        if stream in self.streams and fld in self.streams[stream].fields:
            return stream, fld
        raise KeyError(name)

    def fields_index(self) -> dict[str, str]:
        """Field name -> the first stream (in priority order) that carries it with samples."""
        index: dict[str, str] = {}
        for sname, s in self.streams.items():
            for f in s.fields:
                if s.n > 0 and f not in index:
                    index[f] = sname
        return index

    def axes(self) -> dict[str, tuple[str, str]]:
        """Axes (roll, pitch, yaw, vertical) with both a setpoint and a measurement.

        Returns axis -> ``(setpoint_field, measured_field)``; the angle (altitude) pair is
        preferred over the rate (vertical speed) pair.
        """
        index = self.fields_index()
        found = {}
        for axis, pairs in AXIS_PAIRS.items():
            for sp, meas in pairs:
                if sp in index and meas in index:
                    found[axis] = (sp, meas)
                    break
        return found

    @property
    def duration_s(self) -> float:
        """From the first to the last sample of any stream."""
        ts = [s.time_s for s in self.streams.values() if s.n]
        if not ts:
            return 0.0
        return float(max(t[-1] for t in ts) - min(t[0] for t in ts))

    def resample(
        self,
        rate_hz: float,
        t0: float | None = None,
        t1: float | None = None,
        fields: list[str] | None = None,
    ) -> dict[str, np.ndarray]:
        """Put fields on one uniform time base ``time_s = t0 + k / rate_hz``
        (linear interpolation).

        Parameters
        ----------
        rate_hz : float
            Sample rate of the common time base.
        t0, t1 : float, optional
            Window in s; clipped to the overlap of the streams used.
        fields : list of str, optional
            Field names (``roll_rad`` or ``stream.field``); by default every field of every
            stream with at least two samples (first stream wins on duplicate names).

        Returns
        -------
        dict of str -> ndarray
            ``time_s`` and one array per field, all the same length.
        """
        if not rate_hz > 0:
            raise InputError(f"resample rate must be positive, got {rate_hz}", file=self.source)
        if fields is None:
            index = {f: s for f, s in self.fields_index().items() if self.streams[s].n >= 2}
            picks = [(f, s, f) for f, s in index.items()]
        else:
            picks = []
            for name in fields:
                try:
                    sname, fld = self.find(name)
                except KeyError:
                    raise InputError(
                        f"no field '{name}' in this log "
                        f"(fields: {', '.join(self.fields_index())})",
                        file=self.source, field=name,
                    ) from None
                picks.append((name, sname, fld))
        if not picks:
            raise InputError("no stream with two or more samples to resample", file=self.source)
        used = {s for _, s, _ in picks}
        lo = max(float(self.streams[s].time_s[0]) for s in used)
        hi = min(float(self.streams[s].time_s[-1]) for s in used)
        lo = lo if t0 is None else max(lo, float(t0))
        hi = hi if t1 is None else min(hi, float(t1))
        if not hi >= lo:
            raise InputError(
                f"streams {', '.join(sorted(used))} do not overlap in time"
                + ("" if t0 is None and t1 is None else f" within [{t0}, {t1}] s"),
                file=self.source,
            )
        n = math.floor((hi - lo) * rate_hz + 1e-9) + 1
        t = lo + np.arange(n) / rate_hz  # k * dt, never accumulated
        out = {"time_s": t}
        for name, sname, fld in picks:
            s = self.streams[sname]
            if fld in HELD:
                out[name] = self.held(name, t)
                continue
            v = np.asarray(s.fields[fld], float)
            if fld in WRAPPED:  # unwrap first, resample after
                v = v.copy()
                ok = np.isfinite(v)
                v[ok] = np.unwrap(v[ok])
            out[name] = np.interp(t, s.time_s, v)
        return out

    def held(self, name: str, t: np.ndarray) -> np.ndarray:
        """A state field (``armed``, ``altitude_hold``...) at times `t`, each value held until
        the next sample (the first value before it).

        Examples
        --------
        >>> log = Log(Path("x.ulg"), "ulog", {"vehicle_status": Stream.from_arrays(
        ...     np.array([0.0, 2.0, 5.0]), {"armed": np.array([0.0, 1.0, 0.0])})})
        >>> log.held("armed", np.array([0.0, 1.9, 2.0, 4.0, 6.0]))
        array([0., 0., 1., 1., 0.])
        """
        sname, fld = self.find(name)
        s = self.streams[sname]
        k = np.searchsorted(s.time_s, np.asarray(t, float), side="right") - 1
        return np.asarray(s.fields[fld], float)[np.clip(k, 0, s.n - 1)]

    def gains(self) -> dict[str, float]:
        """Controller-gain parameters (MC_/MPC_ for PX4, ATC_/PSC_/MOT_ for ArduPilot)."""
        prefixes = GAIN_PREFIXES.get(self.format, ())
        return {k: v for k, v in sorted(self.parameters.items()) if k.startswith(prefixes)}

    def to_dict(self) -> dict:
        """JSON-ready summary (what ``log info --json`` prints)."""

        def num(x: float):
            return None if not math.isfinite(x) else round(float(x), 6)

        return {
            "source": str(self.source),
            "format": self.format,
            "duration_s": num(self.duration_s),
            "streams": {
                name: {
                    "samples": s.n,
                    "rate_hz": num(s.rate_hz),
                    "mean_rate_hz": num(s.mean_rate_hz),
                    "fields": list(s.fields),
                    "gaps": [{"t_s": num(a), "duration_s": num(b)} for a, b in s.gaps],
                }
                for name, s in self.streams.items()
            },
            "axes": {
                axis: {"setpoint": sp, "measurement": meas}
                for axis, (sp, meas) in self.axes().items()
            },
            "parameters": {"count": len(self.parameters),
                           "gains": {k: (v if math.isfinite(v) else None)
                                     for k, v in self.gains().items()}},
            "notes": list(self.notes),
        }


def _monotone_keep(t: np.ndarray) -> np.ndarray:
    """Mask of a longest non-decreasing subsequence of `t` (file order): the fewest samples
    to drop so that time never goes backwards."""
    n = int(t.size)
    keep = np.ones(n, dtype=bool)
    if n < 2 or not np.any(np.diff(t) < 0):
        return keep
    tails: list[float] = []  # tails[k]: least last time of a kept run of length k + 1
    tail_idx: list[int] = []
    prev = [-1] * n
    for i, x in enumerate(t.tolist()):
        k = bisect.bisect_right(tails, x)
        if k == len(tails):
            tails.append(x)
            tail_idx.append(i)
        else:
            tails[k] = x
            tail_idx[k] = i
        prev[i] = tail_idx[k - 1] if k else -1
    keep[:] = False
    i = tail_idx[-1]
    while i >= 0:
        keep[i] = True
        i = prev[i]
    return keep


def _plural(n: int, word: str = "sample") -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def clean_streams(
    raw: dict[str, tuple[np.ndarray, dict[str, np.ndarray]]],
    origin: float | None,
    notes: list[str],
    what: str = "timestamps",
    scale: float = 1.0,
) -> dict[str, Stream]:
    """Validate the timestamps of a reader's streams, drop the corrupt samples, build `Stream` s.

    Parameters
    ----------
    raw : dict of str -> (ndarray, dict of str -> ndarray)
        Stream name -> (times on any origin, in file order; its fields), priority order.
    origin : float or None
        The log's start on the same clock (the ULog header's timestamp, the first DataFlash
        record); times are returned relative to it, or to the first kept sample where it is
        None or more than `MAX_DURATION_S` away from the data.
    notes : list of str
        What was dropped is appended here, naming the stream, the count and why.
    what : str
        What the notes call the times (``timestamps``, ``TimeUS values``).
    scale : float
        Seconds per unit of the times and `origin` (1e-6 for microseconds).

    Returns
    -------
    dict of str -> Stream
        The streams that still have samples, in the order of `raw`.

    Notes
    -----
    Dropped: non-finite times; samples in a span of the log (all streams together) that a gap
    of more than `SPLIT_GAP_S` cuts off from the rest and that holds fewer than
    `MIN_SPAN_SAMPLES` samples and under 1 % of the largest span (a flipped or overwritten
    timestamp far before or beyond the recording); then, per stream, the fewest samples whose
    removal makes time non-decreasing in file order (timestamps out of order). A log whose
    kept spans still cover more than `MAX_DURATION_S` keeps only its largest span.

    Raises
    ------
    InputError
        When no two samples are within `SPLIT_GAP_S` of each other, or the largest span
        alone covers more than `MAX_DURATION_S`: no timestamp is plausible.

    Examples
    --------
    >>> t = np.r_[np.arange(10) * 0.1, 6.0e7, np.arange(10, 20) * 0.1]
    >>> t[4] = 0.05  # one timestamp out of order
    >>> notes = []
    >>> s = clean_streams({"att": (t, {"x": np.arange(21.0)})}, 0.0, notes)["att"]
    >>> s.n, round(float(s.time_s[-1]), 6)
    (19, 1.9)
    >>> for n in notes: print(n)
    att: dropped 1 sample with timestamps beyond the last plausible time (1.9 s)
    att: dropped 1 sample with timestamps out of order
    """
    times = {k: np.asarray(t, dtype=float) for k, (t, _) in raw.items()}
    keep = {k: np.isfinite(t) for k, t in times.items()}
    for k, m in keep.items():
        if not m.all():
            notes.append(f"{k}: dropped {_plural(int((~m).sum()))} with non-finite {what}")
    spans: list[tuple[float, float]] = []
    every = np.sort(np.concatenate([t[keep[k]] for k, t in times.items()] or [np.zeros(0)]))
    if every.size:
        cut = np.nonzero(np.diff(every) > SPLIT_GAP_S / scale)[0]
        starts = np.r_[0, cut + 1]
        ends = np.r_[cut, every.size - 1]
        counts = ends - starts + 1
        big = int(np.argmax(counts))
        if counts[big] < 2 <= every.size:
            raise InputError(f"implausible {what}: no two samples within {SPLIT_GAP_S:g} s "
                             "of each other")
        floor = max(MIN_SPAN_SAMPLES, 0.01 * counts[big])
        chosen = [i for i in range(starts.size) if i == big or counts[i] >= floor]
        spans = [(float(every[starts[i]]), float(every[ends[i]])) for i in chosen]
        if (spans[-1][1] - spans[0][0]) * scale > MAX_DURATION_S:
            spans = [(float(every[starts[big]]), float(every[ends[big]]))]
            notes.append(f"timestamps cover more than {MAX_DURATION_S / 86400:g} days: "
                         "only the largest stretch of the log is kept")
        if (spans[-1][1] - spans[0][0]) * scale > MAX_DURATION_S:
            raise InputError(f"implausible {what}: the samples span "
                             f"{(spans[-1][1] - spans[0][0]) * scale / 86400:.1f} days")
    lo = spans[0][0] if spans else 0.0
    hi = spans[-1][1] if spans else 0.0
    if origin is None or not math.isfinite(origin) or abs(lo - origin) * scale > MAX_DURATION_S:
        if origin is not None and spans:
            notes.append("the log's start time is implausible: times are from the first "
                         "plausible sample")
        origin = lo
    streams: dict[str, Stream] = {}
    for k, (_, fields) in raw.items():
        t, m = times[k], keep[k]
        before = m & (t < origin)
        if before.any():  # stamped before the log began: a clock that had not started
            notes.append(f"{k}: dropped {_plural(int(before.sum()))} with {what} before the "
                         f"log's start ({(float(t[before].min()) - origin) * scale:.6g} s)")
            m = m & ~before
        inside = np.zeros(t.size, dtype=bool)
        for a, b in spans:
            inside |= (t >= a) & (t <= b)
        inside &= m
        late, early = int((m & (t > hi)).sum()), int((m & (t < lo)).sum())
        between = int((m & ~inside).sum()) - late - early
        if late:
            notes.append(f"{k}: dropped {_plural(late)} with {what} beyond the last "
                         f"plausible time ({(hi - origin) * scale:.6g} s)")
        if early:
            notes.append(f"{k}: dropped {_plural(early)} with {what} before the first "
                         f"plausible time ({(lo - origin) * scale:.6g} s)")
        if between:
            notes.append(f"{k}: dropped {_plural(between)} with {what} alone in a gap of "
                         f"more than {SPLIT_GAP_S:g} s in the log")
        idx = np.nonzero(inside)[0]
        order = _monotone_keep(t[idx])
        if not order.all():
            notes.append(f"{k}: dropped {_plural(int((~order).sum()))} with {what} out of order")
        idx = idx[order]
        if idx.size == 0:
            notes.append(f"{k}: no sample with plausible {what} left: stream dropped")
            continue
        streams[k] = Stream.from_arrays((t[idx] - origin) * scale,
                                        {f: np.asarray(v)[idx] for f, v in fields.items()})
    return streams
