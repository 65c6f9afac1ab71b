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
        """Put fields on one uniform time base ``time_s = t0 + k / rate_hz`` (linear interpolation).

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
                        f"no field '{name}' in this log (fields: {', '.join(self.fields_index())})",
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
            out[name] = np.interp(t, s.time_s, s.fields[fld])
        return out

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
            "parameters": {"count": len(self.parameters), "gains": self.gains()},
            "notes": list(self.notes),
        }
