"""Real against simulated response on one time base: RMSE, squared error, correlation,
delay and overshoot per axis, and the method's Fig. 4.

The metric functions are plain array functions (tested against hand-computed cases);
`compare` applies them per axis and returns a `Comparison` with `.plot()`, `.to_csv()` and
`.to_dict()` (JSON-ready: never NaN, an unstable simulation is reported as such).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotortune.core.files import atomic_path
from rotortune.core.plotting import COLOURS, new_figure, write_figure_atomic


# ------------------------------------------------------------------------------ metrics
def rmse(real, simulated) -> float:
    """Root-mean-square difference of two equal-length arrays (their units)."""
    e = np.asarray(real, float) - np.asarray(simulated, float)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan


def correlation(real, simulated) -> float:
    """Pearson correlation; nan when either signal is constant."""
    a = np.asarray(real, float) - np.mean(real)
    b = np.asarray(simulated, float) - np.mean(simulated)
    den = math.sqrt(float(np.sum(a * a)) * float(np.sum(b * b)))
    return float(np.sum(a * b) / den) if den > 0 else math.nan


def estimate_delay(real, simulated, dt: float, max_delay_s: float | None = None) -> float:
    """Delay of `real` behind `simulated` in s (positive: the real response comes later),
    from the peak of their cross-correlation, refined between samples by a parabola.

    Both signals have their means removed; `max_delay_s` bounds the search (default a
    quarter of the record). nan for constant signals.
    """
    a = np.asarray(real, float) - np.mean(real)
    b = np.asarray(simulated, float) - np.mean(simulated)
    n = len(a)
    if n < 3 or not (np.any(a) and np.any(b)):
        return math.nan
    lim = n // 4 if max_delay_s is None else min(int(round(max_delay_s / dt)), n - 2)
    lim = max(lim, 1)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    xc = np.fft.irfft(np.fft.rfft(a, size) * np.conj(np.fft.rfft(b, size)), size)
    lags = np.arange(-lim, lim + 1)
    # the plain (biased) sum: dividing by the overlap would tilt a broad peak off its place
    vals = xc[lags % size]
    k = int(np.argmax(vals))
    shift = 0.0
    if 0 < k < len(vals) - 1:
        y0, y1, y2 = vals[k - 1], vals[k], vals[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            shift = 0.5 * (y0 - y2) / den
    return float((lags[k] + shift) * dt)


def overshoot(setpoint, response, min_move: float = 1e-9) -> float:
    """Largest excursion past the final setpoint, as a fraction of the move from the
    response's start (median of its first 5 samples) to it (0 when it never passes); nan when
    that move is smaller than `min_move` (no step to overshoot)."""
    sp = np.asarray(setpoint, float)
    y = np.asarray(response, float)
    if not len(y):
        return math.nan
    a, b = float(np.median(y[:5])), float(sp[-1])  # the start, robust to one noisy sample
    move = b - a
    if abs(move) < min_move:
        return math.nan
    return max(float(np.max(np.sign(move) * (y - b))) / abs(move), 0.0)


def step_reached(setpoint, response, fraction: float = 0.9, min_move: float = 1e-9) -> int:
    """Index of the first sample where `response` has covered `fraction` of the move from its
    start (median of its first 5 samples) to the setpoint, in the setpoint's direction;
    -1 when it never does or there is no step (a move under `min_move`)."""
    sp = np.asarray(setpoint, float)
    y = np.asarray(response, float)
    if not len(y):
        return -1
    a = float(np.median(y[:5]))
    move = sp - a
    ok = (np.abs(move) >= min_move) & (np.sign(move) * (y - a) >= fraction * np.abs(move))
    hit = np.flatnonzero(ok)
    return int(hit[0]) if len(hit) else -1


def ise_ratio(setpoint, real, simulated, start: int = 0) -> float:
    """Integrated squared tracking error of the simulation over the real one's, from sample
    `start` on (nan when the real error is zero or `start` is -1)."""
    if start < 0:
        return math.nan
    sp = np.asarray(setpoint, float)[start:]
    e_real = float(np.sum((sp - np.asarray(real, float)[start:]) ** 2))
    e_sim = float(np.sum((sp - np.asarray(simulated, float)[start:]) ** 2))
    return e_sim / e_real if e_real > 0 else math.nan


def json_number(x, digits: int = 6):
    """A JSON number: rounded, None for nan/inf."""
    if x is None or not math.isfinite(float(x)):
        return None
    return round(float(x), digits)


# -------------------------------------------------------------------------- comparison
#: smallest move from the first value to the final setpoint that counts as a step
MIN_STEP = {"roll": np.deg2rad(0.5), "pitch": np.deg2rad(0.5), "yaw": np.deg2rad(0.5),
            "vertical": 0.05}
#: axis -> (display factor from SI, display unit)
DISPLAY = {"roll": (180 / np.pi, "deg"), "pitch": (180 / np.pi, "deg"),
           "yaw": (180 / np.pi, "deg"), "vertical": (1.0, "m")}


@dataclass(frozen=True)
class AxisMetrics:
    """Real against simulated on one axis; angles in rad (``*_deg`` in degrees), altitude m.

    `overshoot_*` are fractions of the step; nan where there is no step. `ise_ratio` is the
    simulation's integrated squared tracking error over the real one's on the whole record,
    `settled_ise_ratio` the same from `settled_from_s`, the moment the real response first
    covers 90 % of the setpoint step (nan without a step).
    """

    axis: str
    rmse: float
    correlation: float
    delay_s: float
    overshoot_real: float
    overshoot_simulated: float
    samples: int
    ise_ratio: float = math.nan
    settled_ise_ratio: float = math.nan
    settled_from_s: float = math.nan

    def to_dict(self) -> dict:
        factor, unit = DISPLAY[self.axis]
        return {"rmse": json_number(self.rmse), "unit": "m" if unit == "m" else "rad",
                f"rmse_{unit}": json_number(self.rmse * factor),
                "correlation": json_number(self.correlation),
                "delay_s": json_number(self.delay_s),
                "overshoot_real": json_number(self.overshoot_real),
                "overshoot_simulated": json_number(self.overshoot_simulated),
                "ise_ratio": json_number(self.ise_ratio),
                "settled_ise_ratio": json_number(self.settled_ise_ratio),
                "settled_from_s": json_number(self.settled_from_s),
                "samples": self.samples}


@dataclass(frozen=True)
class Comparison:
    """A recorded response against its simulation, per axis, on one time base.

    Attributes
    ----------
    time : (n,) s from the window start
    setpoint, real, simulated : dict axis -> (n,) SI (rad, m up); `simulated` is nan after
        the step where an unstable run stopped
    metrics : dict axis -> AxisMetrics (over the steps the simulation ran)
    stable : bool; False when the simulation diverged and stopped early
    steps : steps the simulation ran
    label : what was compared (log, vehicle, plant)
    notes : tuple of str
    """

    time: np.ndarray
    setpoint: dict
    real: dict
    simulated: dict
    metrics: dict
    stable: bool
    steps: int
    label: str = ""
    notes: tuple = field(default_factory=tuple)

    @property
    def axes(self) -> tuple[str, ...]:
        return tuple(self.metrics)

    def squared_error(self, axis: str) -> np.ndarray:
        """(real - simulated)² on one axis, SI units squared (nan where the run stopped)."""
        return (self.real[axis] - self.simulated[axis]) ** 2

    def to_dict(self) -> dict:
        """JSON-ready numbers (no NaN: missing values are null)."""
        return {"stable": self.stable, "steps": self.steps, "samples": len(self.time),
                "duration_s": json_number(len(self.time) * (self.time[1] - self.time[0])
                                   if len(self.time) > 1 else 0.0),
                "axes": {a: m.to_dict() for a, m in self.metrics.items()},
                "notes": list(self.notes)}

    def to_csv(self, path: str | Path) -> Path:
        """``time_s``, and per axis ``<axis>_sp_deg``, ``<axis>_real_deg``, ``<axis>_sim_deg``
        (``_m`` for the vertical axis), atomically; an empty cell where the simulation had
        stopped."""
        cols = {"time_s": self.time}
        for a in self.axes:
            factor, unit = DISPLAY[a]
            cols[f"{a}_sp_{unit}"] = self.setpoint[a] * factor
            cols[f"{a}_real_{unit}"] = self.real[a] * factor
            cols[f"{a}_sim_{unit}"] = self.simulated[a] * factor
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for row in zip(*cols.values()):
                w.writerow(["" if not math.isfinite(v) else f"{v:.9g}" for v in row])
        return Path(path)

    def plot(self, path: str | Path | None = None):
        """The method's Fig. 4: per axis setpoint, real and simulated response, with the
        squared error of each (against the setpoint) below. Saves a PNG if `path`."""

        axes = list(self.axes)
        fig = new_figure((5.2 * len(axes), 5.8))
        grid = fig.subplots(2, len(axes), squeeze=False, sharex=True,
                            gridspec_kw={"height_ratios": [2.2, 1]})
        for j, a in enumerate(axes):
            factor, unit = DISPLAY[a]
            top, bottom = grid[0, j], grid[1, j]
            sp = self.setpoint[a] * factor
            top.plot(self.time, self.real[a] * factor, color=COLOURS["real"], lw=1.3,
                     label="real (log)")
            top.plot(self.time, self.simulated[a] * factor, color=COLOURS["simulated"], lw=1.3,
                     label="simulated")
            top.plot(self.time, sp, "--", color=COLOURS["setpoint"], lw=1.1, label="setpoint")
            m = self.metrics[a]
            top.set_title(
                f"{a}: RMSE {m.rmse * factor:.3g} {unit}, delay "
                f"{m.delay_s * 1e3 if math.isfinite(m.delay_s) else float('nan'):.0f} ms",
                fontsize=9)
            top.set_ylabel(f"{a} [{unit}]")
            top.grid(alpha=0.3)
            bottom.plot(self.time, (self.real[a] * factor - sp) ** 2, color=COLOURS["real"],
                        lw=1.0, label="real")
            bottom.plot(self.time, (self.simulated[a] * factor - sp) ** 2,
                        color=COLOURS["simulated"], lw=1.0, label="simulated")
            bottom.set_ylabel(f"squared error [{unit}²]")
            bottom.set_xlabel("time [s]")
            bottom.grid(alpha=0.3)
        grid[0, 0].legend(fontsize=8)
        grid[1, 0].legend(fontsize=7)
        state = "" if self.stable else ", simulation UNSTABLE (diverged, stopped early)"
        fig.suptitle(f"{self.label}{state}", fontsize=9)
        fig.tight_layout()
        if path is not None:
            write_figure_atomic(fig, path)
        return fig


def compare(time, setpoint: dict, real: dict, simulated: dict, *, stable: bool = True,
            label: str = "", notes=(), max_delay_s: float | None = None,
            mask: dict | None = None) -> Comparison:
    """Compare real and simulated responses per axis (dicts axis -> (n,) arrays, SI).

    `simulated` arrays may be shorter than `time` (an unstable run that stopped): they are
    padded with nan and the metrics use the steps that ran. `mask` (axis -> (n,) bool)
    keeps only some samples in the RMSE, correlation and squared-error ratios (disarmed or
    manual stretches of a flight left out); the delay and overshoot see the whole record.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(5) * 0.1
    >>> c = compare(t, {"pitch": np.ones(5)}, {"pitch": np.array([0., .5, 1., 1., 1.])},
    ...             {"pitch": np.array([0., .5, 1., 1., 2.])})
    >>> round(c.metrics["pitch"].rmse, 6)
    0.447214
    """
    time = np.asarray(time, float)
    n = len(time)
    dt = float(time[1] - time[0]) if n > 1 else 1.0
    sims, metrics, reals, sps = {}, {}, {}, {}
    steps = n
    for a in real:
        y = np.full(n, np.nan)
        s = np.asarray(simulated[a], float)[:n]
        y[: len(s)] = s
        steps = min(steps, len(s))
        sims[a] = y
        reals[a] = np.asarray(real[a], float)
        sps[a] = np.asarray(setpoint[a], float)
    for a in real:
        r, s, sp = reals[a][:steps], sims[a][:steps], sps[a][:steps]
        settled = step_reached(sp, r, 0.9, MIN_STEP[a])
        full = steps == n  # a run that stopped early has no whole-record ratio
        keep = np.ones(steps, dtype=bool)
        if mask is not None and a in mask:
            keep = np.asarray(mask[a], bool)[:steps]
        after = keep & (np.arange(steps) >= settled) if settled >= 0 else keep[:0]
        metrics[a] = AxisMetrics(a, rmse(r[keep], s[keep]), correlation(r[keep], s[keep]),
                                 estimate_delay(r, s, dt, max_delay_s),
                                 overshoot(sp, r, MIN_STEP[a]), overshoot(sp, s, MIN_STEP[a]),
                                 int(keep.sum()),
                                 ise_ratio(sp[keep], r[keep], s[keep]) if full else math.inf,
                                 (ise_ratio(sp[after], r[after], s[after]) if settled >= 0
                                  else math.nan) if full else math.inf,
                                 time[settled] if settled >= 0 else math.nan)
    return Comparison(time, sps, reals, sims, metrics, bool(stable) and steps == n, steps,
                      label, tuple(notes))
