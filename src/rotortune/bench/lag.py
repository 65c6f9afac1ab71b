"""First-order motor/ESC lag fitted to a bench step test.

Finds the steps of the ESC signal and fits a first-order response with a small dead time to
the RPM (or thrust) after each; steps up give the rise time constant, steps down the fall.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import least_squares

from rotortune.bench.table import BenchTable
from rotortune.core.errors import InputError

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
        ESC signal (us, or duty) before and after the step.
    y_from, y_to : float
        Fitted response level before and after the step (rpm or N).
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
        Steps skipped and why; assumptions.
    """

    rise_s: float | None
    fall_s: float | None
    dead_s: float
    steps: tuple[StepFit, ...]
    response: str
    sample_rate_hz: float
    notes: tuple[str, ...]


def fit_motor_lag(table: BenchTable, *, signal: str = "auto") -> MotorLag:
    """Fit first-order rise and fall time constants to the steps of a bench step test.

    For every step of the ESC signal (``esc_us``, or ``duty``) the response is fitted, from
    a few samples before the step until the next step, with
    ``y(t) = y1 + (y0 - y1) exp(-max(t - t0 - d, 0) / tau)`` (levels `y0`, `y1`, time
    constant `tau` and dead time `d`). Steps that do not settle before the next one
    (tau over a third of the hold time) or that barely move the response are skipped.

    Parameters
    ----------
    table : BenchTable
        A log with ``time_s``, an ESC signal and ``rpm`` or ``thrust_n``, sampled at
        20 Hz or more.
    signal : {"auto", "rpm", "rpm_optical", "thrust_n"}
        The response to fit; "auto" takes the first present of `RESPONSES`.

    Raises
    ------
    InputError
        No time column, time not increasing, a sample rate below 20 Hz, no ESC signal, no
        response column, no step change, or no step that could be fitted; the message
        names the file.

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
    t, rate = _time(table)
    y, response = _response(table, signal, notes)
    if np.ptp(y) == 0:
        raise InputError(f"{response} is constant ({y[0]:g} on all {len(y)} rows): no step "
                         "in the response, so no lag can be fitted (sensor not connected?)",
                         file=table.path, column=table.headers.get(response, response))
    drive_name = "esc_us" if table.has("esc_us") else "duty" if table.has("duty") else None
    if drive_name is None:
        raise InputError("no ESC signal or duty column: a step test needs the command",
                         file=table.path)
    if table.coaxial:
        notes.append(f"coaxial recording: steps of the upper motor's {drive_name} only")
    u = table.columns[drive_name]
    span = float(np.ptp(u))
    change: np.ndarray | list[int] = (np.flatnonzero(np.abs(np.diff(u)) > 0.02 * span) + 1
                                      if span > 0 else [])
    if len(change) == 0:
        raise InputError(f"no step change: {drive_name} stays at {u[0]:g}; a lag fit needs "
                         "steps of the ESC signal", file=table.path, column=drive_name)
    bounds = np.r_[change, len(t)]
    dt = 1.0 / rate
    fits: list[StepFit] = []
    for i, k in enumerate(change):
        end = bounds[i + 1]
        pre = k - max(k - _PRE_SAMPLES, bounds[i - 1] if i else 0)
        fit = _fit_step(t[k - pre:end], y[k - pre:end], t[k], dt)
        where = f"step at t = {t[k]:.3f} s (line {table.lines[k]})"
        if fit is None:
            notes.append(f"{where}: {end - k} samples before the next step, need "
                         f"{_MIN_FIT_SAMPLES}: skipped")
            continue
        tau, dead, y0, y1, resid = fit
        if tau > (t[end - 1] - t[k]) / 3:
            notes.append(f"{where}: did not settle before the next step (tau {tau:.3g} s): "
                         "skipped")
        elif abs(y1 - y0) < 5 * resid:
            notes.append(f"{where}: response change {abs(y1 - y0):.3g} under 5 times the fit "
                         f"residual {resid:.3g} (noise, or the previous step had not "
                         "settled): skipped")
        else:
            fits.append(StepFit(float(t[k]), "up" if u[k] > u[k - 1] else "down", tau, dead,
                                float(u[k - 1]), float(u[k]), y0, y1))
    if not fits:
        raise InputError(f"none of the {len(change)} steps could be fitted: "
                         + "; ".join(notes[-3:]), file=table.path)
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


def _time(table: BenchTable) -> tuple[np.ndarray, float]:
    if not table.has("time_s"):
        raise InputError("no time column: a step test needs 'Time (s)' (or map time=... "
                         "with --columns)", file=table.path)
    t = table.columns["time_s"]
    dt = np.diff(t)
    if len(t) < 2 or np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1 if len(t) >= 2 else 0
        raise InputError("time does not increase", file=table.path, line=int(table.lines[i]),
                         column="time_s")
    rate = 1.0 / float(np.median(dt))
    if rate < MIN_RATE_HZ:
        raise InputError(f"sample rate {rate:.3g} Hz is below {MIN_RATE_HZ:g} Hz: a motor "
                         "time constant (tens of ms) needs a faster log", file=table.path)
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


def _fit_step(t: np.ndarray, y: np.ndarray, t0: float, dt: float):
    """(tau, dead, y0, y1, residual std) of one step, or None if too few samples."""
    after = t >= t0
    if after.sum() < _MIN_FIT_SAMPLES:
        return None
    y0 = float(np.mean(y[~after])) if (~after).any() else float(y[0])
    y1 = float(np.mean(y[after][-max(2, after.sum() // 4):]))
    hold = float(t[-1] - t0)
    # start at the 63 % crossing
    crossed = np.flatnonzero(np.abs(y[after] - y0) >= 0.63 * abs(y1 - y0))
    tau0 = float(np.clip(t[after][crossed[0]] - t0 if len(crossed) else hold / 5,
                         dt, hold / 2))

    def model(p):
        a, b, tau, dead = p
        return b + (a - b) * np.exp(-np.maximum(t - t0 - dead, 0.0) / tau)

    scale = max(abs(y1 - y0), 1e-12)
    res = least_squares(lambda p: (model(p) - y) / scale, [y0, y1, tau0, 0.0],
                        bounds=([-np.inf, -np.inf, dt / 5, -dt], [np.inf, np.inf, hold, hold / 2]),
                        x_scale=[scale, scale, dt, dt])
    a, b, tau, dead = (float(v) for v in res.x)
    resid = float(np.std(model(res.x) - y))
    return tau, dead, a, b, resid


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None
