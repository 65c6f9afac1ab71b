"""Figures of simulation runs: tracking with the squared error below, the tuner's history.

Colours and line styles are the fixed ones of `rotortune.core.plotting`. Angles are drawn in
degrees, every axis label carries its unit.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rotortune.core.plotting import COLOURS, STYLES, new_figure, write_figure_atomic
from rotortune.sim.channels import CHANNELS, response_columns


def trajectory_figure(tr, path: str | Path | None = None, axes: Sequence[str] | None = None):
    """Draw a `Trajectory`: per axis, setpoint and response, and the squared error below.

    Returns the matplotlib figure; with `path`, also saves it (PNG, atomically).

    Examples
    --------
    >>> from rotortune.sim.run import simulate
    >>> fig = trajectory_figure(simulate("kruk", "roll-step", seed=0))
    >>> fig.get_suptitle()
    'Kruk: roll-step on the roll plant, seed 0, stable'
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['roll [deg]', 'squared error [deg²]']
    >>> [line.get_label() for line in fig.axes[0].get_lines()]
    ['simulated sensor (with noise)', 'simulated', 'setpoint']
    """
    axes = list(axes or tr.axes())
    fig = new_figure((4.8 * len(axes), 5.6))
    grid = fig.subplots(2, len(axes), squeeze=False, sharex=True,
                        gridspec_kw={"height_ratios": [2.2, 1]})
    inner = getattr(tr, "inner_only", False)
    for j, axis in enumerate(axes):
        scale, unit = (1.0, "m") if axis == "vertical" else (180 / np.pi, "deg")
        if inner:
            unit = "m/s" if axis == "vertical" else "deg/s"
        ref, true = tr.response(axis)
        _, channel, sign = response_columns(axis, inner)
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
    v = tr.verdict
    state = ("stable" if v.ok else "UNSTABLE (diverged, stopped early)" if not tr.stable
             else v.status.upper())
    fig.suptitle(f"{tr.vehicle}: {tr.scenario} on the {tr.plant} plant, seed {tr.seed}, {state}",
                 fontsize=10 if len(axes) > 1 else 8)
    fig.tight_layout()
    if path is not None:
        write_figure_atomic(fig, path)
    return fig


def history_figure(histories: dict, path: str | Path) -> Path:
    """The optimiser's best cost per generation, one line per stage (PNG, atomically)."""
    fig = new_figure((7, 4))
    ax = fig.subplots()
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
