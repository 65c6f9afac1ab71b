"""Figures of simulation runs: reference against response, squared error below.

Colours are fixed across rotortune: setpoint black (dashed), simulated response blue,
what the controller measured grey, a real recording orange. Angles are drawn in degrees.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._files import atomic_path  # noqa: E402

COLOURS = {"setpoint": "black", "simulated": "tab:blue", "measured": "0.6", "real": "tab:orange"}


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
        top.plot(tr.time, meas * scale, color=COLOURS["measured"], lw=0.7, label="measured")
        top.plot(tr.time, true * scale, color=COLOURS["simulated"], lw=1.5, label="simulated")
        top.plot(tr.time, ref * scale, "--", color=COLOURS["setpoint"], lw=1.2, label="setpoint")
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
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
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
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return Path(path)
