"""First-order motor/ESC lag fitted to a bench step test.

Finds the steps of the ESC signal (or takes their times from the user, for a load-cell
recording without the command) and fits a first-order response with a dead time to the RPM
(or thrust) after each; steps up give the rise time constant, steps down the fall.
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.optimize import least_squares

from rotortune.bench.table import BenchTable, ColumnMap, read_bench_file
from rotortune.core.errors import InputError
from rotortune.core.text_table import decode_table, split_table
from rotortune.core.units import factor_to_si

MIN_RATE_HZ = 20.0
#: response columns in order of preference for ``signal="auto"``
RESPONSES = ("rpm", "rpm_optical", "thrust_n")
_MIN_FIT_SAMPLES = 8  # samples after a step needed to fit it
_PRE_SAMPLES = 5  # samples before a step kept in the fit, to anchor the start level


@dataclass(frozen=True)
class StepFit:
    """The first-order fit of one step.

    Attributes
    ----------
    t0_s : float
        Time of the first sample with the new ESC signal.
    direction : {"up", "down"}
        Direction of the ESC signal step.
    tau_s : float
        Time constant: 63 % of the change is reached `tau_s` after the dead time.
    dead_s : float
        Delay from `t0_s` until the response starts; down to minus one sample period,
        because the command changed somewhere in the sample interval before `t0_s`.
    signal_from, signal_to : float
        ESC signal (us, or duty) before and after the step; NaN where the step time was
        given (``step_at_s``) and the recording has no command.
    y_from, y_to : float
        Fitted response level before and after the step (rpm or N; a one-column reading of
        unknown unit: the file's unit; inverted where the reading was).
    """

    t0_s: float
    direction: Literal["up", "down"]
    tau_s: float
    dead_s: float
    signal_from: float
    signal_to: float
    y_from: float
    y_to: float


@dataclass(frozen=True)
class MotorLag:
    """Motor/ESC lag from a step test.

    Attributes
    ----------
    rise_s, fall_s : float or None
        Median time constant (not a 10-90 % rise time, which is 2.2 times longer) over the
        steps up and the steps down; None where the test has no fitted step that way.
    dead_s : float
        Median dead time over all fitted steps.
    steps : tuple of StepFit
        Every fitted step, in time order.
    response : str
        The column fitted: ``rpm``, ``rpm_optical`` or ``thrust_n``.
    sample_rate_hz : float
        Median sample rate of the log.
    notes : tuple of str
        Steps skipped and why; assumptions; parameters that ended on a bound.
    """

    rise_s: float | None
    fall_s: float | None
    dead_s: float
    steps: tuple[StepFit, ...]
    response: str
    sample_rate_hz: float
    notes: tuple[str, ...]

    def to_dict(self) -> dict:
        """Every fitted step as JSON-able numbers (NaN signals as None)."""
        num = lambda v: None if v != v else float(v)  # noqa: E731
        return {"rise_s": self.rise_s, "fall_s": self.fall_s, "dead_s": self.dead_s,
                "response": self.response, "sample_rate_hz": self.sample_rate_hz,
                "step_fits": [{"t0_s": f.t0_s, "direction": f.direction, "tau_s": f.tau_s,
                               "dead_s": f.dead_s, "signal_from": num(f.signal_from),
                               "signal_to": num(f.signal_to), "y_from": f.y_from,
                               "y_to": f.y_to} for f in self.steps],
                "notes": list(self.notes)}


def fit_motor_lag(table: BenchTable, *, signal: str = "auto",
                  step_at_s: Sequence[float] | None = None, invert: bool = False,
                  rate_hz: float | None = None) -> MotorLag:
    """Fit first-order rise and fall time constants and a dead time to a bench step test.

    For every step of the ESC signal (``esc_us``, or ``duty``), or at every time of
    `step_at_s`, the response is fitted, from before the step until the next step, with
    ``y(t) = y1 + (y0 - y1) exp(-max(t - t0 - d, 0) / tau)`` (levels `y0`, `y1`, time
    constant `tau` and dead time `d`, all four together: a coarse grid over `tau` and `d`
    with the levels solved linearly, then least squares from its best point). Steps that do
    not settle before the next one (tau over a third of the hold time) or that barely move
    the response are skipped.

    Parameters
    ----------
    table : BenchTable
        A log with ``time_s`` (or a fixed `rate_hz`), an ESC signal (or `step_at_s`) and
        ``rpm`` or ``thrust_n``, sampled at 20 Hz or more.
    signal : {"auto", "rpm", "rpm_optical", "thrust_n"}
        The response to fit; "auto" takes the first present of `RESPONSES`.
    step_at_s : sequence of float, optional
        Times (s) of the command steps, for a recording without the command (a load cell
        read at a fixed rate): ``t0`` is the given time, the dead time is counted from it
        (at least 0) and a step's direction is the direction of the response.
    invert : bool
        The reading falls as thrust rises (a load cell in compression, a pusher): fit its
        negative.
    rate_hz : float, optional
        Sample rate of a recording without a time column: sample ``k`` is at ``k / rate_hz``.

    Raises
    ------
    InputError
        No time column (and no `rate_hz`), a sample rate below 20 Hz, a time base that runs
        backwards or repeats (checked after the rate, with its line), no ESC signal and no
        `step_at_s`, a step time outside the recording, no response column, no step change,
        or no step that could be fitted; the message names the file.

    Examples
    --------
    The bundled lag test of Kruk was made with rise 0.06 s and fall 0.09 s:

    >>> from rotortune.bench.table import read_bench_file
    >>> from rotortune.pipeline.reference import reference_folder
    >>> lag = fit_motor_lag(read_bench_file(reference_folder("kruk") / "bench" / "lag.csv"))
    >>> lag.response, len(lag.steps), round(lag.sample_rate_hz)
    ('rpm', 4, 200)
    >>> round(lag.rise_s, 3), round(lag.fall_s, 3)
    (0.06, 0.09)
    >>> s = lag.steps[0]
    >>> s.direction, s.signal_from, s.signal_to, round(s.y_to)
    ('up', 1200.0, 1700.0, 6567)
    """
    notes: list[str] = []
    t, rate = _time(table, rate_hz, notes)
    y, response = _response(table, signal, notes)
    if invert:
        y = -y
        notes.append("reading inverted (--invert): a falling reading is a rising thrust; "
                     "the fitted levels are of the inverted reading")
    if np.ptp(y) == 0:
        raise InputError(f"{response} is constant ({y[0]:g} on all {len(y)} rows): no step "
                         "in the response, so no lag can be fitted (sensor not connected?)",
                         file=table.path, column=table.headers.get(response, response))
    dt = 1.0 / rate
    u = np.full(len(t), np.nan)  # the command, where the steps are the command's
    if step_at_s is not None:
        change, t_cmd = _given_steps(table, t, step_at_s, notes)
        pre_all = True
    else:
        change, u = _command_steps(table, notes)
        t_cmd = t[change]
        pre_all = False
    bounds = np.r_[change, len(t)]
    fits: list[StepFit] = []
    on_bound = []
    for i, k in enumerate(change):
        end = bounds[i + 1]
        first = bounds[i - 1] if i else 0
        if pre_all:  # the level before: the start, or the later half of the previous hold
            pre = k - first if i == 0 else (k - first) // 2
        else:
            pre = k - max(k - _PRE_SAMPLES, first)
        fit = _fit_step(t[k - pre:end], y[k - pre:end], float(t_cmd[i]), dt,
                        dead_min=0.0 if step_at_s is not None else -dt)
        where = f"step at t = {t_cmd[i]:.3f} s (line {table.lines[k]})"
        if fit is None:
            notes.append(f"{where}: {end - k} samples before the next step, need "
                         f"{_MIN_FIT_SAMPLES}: skipped")
            continue
        tau, dead, y0, y1, resid, bound = fit
        if tau > (t[end - 1] - t_cmd[i]) / 3:
            notes.append(f"{where}: did not settle before the next step (tau {tau:.3g} s): "
                         "skipped")
        elif abs(y1 - y0) < 5 * resid:
            notes.append(f"{where}: response change {abs(y1 - y0):.3g} under 5 times the fit "
                         f"residual {resid:.3g} (noise, or the previous step had not "
                         "settled): skipped")
        else:
            if step_at_s is not None:
                direction: Literal["up", "down"] = "up" if y1 > y0 else "down"
                s_from = s_to = float("nan")
            else:
                direction = "up" if u[k] > u[k - 1] else "down"
                s_from, s_to = float(u[k - 1]), float(u[k])
            fits.append(StepFit(float(t_cmd[i]), direction, tau, dead, s_from, s_to, y0, y1))
            on_bound += [f"{where}: {b}" for b in bound]
    if not fits:
        raise InputError(f"none of the {len(change)} steps could be fitted: "
                         + "; ".join(notes[-3:]), file=table.path)
    notes += on_bound
    rise, fall = (_median([f.tau_s for f in fits if f.direction == d]) for d in ("up", "down"))
    if rise is None:
        notes.append("no fitted step up: rise_s is not known")
    if fall is None:
        notes.append("no fitted step down: fall_s is not known")
    if response == "thrust_n":
        notes.append("fitted to thrust: thrust grows as rpm², so its time constant matches "
                     "the motor's only for small steps")
    return MotorLag(rise, fall, float(np.median([f.dead_s for f in fits])), tuple(fits),
                    response, rate, tuple(notes))


def read_step_file(path: str | Path, columns: ColumnMap | None = None) -> BenchTable:
    """Read a step test: a Tyto/RCbenchmark export, a table through `columns`, or a
    one-column recording (a load cell read at a fixed rate, headerless or under a one-column
    header such as ``Load cell (g)``).

    A one-column recording becomes the ``thrust_n`` column: in N when its header names a
    force unit, else in the file's own unit (noted; the time constants and the dead time do
    not depend on it). It has no time: give the sample rate to `fit_motor_lag`.
    """
    path = Path(path)
    if columns is not None:
        return read_bench_file(path, columns, require=(), min_columns=1)
    notes: list[str] = []
    text = decode_table(path, notes, "a step test")
    header_line, header, rows, _ = split_table(path, text, None, notes, min_columns=1)
    # one field on every row: a one-column recording (its header may have spaces, which a
    # whitespace table splits)
    if not rows or max(len([f for f in r if f.strip()]) for _, r in rows) > 1:
        return read_bench_file(path, None, require=())
    values, lines = [], []
    for line, fields in rows:
        cell = fields[0].strip() if fields else ""
        if not cell:
            continue
        try:
            values.append(float(cell))
        except ValueError:
            raise InputError(f"'{cell}' is not a number", file=path, line=line,
                             column=" ".join(header) if header else "column 1") from None
        lines.append(line)
    arr = np.asarray(values, dtype=float)
    if len(arr) < 2 or not np.all(np.isfinite(arr)):
        raise InputError("a one-column step recording needs two or more finite readings",
                         file=path)
    name = " ".join(header) if header else "column 1"
    m = re.match(r"^.*\((?P<unit>[^()]*)\)\s*$", name)
    factor = None
    if m:
        try:
            factor = factor_to_si("force", m["unit"])
        except KeyError:
            factor = None
    if factor is None:
        factor = 1.0
        notes.append(f"one-column recording '{name}': taken as the thrust reading, in the "
                     "file's unit (no force unit in a header): its levels are in that unit; "
                     "the time constants and the dead time do not depend on it")
    else:
        notes.append(f"one-column recording '{name}': the thrust reading, x{factor:.6g} -> N")
    return BenchTable(str(path), {"thrust_n": arr * factor}, np.asarray(lines, dtype=int),
                      notes, {"thrust_n": name}, header_line if header else 1)


def _command_steps(table: BenchTable, notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(first row of each step, the command) from the ESC signal or duty column."""
    drive_name = "esc_us" if table.has("esc_us") else "duty" if table.has("duty") else None
    if drive_name is None:
        raise InputError("no ESC signal or duty column: a step test needs the command, or "
                         "the time of each step (--step-at)", file=table.path)
    if table.coaxial:
        notes.append(f"coaxial recording: steps of the upper motor's {drive_name} only")
    u = table.columns[drive_name]
    span = float(np.ptp(u))
    change = (np.flatnonzero(np.abs(np.diff(u)) > 0.02 * span) + 1 if span > 0
              else np.array([], dtype=int))
    if len(change) == 0:
        raise InputError(f"no step change: {drive_name} stays at {u[0]:g}; a lag fit needs "
                         "steps of the ESC signal", file=table.path, column=drive_name)
    return change, u


