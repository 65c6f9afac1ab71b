"""Figures of simulation runs and of the airframe: tracking with squared error below, geometry.

Colours are fixed across rotortune (`COLOURS`, `STYLES`; every figure takes them from here):
setpoint black dashed, real (measured on hardware: a stand or flight recording) blue,
simulated orange, the noisy sensor signal a simulated controller saw light grey. Angles are
drawn in degrees, every axis label carries its unit.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._files import write_figure_atomic  # noqa: E402

COLOURS = {"setpoint": "black", "real": "tab:blue", "measured": "tab:blue",
           "simulated": "tab:orange", "sensed": "0.6"}
STYLES = {  # matplotlib keyword arguments of each kind of line
    "setpoint": {"color": COLOURS["setpoint"], "ls": "--", "lw": 1.2, "label": "setpoint"},
    "real": {"color": COLOURS["real"], "lw": 1.3, "label": "real (measured)"},
    "simulated": {"color": COLOURS["simulated"], "lw": 1.5, "label": "simulated"},
    "sensed": {"color": COLOURS["sensed"], "lw": 0.7, "label": "simulated sensor (with noise)"},
}


def trajectory_figure(tr, path: str | Path | None = None, axes: Sequence[str] | None = None):
    """Draw a `Trajectory`: per axis, setpoint and response, and the squared error below.

    Returns the matplotlib figure; with `path`, also saves it (PNG, atomically) and closes it.
    """
    from .sim import CHANNELS, _response_columns

    axes = list(axes or tr.axes())
    fig, grid = plt.subplots(2, len(axes), figsize=(4.8 * len(axes), 5.6), squeeze=False,
                             sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
    inner = getattr(tr, "inner_only", False)
    for j, axis in enumerate(axes):
        scale, unit = (1.0, "m") if axis == "vertical" else (180 / np.pi, "deg")
        if inner:
            unit = "m/s" if axis == "vertical" else "deg/s"
        ref, true = tr.response(axis)
        _, channel, sign = _response_columns(axis, inner)
        meas = sign * tr.measured[CHANNELS[channel]]
        top, bottom = grid[0, j], grid[1, j]
        top.plot(tr.time, meas * scale, **STYLES["sensed"])
        top.plot(tr.time, true * scale, **STYLES["simulated"])
        top.plot(tr.time, ref * scale, **STYLES["setpoint"])
        top.set_ylabel(f"{axis}{' rate' if inner else ''} [{unit}]")
        top.set_title(axis, fontsize=10)
        top.grid(alpha=0.3)
        err = ((ref - true) * scale) ** 2
        bottom.plot(tr.time, err, color=COLOURS["simulated"], lw=1.0)
        bottom.set_ylabel(f"squared error [{unit}²]")
        bottom.set_xlabel("time [s]")
        bottom.grid(alpha=0.3)
    grid[0, 0].legend(fontsize=8)
    state = "stable" if tr.stable else "UNSTABLE (diverged, stopped early)"
    fig.suptitle(f"{tr.vehicle}: {tr.scenario} on the {tr.plant} plant, seed {tr.seed}, {state}",
                 fontsize=10 if len(axes) > 1 else 8)
    fig.tight_layout()
    if path is not None:
        write_figure_atomic(fig, path)
    return fig


def history_figure(histories: dict, path: str | Path) -> Path:
    """The optimiser's best cost per generation, one line per stage (PNG, atomically)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, h in histories.items():
        if len(h):
            ax.plot(np.arange(1, len(h) + 1), h, marker=".", label=name)
    ax.set_xlabel("generation (last point: after the local polish)")
    ax.set_ylabel("best cost (worst case over the robust set)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    if ax.get_lines():
        ax.legend(fontsize=7, ncol=2)
    else:
        ax.text(0.5, 0.5, "no search (budget 0): the starting gains were scored",
                ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    return write_figure_atomic(fig, path)


def geometry_figure(vehicle, path: str | Path | None = None):
    """Top view of the airframe: every unit at its arm from the centre of mass, its spin
    seen from above, motor outputs, coaxial units as two rings (upper outside).

    Body FRD seen from above: x (forward) points up the page, y (right) to the right, so
    a clockwise arrow on the page is clockwise seen from above. Returns the figure; with
    `path`, saves it (PNG, atomically) and closes it.
    """
    from matplotlib.patches import Circle, FancyArrowPatch

    units = vehicle.units
    reach = max(float(np.hypot(u.arm_m[0], u.arm_m[1])) for u in units) or 1.0
    r = 0.22 * reach  # drawn disc radius
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    for u in units:
        y, x = float(u.arm_m[1]), float(u.arm_m[0])  # page: right = body y, up = body x
        ax.plot([0, y], [0, x], color="0.55", lw=2.5, zorder=1)
        coax = u.kind == "coaxial"
        rings = (1.0, 0.72) if coax else (1.0,)
        for k, (scale, spin) in enumerate(zip(rings, u.spec.spins)):
            colour = "tab:red" if spin == "cw" else "tab:green"
            ax.add_patch(Circle((y, x), r * scale, fill=False, lw=1.6 if k == 0 else 1.2,
                                ls="-" if k == 0 else "--", color=colour, zorder=2))
            # an arc arrow just outside the ring, pointing the way the propeller turns
            a0, a1 = (np.pi * 0.75, np.pi * 0.25) if spin == "cw" else (np.pi * 0.25,
                                                                           np.pi * 0.75)
            rr = r * scale * 1.08
            ax.add_patch(FancyArrowPatch((y + rr * np.cos(a0), x + rr * np.sin(a0)),
                                         (y + rr * np.cos(a1), x + rr * np.sin(a1)),
                                         connectionstyle=f"arc3,rad={-0.45 if spin == 'cw' else 0.45}",
                                         arrowstyle="-|>", mutation_scale=11, color=colour,
                                         lw=1.2, zorder=3))
        motors = ",".join(str(m) for m in u.spec.motors)
        spins = "/".join(u.spec.spins)
        label = f"{u.name}\n{'coaxial ' if coax else ''}M{motors} {spins}"
        ax.text(y, x, label, ha="center", va="center", fontsize=7.5, zorder=4,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.plot([0], [0], marker="+", ms=14, mew=2, color="black", zorder=5)
    ax.annotate("", xy=(0, 0.35 * reach), xytext=(0, 0),
                arrowprops={"arrowstyle": "->", "lw": 1.5, "color": "black"})
    ax.text(0.02 * reach, 0.36 * reach, "forward (x)", fontsize=8)
    lim = 1.35 * reach
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("body y, right [m]")
    ax.set_ylabel("body x, forward [m]")
    ax.grid(alpha=0.3)
    ax.plot([], [], color="tab:red", label="cw seen from above")
    ax.plot([], [], color="tab:green", label="ccw seen from above")
    ax.plot([], [], color="0.3", ls="--", label="lower rotor of a coaxial unit")
    ax.plot([], [], "k+", ms=10, label="centre of mass")
    ax.legend(fontsize=7.5, loc="lower right")
    ax.set_title(f"{vehicle.name}: top view, {vehicle.n_motors} motors in {len(units)} units "
                 "(positions from the centre of mass)", fontsize=9)
    fig.tight_layout()
    if path is not None:
        write_figure_atomic(fig, path)
    return fig
