"""Whether a run flies: not only "did not diverge", but settles, tracks and has control left.

The kernel stops a run that diverges (an angle or rate beyond its limits). A run it finishes
can still fail, and `verdict` says how, checking the recorded signals after the run:

- ``oscillating``: a sustained or growing oscillation at the end (a limit cycle). The fast
  signal of each axis (its rate, or climb rate, minus what the reference asks of it) is
  taken over the end of the run (`Limits.window_fraction`, at least `Limits.window_s`),
  leaving out `Limits.settle_s` after every step of the reference. Split into four parts,
  it oscillates when the last part's RMS is above `Limits.rate_floor` (per axis), at least
  `Limits.sustained` times the first part's, and the signal crosses its mean at least
  `Limits.crossings` times; ``growing`` when the last part exceeds the first by `Limits.growth`.
- ``not tracking``: at the end the mean tracking error is above `Limits.tracking` (angle, rad;
  altitude, m; rates with ``inner_only``) and above `Limits.tracked` (0.8) of the reference's
  mean magnitude there, e.g. a vehicle that falls, or an axis with no authority; or the
  mixer was saturated for more than `Limits.saturated_fraction` of the run.
- ``diverged``: the kernel stopped the run.

The floors are well above what the bundled vehicles' tuned runs show at the end (below
0.015 rad/s of residual rate with the bench noise) and well below a limit cycle that
matters (Kruk's cascade roll loop with three times the motor lag: 0.4 rad/s).

Examples
--------
>>> import numpy as np
>>> dt = 0.0025
>>> t = np.arange(0, 6, dt)
>>> reference = np.zeros((len(t), 4))
>>> true = np.zeros((len(t), 8))
>>> true[:, 3] = 0.3 * np.sin(2 * np.pi * 2.0 * t)     # roll rate: a 2 Hz limit cycle
>>> v = verdict(true, reference, dt, ("roll",))
>>> v.status, v.ok, v.reasons
('oscillating', False, ('roll: sustained oscillation, 0.21 rad/s RMS at 1.9 Hz',))
>>> true[:, 3] *= np.exp(-t)                            # the same, decaying
>>> verdict(true, reference, dt, ("roll",)).status
'stable'
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rotortune.sim.channels import AXES

STABLE, DIVERGED, OSCILLATING, NOT_TRACKING = "stable", "diverged", "oscillating", \
    "not tracking"


@dataclass(frozen=True)
class Limits:
    """The thresholds of `verdict` (see the module's description)."""

    window_s: float = 1.5
    window_fraction: float = 0.4
    settle_s: float = 0.75
    rate_floor: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.05)  # rad/s, m/s
    sustained: float = 0.5
    growth: float = 1.5
    crossings: int = 3
    tracking: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 2.0)  # rad (or rad/s), m
    tracked: float = 0.8
    saturated_fraction: float = 0.5
    jump: tuple[float, float] = (0.005, 0.05)  # a reference step: rad or m per sample; rates


@dataclass(frozen=True)
class Verdict:
    """A run's verdict: `status` one of stable, diverged, oscillating, not tracking (the
    worst found), and a reason per failed check."""

    status: str
    reasons: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status == STABLE

    def to_dict(self) -> dict:
        return {"status": self.status, "stable": self.ok, "reasons": list(self.reasons)}


def _signals(true: np.ndarray, reference: np.ndarray, dt: float, axis: str,
             inner_only: bool, lim: Limits) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """(fast residual (..., n), tracking error (..., n), reference (n,), reference steps
    (n,) bool) of one axis."""
    k = AXES.index(axis)
    ref = reference[:, 3 if k == 3 else k]
    if k < 3:
        rate = true[..., 3 + k]
        tracked = rate if inner_only else true[..., k]
    else:
        rate = -true[..., 7]  # climb rate, up
        tracked = rate if inner_only else true[..., 6]
    jumps = np.abs(np.diff(ref, prepend=ref[:1])) > lim.jump[1 if inner_only else 0]
    if inner_only:
        wanted = ref  # the rate setpoint itself
    else:
        wanted = np.gradient(ref, dt)
        wanted[jumps | np.roll(jumps, -1)] = 0.0  # np.gradient spreads a step over two samples
    return rate - wanted, ref - tracked, ref, jumps


def _window(n: int, jumps: np.ndarray, dt: float, lim: Limits) -> np.ndarray:
    """Indices of the samples judged: the end of the run, without `settle_s` after a step."""
    keep = np.zeros(n, dtype=bool)
    keep[max(n - max(int(lim.window_s / dt), int(lim.window_fraction * n)), 0):] = True
    w = int(round(lim.settle_s / dt))
    for i in np.flatnonzero(jumps):
        keep[i:i + w] = False
    return np.flatnonzero(keep)


