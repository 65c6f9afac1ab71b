"""Measurement noise of the IMU channels of a bench or stand log, per throttle level.

Gives the standard deviation of each accelerometer and gyro axis about its local trend, the
vibration level, and the ``sensors.noise`` section of a vehicle file derived from them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import yaml

from rotortune.bench.table import BenchTable
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.units import G0

ACC = ("acc_x_m_s2", "acc_y_m_s2", "acc_z_m_s2")
GYRO = ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")
VIBRATION = "vibration_m_s2"
# Drive signals that define the constant-throttle segments, in order of preference.
_DRIVES = (("esc_us", "esc_lower_us"), ("duty", "duty_lower"))


@dataclass(frozen=True)
class ThrottleLevel:
    """Noise at one constant drive signal.

    Attributes
    ----------
    signal : dict of str -> float
        The drive signal(s) of the level: ``{"esc_us": 1500.0}`` or ``{"duty": 0.4}``; a
        coaxial recording has the lower motor's signal too.
    samples : int
        Samples used, over all segments at this signal.
    std : dict of str -> float
        Standard deviation per channel (SI), except ``vibration_m_s2``: its mean level.
    """

    signal: dict[str, float]
    samples: int
    std: dict[str, float]


@dataclass(frozen=True)
class NoiseEstimate:
    """Measurement noise of one log.

    Attributes
    ----------
    source : str
        The file the table was read from.
    std : dict of str -> float
        Standard deviation of every accelerometer (m/s²) and gyro (rad/s) channel about its
        local trend, pooled over all constant-throttle segments; ``vibration_m_s2`` is the
        mean of the recorded vibration magnitude (already RMS-like), not a deviation.
    samples : int
        Samples used.
    by_throttle : tuple of ThrottleLevel
        One entry per constant drive signal, in increasing signal; empty unless the log holds
        at least two such levels with enough samples each.
    notes : tuple of str
        How the estimate was made and what was dropped.
    """

    source: str
    std: dict[str, float]
    samples: int
    by_throttle: tuple[ThrottleLevel, ...]
    notes: tuple[str, ...]

    def sensor_noise(self, *, accel_weight: float = 0.02) -> dict[str, float]:
        """The ``sensors.noise`` section of a vehicle file, with only what the data supports.

        Both keys use the highest throttle level (hover and above matter most), or the
        pooled estimate when there is no per-throttle breakdown; each takes the worst axis.

        - ``rate_rad_s``: the largest gyro standard deviation over the axes.
        - ``attitude_rad``: ``k * atan(sigma_acc / g)``, with sigma_acc the largest
          accelerometer standard deviation and ``k = sqrt(a / (2 - a))`` the standard
          deviation a complementary attitude filter ``theta = (1 - a) (theta + w dt) + a
          theta_acc`` passes of white noise on the accelerometer tilt ``theta_acc``.

        A bench has no barometer: ``altitude_m`` is never given.

        Parameters
        ----------
        accel_weight : float
            The filter's accelerometer weight ``a`` per update, in (0, 1]; 1 gives the raw
            accelerometer tilt noise. The default 0.02 (k ≈ 0.10) assumes one filter update
            per logged sample; a filter updated n times as often sees about 1/sqrt(n) less.

        Examples
        --------
        >>> est = NoiseEstimate("log.csv", {"acc_x_m_s2": 0.5, "gyro_x_rad_s": 0.01}, 100,
        ...                     (), ())
        >>> {k: round(v, 4) for k, v in est.sensor_noise(accel_weight=1.0).items()}
        {'rate_rad_s': 0.01, 'attitude_rad': 0.0509}
        """
        if not 0.0 < accel_weight <= 1.0:
            raise InputError(f"accel_weight {accel_weight:g} is outside (0, 1]",
                             field="accel_weight")
        ref = self.by_throttle[-1].std if self.by_throttle else self.std
        out: dict[str, float] = {}
        gyro = [ref[c] for c in GYRO if c in ref]
        if gyro:
            out["rate_rad_s"] = max(gyro)
        acc = [ref[c] for c in ACC if c in ref]
        if acc:
            k = math.sqrt(accel_weight / (2.0 - accel_weight))
            out["attitude_rad"] = k * math.atan(max(acc) / G0)
        return out


def estimate_noise(table: BenchTable, *, min_samples: int = 20,
                   settle_s: float = 0.3) -> NoiseEstimate:
    """Estimate the measurement noise of the IMU channels of a bench or stand log.

    The log is cut into segments of constant drive signal (``esc_us`` or ``duty``). In each
    segment a straight line is fitted to every accelerometer and gyro channel and the
    residual variance taken with n - 2 degrees of freedom, so neither the throttle's effect
    on the mean (gravity, thrust loading, gyro bias) nor a slow drift counts as noise.
    Segments at the same signal are pooled into one level.

    Parameters
    ----------
    table : BenchTable
        A log with at least one of the ``acc_*``, ``gyro_*`` or ``vibration_m_s2`` columns.
    min_samples : int
        Segments with fewer samples (after `settle_s`) are not used.
    settle_s : float
        Samples this soon after a signal change are the motor's transient and are dropped;
        needs a time column, otherwise nothing is dropped.

    Raises
    ------
    InputError
        No IMU column, fewer than `min_samples` samples, or no constant-signal segment with
        `min_samples` samples; the message names the file.
    """
    if min_samples < 3:
        raise InputError("min_samples must be at least 3 (a trend is fitted per segment)",
                         field="min_samples")
    channels = [c for c in ACC + GYRO if table.has(c)]
    vibration = table.has(VIBRATION)
    if not channels and not vibration:
        raise InputError("no IMU columns: expected AccX/AccY/AccZ, Vibration or gyro "
                         "columns (or map acc_x=..., gyro_x=... with --columns)", file=table.path)
    if len(table) < min_samples:
        raise InputError(f"{len(table)} samples: a noise estimate needs at least {min_samples}",
                         file=table.path)
    for c in channels + ([VIBRATION] if vibration else []):
        _check_channel(table, c)
    notes: list[str] = []
    names, drive = _drive(table, notes)
    t = table.columns.get("time_s")
    x = t if t is not None else np.arange(len(table), dtype=float)
    segments = _segments(len(table), drive, t, settle_s, min_samples, notes)
    if not segments:
        raise InputError(f"no segment of constant signal with {min_samples} samples or more "
                         "(after the settling time): hold each throttle level a few seconds",
                         file=table.path)
    keys = channels + ([VIBRATION] if vibration else [])
    # level -> [samples, degrees of freedom, per key: squared residuals (noise) or values]
    sums: dict[tuple[float, ...], np.ndarray] = {}
    for lo, hi in segments:
        key = tuple(float(d) for d in drive[lo]) if drive is not None else ()
        row = np.array([hi - lo, hi - lo - 2] + [
            _segment_sum(x[lo:hi], table.columns[c][lo:hi], noise=c != VIBRATION)
            for c in keys])
        sums[key] = sums.get(key, 0.0) + row
    total = cast(np.ndarray, sum(sums.values()))  # `segments` is not empty, nor is `sums`
    by_throttle: tuple[ThrottleLevel, ...] = ()
    if len(sums) >= 2:
        order = sorted(sums, key=lambda k: (max(k), k))
        by_throttle = tuple(ThrottleLevel(dict(zip(names, k)), int(sums[k][0]),
                                          _std(sums[k], keys))
                            for k in order)
    else:
        notes.append("one constant throttle level: no per-throttle breakdown")
    notes.insert(0, "noise: standard deviation about a straight line fitted in each "
                    f"constant-signal segment ({len(segments)} segment(s), {int(total[0])} "
                    "samples), so the throttle's effect on the mean and slow drift are not "
                    "counted")
    if vibration:
        notes.insert(1, "vibration_m_s2: the recorded vibration magnitude (already RMS-like), "
                        "reported as is: its mean level, not a standard deviation")
    std = _std(total, keys)
    for c in channels:
        if not np.isfinite(std[c]) or std[c] == 0:
            raise InputError(f"noise {'is not finite' if std[c] else '0'}: the column is "
                             "constant within every constant-signal segment (a stuck or "
                             "saturated sensor, or values too large)", file=table.path,
                             column=table.headers.get(c, c))
    return NoiseEstimate(table.path, std, int(total[0]), by_throttle, tuple(notes))


def _check_channel(table: BenchTable, name: str) -> None:
    """Refuse an IMU column that is constant (no sensor, stuck) or not finite."""
    y = table.columns[name]
    col = table.headers.get(name, name)
    bad = ~np.isfinite(y)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{y[i]:g} is not a finite {name} value", file=table.path,
                         line=int(table.lines[i]), column=col)
    if len(y) > 1 and np.ptp(y) == 0:
        raise InputError(f"column is constant ({y[0]:g} on all {len(y)} rows): no sensor or a "
                         "stuck one; its noise would be written as 0 (drop the column or map "
                         "only the live ones with --columns)", file=table.path, column=col)


def _std(row: np.ndarray, keys: list[str]) -> dict[str, float]:
    """Pooled standard deviations (vibration: mean level) from a row of level sums."""
    n, dof = row[0], row[1]
    return {c: float(v / n if c == VIBRATION else np.sqrt(v / dof)) for c, v in zip(keys, row[2:])}


def _segment_sum(x: np.ndarray, y: np.ndarray, *, noise: bool) -> float:
    """Sum of squared residuals about the least-squares line (noise), or sum of values."""
    if not noise:
        return float(np.sum(y))
    xs = x - x.mean()
    slope = np.dot(xs, y) / np.dot(xs, xs) if np.any(xs) else 0.0
    return float(np.sum((y - y.mean() - slope * xs) ** 2))


def _drive(table: BenchTable, notes: list[str]):
    """Names and (n, 1 or 2) array of the drive signals, or (), None without one."""
    for group in _DRIVES:
        names = tuple(n for n in group if table.has(n))
        if names and names[0] == group[0]:
            return names, np.column_stack([table.columns[n] for n in names])
    notes.append("no ESC signal or duty column: the whole log taken as one segment")
    return (), None


def _segments(n: int, drive, t, settle_s: float, min_samples: int, notes: list[str]):
    """(start, stop) rows of every constant-signal segment long enough to use."""
    if drive is None:
        return [(0, n)]
    change = np.flatnonzero(np.any(np.diff(drive, axis=0) != 0, axis=1)) + 1
    starts = np.r_[0, change]
    stops = np.r_[change, n]
    out, trimmed, short = [], 0, 0
    for i, (lo, hi) in enumerate(zip(starts, stops)):
        if i > 0 and t is not None and settle_s > 0:
            skip = int(np.searchsorted(t[lo:hi] - t[lo], settle_s, side="left"))
            trimmed += min(skip, hi - lo)
            lo = min(lo + skip, hi)
        if hi - lo >= min_samples:
            out.append((int(lo), int(hi)))
        else:
            short += hi - lo
    if trimmed:
        notes.append(f"{trimmed} samples within {settle_s:g} s of a signal change (motor "
                     "transient) dropped")
    elif len(starts) > 1 and t is None:
        notes.append("no time column: samples right after a signal change kept (transient)")
    if short:
        notes.append(f"{short} samples in segments shorter than {min_samples} samples "
                     "(ramps, short steps) not used")
    return out


def write_noise_yaml(estimate: NoiseEstimate, path: str | Path, *,
                     accel_weight: float = 0.02) -> Path:
    """Write a noise estimate as YAML whose ``sensors:`` section pastes into a vehicle file.

    The document holds ``sensors.noise`` (`NoiseEstimate.sensor_noise`), ``noise_overall``
    (the pooled standard deviations), ``noise_by_throttle`` (one entry per level: its
    signal, ``samples`` and ``std``), ``source`` and ``notes``. The file is written atomically.

    Parameters
    ----------
    estimate : NoiseEstimate
    path : str or Path
    accel_weight : float
        Passed to `NoiseEstimate.sensor_noise`.

    Returns
    -------
    Path
        The file written.
    """
    floats = lambda d: {k: float(v) for k, v in d.items()}  # noqa: E731
    doc = {
        "sensors": {"noise": floats(estimate.sensor_noise(accel_weight=accel_weight))},
        "noise_overall": {"samples": int(estimate.samples), "std": floats(estimate.std)},
        "noise_by_throttle": [{**floats(lv.signal), "samples": int(lv.samples),
                               "std": floats(lv.std)} for lv in estimate.by_throttle],
        "source": estimate.source,
        "notes": list(estimate.notes),
    }
    return write_text_atomic(path, yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
