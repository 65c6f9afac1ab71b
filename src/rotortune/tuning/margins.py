"""Stability margins of each loop, linearised around hover (python-control).

The plant of an axis is torque -> rate -> angle (1 / (I s), then 1 / s), of the vertical
thrust -> climb rate -> altitude (1 / (m s), then 1 / s), with the motors' first-order lag,
held over each control period (zero-order hold). The controllers are the kernel's discrete
ones: P + forward-Euler I + D on the measurement through a first-order filter, the gyro
low-pass in the feedback (second-order for the PX4 and ArduPilot structures, as they run it)
and an optional one-sample compute delay. Margins of the inner loop
are taken with the loop broken at the plant input, those of the outer loop at the inner
loop's setpoint with the inner loop closed.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.signal import BadCoefficients

import control as ct
from rotortune.control.layout import (
    F0,
    F_FLTE,
    F_STRUCTURE,
    G_CUTOFF,
    G_D,
    G_I,
    G_MID,
    G_OUTER,
    G_P,
    LOOPS,
    N_GAIN,
    STRUCTURE_IDS,
)
from rotortune.dynamics.kernel import butterworth2

REQUIRED_GM_DB = 6.0
REQUIRED_PM_DEG = 45.0


@dataclass(frozen=True)
class Margins:
    """Gain margin (dB), phase margin (deg), delay margin (s) and crossover (Hz) of a loop."""

    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_s: float
    crossover_hz: float

    @property
    def ok(self) -> bool:
        """GM >= 6 dB and PM >= 45 deg (the defaults a cautious first flight wants)."""
        return self.gain_margin_db >= REQUIRED_GM_DB and self.phase_margin_deg >= REQUIRED_PM_DEG

    def to_dict(self) -> dict:
        f = lambda v: None if not np.isfinite(v) else float(v)  # noqa: E731
        return {"gain_margin_db": f(self.gain_margin_db),
                "phase_margin_deg": f(self.phase_margin_deg),
                "delay_margin_s": f(self.delay_margin_s), "crossover_hz": f(self.crossover_hz),
                "ok": bool(self.ok)}


def _cancel(num: np.ndarray, den: np.ndarray, tol: float = 1e-6):
    """Remove pole-zero pairs that coincide (left by state-space interconnection)."""
    num = np.trim_zeros(num, "f")
    if len(num) == 0:
        return np.zeros(1), den
    zeros, poles = list(np.roots(num)), list(np.roots(den))
    for zr in list(zeros):
        d = [abs(zr - pr) for pr in poles]
        if d and min(d) < tol * max(1.0, abs(zr)):
            poles.pop(int(np.argmin(d)))
            zeros.remove(zr)
    return np.atleast_1d(num[0] * np.real(np.poly(zeros))), np.atleast_1d(np.real(np.poly(poles)))


def _stable(num: np.ndarray, den: np.ndarray, k: float) -> bool:
    """Closed loop 1 + k L = 0 has every root inside the unit circle."""
    n = len(den)
    poly = den + k * np.r_[np.zeros(n - len(num)), num]
    return bool(np.all(np.abs(np.roots(poly)) < 1.0))


def _margins(loop) -> Margins:
    """Margins of a discrete SISO loop gain, from its frequency response up to Nyquist.

    Gain margin at the phase crossovers (Nyquist included, where a discrete loop's phase
    often reaches -180 deg and python-control's search stops short), the smallest gain
    increase that makes the loop unstable; phase margin at the first gain crossover; delay
    margin = phase margin / crossover frequency. A loop whose closed loop is unstable as it
    is gets -inf dB.
    """
    dt = loop.dt
    num = np.atleast_1d(np.squeeze(loop.num[0][0]))
    den = np.atleast_1d(np.squeeze(loop.den[0][0]))
    num, den = _cancel(num / den[0], den / den[0])
    if not _stable(num, den, 1.0):
        return Margins(-np.inf, -np.inf, 0.0, 0.0)
    w = np.r_[np.logspace(-3, np.log10(np.pi / dt), 4000)[:-1], np.pi / dt]
    with np.errstate(all="ignore"):
        h = np.polyval(num, np.exp(1j * w * dt)) / np.polyval(den, np.exp(1j * w * dt))
    mag = np.abs(h)
    gm = np.inf
    im = h.imag
    for i in np.flatnonzero(np.sign(im[:-1]) != np.sign(im[1:])):
        f = im[i] / (im[i] - im[i + 1])
        re = h.real[i] + f * (h.real[i + 1] - h.real[i])
        if re < 0 and -re < 1:
            gm = min(gm, -1 / re)
    if abs(im[-1]) < 1e-12 * max(1.0, mag[-1]) and h.real[-1] < 0 and -h.real[-1] < 1:
        gm = min(gm, -1 / h.real[-1])
    gm_db = 20 * np.log10(gm) if np.isfinite(gm) else np.inf
    cross = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    if len(cross) == 0:
        return Margins(float(gm_db), np.inf, np.inf, 0.0)
    i = cross[0]
    f = np.log(mag[i]) / (np.log(mag[i]) - np.log(mag[i + 1]))
    wc = float(np.exp(np.log(w[i]) + f * (np.log(w[i + 1]) - np.log(w[i]))))
    with np.errstate(all="ignore"):
        hc = np.polyval(num, np.exp(1j * wc * dt)) / np.polyval(den, np.exp(1j * wc * dt))
    pm = (np.rad2deg(np.angle(hc)) + 180.0) % 360.0
    pm = pm - 360.0 if pm > 180.0 else pm
    return Margins(float(gm_db), float(pm), float(np.deg2rad(pm) / wc), wc / (2 * np.pi))


def plant(inertia: float, dt: float, lag_s: float | None):
    """Discrete state space u -> (rate, angle) of a 1/(inertia s²) axis with motor lag."""
    if lag_s:
        a = [[0, 1, 0], [0, 0, 1 / inertia], [0, 0, -1 / lag_s]]
        b = [[0], [0], [1 / lag_s]]
    else:
        a, b = [[0, 1], [0, 0]], [[0], [1 / inertia]]
    n = len(a)
    c = np.eye(n)[[1, 0]]  # outputs: rate, angle
    return ct.c2d(ct.ss(a, b, c, np.zeros((2, 1))), dt, "zoh")


def controller(p, i, d, cutoff_hz, dt):
    """(PI part on the error, D part on the measurement) of the kernel's PID."""
    z = ct.tf([1, 0], [1], dt)
    c_pi = p + i * dt * z / (z - 1) if i > 0 else ct.tf([p], [1], dt)
    alpha = dt / (dt + 1 / (2 * np.pi * cutoff_hz)) if cutoff_hz else 1.0
    c_d = d * alpha * (z - 1) / (dt * (z - (1 - alpha))) if d > 0 else ct.tf([0.0], [1], dt)
    return c_pi, c_d


def _io(tf, inputs, outputs):
    s = ct.tf2ss(tf)
    return ct.ss(s.A, s.B, s.C, s.D, tf.dt, inputs=inputs, outputs=outputs)


def loop_margins(*args, **kwargs):
    """(inner, outer) margins of one loop of a gains vector; see `_loop_margins`.

    Near-zero gains (a D of 1e-17, say) give badly scaled polynomials; scipy's warning about
    them is expected here and the margins are computed on the cleaned polynomials anyway.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BadCoefficients)
        return _loop_margins(*args, **kwargs)


def _loop_margins(scale: float, gains: np.ndarray, loop: str, *, dt: float,
                 lag_s: float | None = None, gyro_cutoff_hz: float | None = None,
                 compute_delay: bool = False, which: str = "both"):
    """(inner, outer) margins of one loop of a gains vector.

    Parameters
    ----------
    scale : the axis' inertia (kg·m²) or, for ``vertical``, the mass (kg), as the loop's
        output sees them (divided by what one unit of output does)
    gains : (N_GAINS,) gains vector; loop : roll, pitch, yaw or vertical
    dt : control period; lag_s : motor time constant; gyro_cutoff_hz : feedback low-pass
    which : "both" (a tuple), "inner" or "outer" (one `Margins`)

    Examples
    --------
    Kruk's roll loops (angle P 5, rate PID 4 / 2 / 0.08) at 400 Hz, motor lag 0.06 s:

    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> from rotortune.dynamics.compile import gains_vector
    >>> kruk = load_vehicle("kruk")
    >>> g = gains_vector(kruk.spec.controller)
    >>> i_xx = float(kruk.inertia[0, 0])
    >>> inner, outer = loop_margins(i_xx, g, "roll", dt=1 / 400, lag_s=0.06)
    >>> {k: round(v, 2) for k, v in inner.to_dict().items() if k != "ok"}
    {'gain_margin_db': 41.64, 'phase_margin_deg': 65.37, 'delay_margin_s': 0.1,
     'crossover_hz': 1.76}
    >>> round(outer.gain_margin_db, 2), round(outer.phase_margin_deg, 2), inner.ok, outer.ok
    (11.75, 59.44, True, True)

    Twenty times the rate P: a faster loop, too little phase margin.

    >>> fast = g.copy()
    >>> fast[G_P] *= 20
    >>> m = loop_margins(i_xx, fast, "roll", dt=1 / 400, lag_s=0.06, which="inner")
    >>> round(m.phase_margin_deg, 2), round(m.crossover_hz, 2), m.ok
    (12.7, 10.4, False)
    """
    if loop == "vertical" and gains[F0 + F_STRUCTURE] == STRUCTURE_IDS["ardupilot"]:
        return _ardupilot_vertical(scale, gains, dt=dt, lag_s=lag_s,
                                   compute_delay=compute_delay, which=which)
    base = LOOPS.index(loop) * N_GAIN
    g = gains[base:base + N_GAIN]
    p = plant(scale, dt, lag_s)
    c_pi, c_d = controller(g[G_P], g[G_I], g[G_D], g[G_CUTOFF], dt)
    z = ct.tf([1, 0], [1], dt)
    feedback = ct.tf([1], [1], dt)
    if gyro_cutoff_hz and loop != "vertical":
        if gains[F0 + F_STRUCTURE] != STRUCTURE_IDS["cascade"]:  # the firmwares' biquad
            c = np.zeros(5)
            butterworth2(dt, gyro_cutoff_hz, c)
            feedback = ct.tf(c[:3], [1.0, c[3], c[4]], dt)
        else:
            a = dt / (dt + 1 / (2 * np.pi * gyro_cutoff_hz))
            feedback = a * z / (z - (1 - a))
    if compute_delay:
        feedback = feedback / z
    if lag_s:  # the rate alone (no angle state: no pole-zero pair at z = 1 to cancel)
        rate_only = ct.ss([[0, 1 / scale], [0, -1 / lag_s]], [[0], [1 / lag_s]], [[1, 0]], 0)
    else:
        rate_only = ct.ss([[0]], [[1 / scale]], [[1]], 0)
    g_rate = ct.ss2tf(ct.c2d(rate_only, dt, "zoh"))
    inner = (c_pi + c_d) * feedback * g_rate
    if which == "inner":
        return _margins(inner)
    # inner loop closed with one integrator: u = C_pi (r - F rate) - C_d F rate -> angle
    blocks = [ct.ss(p.A, p.B, p.C, p.D, dt, inputs="u", outputs=["rate", "angle"]),
              _io(feedback, "rate", "rate_f"), _io(c_pi, "e", "u_pi"), _io(c_d, "rate_f", "u_d"),
              ct.summing_junction(inputs=["r", "-rate_f"], output="e", dt=dt),
              ct.summing_junction(inputs=["u_pi", "-u_d"], output="u", dt=dt)]
    closed = ct.interconnect(blocks, inputs="r", outputs="angle", dt=dt)
    outer = ct.ss2tf(closed) * g[G_OUTER]
    if compute_delay:
        outer = outer / z
    if which == "outer":
        return _margins(outer)
    return _margins(inner), _margins(outer)


def _lowpass(dt, cutoff_hz):
    """The kernel's first-order filter y += alpha (x - y) as a transfer function."""
    z = ct.tf([1, 0], [1], dt)
    if not cutoff_hz:
        return ct.tf([1], [1], dt)
    a = dt / (dt + 1 / (2 * np.pi * cutoff_hz))
    return a * z / (z - (1 - a))


def _ardupilot_vertical(scale, gains, *, dt, lag_s, compute_delay, which):
    """ArduPilot's vertical loops (AC_PosControl): altitude P -> climb rate, velocity P ->
    acceleration target, the acceleration PID (error filter FLTE, D on the error through
    FLTD) on the measured acceleration -> throttle; `scale` is the mass per unit of
    throttle's thrust (kg per N/throttle), the motors first-order. Inner margins with the
    loop broken at the throttle, outer at the climb-rate target."""
    b = LOOPS.index("vertical") * N_GAIN
    g = gains[b:b + N_GAIN]
    # outputs: the acceleration the controller measures (that of the period before, as the
    # kernel's accelerometer), climb rate, altitude
    if lag_s:  # states: altitude, climb rate, lagged throttle
        a = [[0, 1, 0], [0, 0, 1 / scale], [0, 0, -1 / lag_s]]
        bb = [[0], [0], [1 / lag_s]]
        c = [[0, 0, 1 / scale], [0, 1, 0], [1, 0, 0]]
        p = ct.c2d(ct.ss(a, bb, c, np.zeros((3, 1))), dt, "zoh")
    else:  # states: altitude, climb rate, last period's throttle
        a = [[1, dt, 0], [0, 1, 0], [0, 0, 0]]
        bb = [[dt * dt / (2 * scale)], [dt / scale], [1]]
        c = [[0, 0, 1 / scale], [0, 1, 0], [1, 0, 0]]
        p = ct.ss(a, bb, c, np.zeros((3, 1)), dt)
    z = ct.tf([1, 0], [1], dt)
    pid = ct.tf([g[G_P]], [1], dt)
    if g[G_I] > 0:
        pid = pid + g[G_I] * dt * z / (z - 1)
    if g[G_D] > 0:
        pid = pid + g[G_D] * _lowpass(dt, g[G_CUTOFF]) * (z - 1) / (dt * z)
    c_acc = _lowpass(dt, gains[F0 + F_FLTE + 3]) * pid  # on the filtered error
    delay = 1 / z if compute_delay else ct.tf([1], [1], dt)
    # what the acceleration PID's error sees of the throttle, VELZ_P v + a, on the states
    # without the altitude (its integrator is outside this loop)
    keep = slice(1, None)
    feedback = ct.ss(p.A[keep, keep], p.B[keep], g[G_MID] * p.C[1, keep] + p.C[0, keep],
                     g[G_MID] * p.D[1] + p.D[0], dt)
    inner = c_acc * delay * ct.ss2tf(feedback)
    if which == "inner":
        return _margins(inner)
    # u = C (VELZ_P (v_t - v) - a): from the climb-rate target to the altitude
    blocks = [ct.ss(p.A, p.B, p.C, p.D, dt, inputs="u", outputs=["acc", "vel", "alt"]),
              _io(c_acc * delay, "e", "u"),
              _io(ct.tf([g[G_MID]], [1], dt), "verr", "acc_t"),
              ct.summing_junction(inputs=["r", "-vel"], output="verr", dt=dt),
              ct.summing_junction(inputs=["acc_t", "-acc"], output="e", dt=dt)]
    closed = ct.interconnect(blocks, inputs="r", outputs="alt", dt=dt)
    outer = ct.ss2tf(closed) * g[G_OUTER] * delay
    if which == "outer":
        return _margins(outer)
    return _margins(inner), _margins(outer)