def _given_steps(table: BenchTable, t: np.ndarray, step_at_s: Sequence[float],
                 notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(first row at or after each given step time, the times) for ``--step-at``."""
    times = np.asarray(list(step_at_s), dtype=float)
    if len(times) == 0 or not np.all(np.isfinite(times)):
        raise InputError("expected one or more step times in seconds", parameter="step_at_s")
    if np.any(np.diff(times) <= 0):
        raise InputError("step times must increase", parameter="step_at_s")
    for T in times:
        if not t[1] <= T <= t[-1] - _MIN_FIT_SAMPLES * (t[-1] - t[0]) / max(len(t) - 1, 1):
            raise InputError(f"step at {T:g} s is outside the recording ({t[0]:g} to "
                             f"{t[-1]:g} s, with samples before and {_MIN_FIT_SAMPLES} after "
                             "it)", file=table.path, parameter="step_at_s")
    change = np.searchsorted(t, times, side="left")
    if any(table.has(c) for c in ("esc_us", "duty")):
        notes.append("steps at the given times (--step-at); the command column is not used")
    else:
        notes.append("no command column: steps at the given times (--step-at), each step's "
                     "direction from its response (thrust rising: up)")
    return change, times


def _time(table: BenchTable, rate_hz: float | None,
          notes: list[str]) -> tuple[np.ndarray, float]:
    """The time of every row and the median sample rate; the rate is checked before the
    order, so a wrong time unit reads as a rate and a restarted clock as running back."""
    if rate_hz is not None:
        if table.has("time_s"):
            raise InputError(f"a sample rate ({rate_hz:g} Hz) was given but the file has a "
                             "time column: give one or the other", file=table.path,
                             parameter="rate_hz")
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise InputError(f"{rate_hz:g}: the sample rate must be positive (Hz)",
                             parameter="rate_hz")
        notes.append(f"no time column: sample k at k / {rate_hz:g} Hz (--rate-hz)")
        t = np.arange(len(table), dtype=float) / rate_hz
        rate = float(rate_hz)
    else:
        if not table.has("time_s"):
            raise InputError("no time column: a step test needs 'Time (s)' (or map "
                             "time=... with --columns), or the sample rate of a recording "
                             "at a fixed rate (--rate-hz)", file=table.path)
        t = table.columns["time_s"]
        if len(t) < 2:
            raise InputError("one sample: a step test needs a recording", file=table.path)
        step = float(np.median(np.diff(t)))
        rate = 1.0 / step if step > 0 else np.inf
    if rate < MIN_RATE_HZ:
        raise InputError(f"sample rate {rate:.3g} Hz is below {MIN_RATE_HZ:g} Hz: a motor "
                         "time constant (tens of ms) needs a faster log", file=table.path)
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        col = table.headers.get("time_s", "time_s")
        if dt[i - 1] < 0:
            msg = (f"time runs backwards: {t[i]:g} s after {t[i - 1]:g} s on line "
                   f"{table.lines[i - 1]} (a restarted clock, or rows out of order; split "
                   "the recording where it restarts)")
        else:
            msg = (f"time does not increase: {t[i]:g} s repeats line {table.lines[i - 1]} "
                   "(duplicated rows, or a clock too coarse for the rate)")
        raise InputError(msg, file=table.path, line=int(table.lines[i]), column=col)
    return t, rate


def _response(table: BenchTable, signal: str, notes: list[str]) -> tuple[np.ndarray, str]:
    if signal == "auto":
        found = next((c for c in RESPONSES if table.has(c)), None)
        if found is None:
            raise InputError("no response column: expected motor speed (rpm) or thrust",
                             file=table.path)
        return table.columns[found], found
    if signal not in RESPONSES:
        raise InputError(f"unknown response '{signal}' (expected auto, "
                         f"{', '.join(RESPONSES)})", field="signal")
    if not table.has(signal):
        raise InputError(f"no '{signal}' column to fit", file=table.path)
    return table.columns[signal], signal


def _fit_step(t: np.ndarray, y: np.ndarray, t0: float, dt: float, *, dead_min: float):
    """(tau, dead, y0, y1, residual std, bounds hit) of one step, or None if too few samples.

    A grid over (tau, dead), levels by linear least squares at each point, picks the start
    of a bounded least-squares fit of all four; the model is not smooth in the dead time, so
    a start near the optimum keeps it from stopping at a kink.
    """
    after = t >= t0
    if after.sum() < _MIN_FIT_SAMPLES:
        return None
    hold = float(t[-1] - t0)
    tau_lo, tau_hi, dead_hi = dt / 5, hold, hold / 2
    taus = np.geomspace(tau_lo, tau_hi / 3, 40)
    deads = np.linspace(dead_min, dead_hi, 61)
    every = max(1, len(t) // 2000)  # the grid on at most ~2000 samples (memory)
    tg, yg = t[::every], y[::every]
    e = np.exp(-np.maximum(tg[None, None, :] - t0 - deads[None, :, None], 0.0)
               / taus[:, None, None])  # y = b + (a - b) e: linear in (a, b) per point
    e_mean, y_mean = e.mean(axis=2), float(yg.mean())
    var = (e * e).mean(axis=2) - e_mean ** 2
    cov = (e * yg).mean(axis=2) - e_mean * y_mean
    slope = np.where(var > 1e-15, cov / np.maximum(var, 1e-15), 0.0)  # a - b
    sse = ((yg * yg).mean() - y_mean ** 2) - slope * cov
    i, j = np.unravel_index(int(np.argmin(sse)), sse.shape)
    b0 = y_mean - slope[i, j] * e_mean[i, j]
    start = [b0 + slope[i, j], b0, float(taus[i]), float(deads[j])]

    def model(p):
        a, b, tau, dead = p
        return b + (a - b) * np.exp(-np.maximum(t - t0 - dead, 0.0) / tau)

    scale = max(abs(slope[i, j]), float(np.ptp(y)) * 1e-3, 1e-12)
    lower = [-np.inf, -np.inf, tau_lo, dead_min]
    upper = [np.inf, np.inf, tau_hi, dead_hi]
    start = list(np.clip(start, np.array(lower) + 0.0, upper))
    res = least_squares(lambda p: (model(p) - y) / scale, start, bounds=(lower, upper),
                        x_scale=[scale, scale, dt, dt])
    a, b, tau, dead = (float(v) for v in res.x)
    resid = float(np.std(model(res.x) - y))
    hit = []
    if dead <= dead_min + 1e-3 * dt and dead_min >= 0:
        hit.append("dead time on its lower bound 0 (the response moved at or before the given "
                   "step time: check --step-at)")
    if dead >= dead_hi - 1e-3 * dt:
        hit.append(f"dead time on its upper bound {dead_hi:.3g} s (half the hold)")
    if tau <= tau_lo * (1 + 1e-3):
        hit.append(f"time constant on its lower bound {tau_lo:.3g} s (a fifth of a sample: "
                   "faster than the log can show)")
    return tau, dead, a, b, resid, hit


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None