def _axis_checks(true: np.ndarray, reference: np.ndarray, dt: float, axis: str,
                 inner_only: bool, lim: Limits) -> dict:
    """One axis' numbers over the judged window, each (...,): RMS of the residual's first
    and last quarter, mean crossings, mean |tracking error| and its bound; empty when the
    window is too short to judge."""
    resid, err, ref, jumps = _signals(true, reference, dt, axis, inner_only, lim)
    idx = _window(len(ref), jumps, dt, lim)
    if len(idx) < 8:
        return {}
    r = resid[..., idx]
    quarters = np.array_split(np.arange(len(idx)), 4)
    rms = [np.sqrt(np.var(r[..., q], axis=-1)) for q in (quarters[0], quarters[-1])]
    centred = r - r.mean(axis=-1, keepdims=True)
    crossings = np.count_nonzero(np.diff(np.signbit(centred), axis=-1), axis=-1)
    k = AXES.index(axis)
    return {"first": rms[0], "last": rms[1], "crossings": crossings,
            "seconds": len(idx) * dt, "off": np.mean(np.abs(err[..., idx]), axis=-1),
            "bound": max(lim.tracking[k], lim.tracked * float(np.mean(np.abs(ref[idx]))))}


def _oscillating(c: dict, k: int, lim: Limits) -> np.ndarray:
    return ((c["last"] > lim.rate_floor[k]) & (c["last"] >= lim.sustained * c["first"])
            & (c["crossings"] >= lim.crossings))


def failed(true: np.ndarray, reference: np.ndarray, dt: float, axes: Sequence[str], *,
           steps: np.ndarray, saturated_steps: np.ndarray, inner_only: bool = False,
           limits: Limits | None = None, tracking: bool = True) -> np.ndarray:
    """`verdict` over many runs at once, as a bool array: True where a run is not stable.

    ``true`` is (..., n, 8), ``steps`` and ``saturated_steps`` (...,), the reference shared.
    ``tracking=False`` leaves the not-tracking check out: for a run that ends recovering
    from a disturbance, where a slow integrator is a worse score, not a failure.
    """
    lim = limits or Limits()
    n = len(reference)
    bad = np.asarray(steps) < n
    for axis in axes:
        c = _axis_checks(true, reference, dt, axis, inner_only, lim)
        if c:
            bad = bad | _oscillating(c, AXES.index(axis), lim)
            if tracking:
                bad = bad | (c["off"] > c["bound"])
    return bad | (np.asarray(saturated_steps) > lim.saturated_fraction * n)


def verdict(true: np.ndarray, reference: np.ndarray, dt: float, axes: Sequence[str], *,
            steps: int | None = None, saturated_steps: int = 0, inner_only: bool = False,
            limits: Limits | None = None) -> Verdict:
    """The verdict of one run.

    Parameters
    ----------
    true : (n, 8) true channels (`rotortune.sim.channels.CHANNELS`)
    reference : (n, 4) roll, pitch, yaw [rad], altitude [m, up] (or the inner loops'
        setpoints with `inner_only`)
    dt : control period, s
    axes : the axes the run moves (the plant's)
    steps : steps run; fewer than n: the kernel stopped the run (diverged)
    saturated_steps : steps the mixer could not meet the demand
    limits : thresholds (default `Limits()`)
    """
    lim = limits or Limits()
    n = len(reference)
    if steps is not None and steps < n:
        return Verdict(DIVERGED, (f"diverged after {steps * dt:.2f} s of {n * dt:.2f} s",))
    reasons: list[str] = []
    status = STABLE
    for axis in axes:
        k = AXES.index(axis)
        c = _axis_checks(true, reference, dt, axis, inner_only, lim)
        if not c:
            continue
        unit = "m/s" if k == 3 else "rad/s"
        if _oscillating(c, k, lim):
            kind = "growing" if c["last"] > lim.growth * c["first"] else "sustained"
            hz = c["crossings"] / 2.0 / c["seconds"]
            reasons.append(f"{axis}: {kind} oscillation, {c['last']:.2g} {unit} RMS at "
                           f"{hz:.1f} Hz")
            status = OSCILLATING
        if c["off"] > c["bound"]:
            what = unit if inner_only else "m" if k == 3 else "rad"
            reasons.append(f"{axis}: not tracking, mean error {c['off']:.3g} {what} at the end "
                           f"(bound {c['bound']:.3g})")
            status = status if status != STABLE else NOT_TRACKING
    if n and saturated_steps > lim.saturated_fraction * n:
        reasons.append(f"mixer saturated for {100.0 * saturated_steps / n:.0f} % of the run")
        status = status if status != STABLE else NOT_TRACKING
    return Verdict(status, tuple(reasons))


__all__ = ["DIVERGED", "Limits", "NOT_TRACKING", "OSCILLATING", "STABLE", "Verdict", "failed",
           "verdict"]
