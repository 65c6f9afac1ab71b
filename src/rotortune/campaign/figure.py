"""Histograms of a check: each axis' tracking and each loop's margins over the samples, with
the requirements drawn.

Examples
--------
>>> from rotortune.campaign.check import Campaign, fly
>>> c = Campaign.of("kruk", None, "roll-step", seed=1, duration_s=1.0)
>>> fig = histograms(fly(c, 6))
>>> [ax.get_xlabel() for ax in fig.axes][:2]
['roll ISE [rad²·s], log', 'pitch ISE [rad²·s], log']
>>> fig.axes[4].get_title()
'roll: inner phase margin'
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rotortune.campaign.check import STATUSES, SampleResults
from rotortune.control.layout import LOOPS
from rotortune.core.plotting import COLOURS, new_figure, write_figure_atomic
from rotortune.sim.channels import AXES
from rotortune.tuning.margins import REQUIRED_PM_DEG


def histograms(r: SampleResults, path: str | Path | None = None, title: str = ""):
    """Top row: each axis' ISE (log scale; diverged runs left out and counted); bottom row:
    each loop's inner phase margin, the 45 deg requirement dashed. Saved as PNG with `path`."""
    fig = new_figure((15.0, 6.4))
    grid = fig.subplots(2, 4)
    ok = r.status == STATUSES.index("stable")
    for j, axis in enumerate(AXES):
        ax = grid[0, j]
        ise = r.ise[:, j]
        finite = np.isfinite(ise) & (ise > 0)
        if finite.any():
            logs = np.log10(ise[finite])
            bins = np.linspace(logs.min(), logs.max() + 1e-9, 30)
            ax.hist(logs[ok[finite]], bins=bins, color=COLOURS["simulated"], label="stable")
            ax.hist(logs[~ok[finite]], bins=bins, color="tab:red", label="failed")
        unit = "m²·s" if axis == "vertical" else "rad²·s"
        ax.set_xlabel(f"{axis} ISE [{unit}], log")
        ax.set_title(f"{axis}: tracking ({int(np.count_nonzero(~np.isfinite(ise)))} diverged)",
                     fontsize=10)
        ax.grid(alpha=0.3)
    for k, loop in enumerate(LOOPS):
        ax = grid[1, k]
        pm = r.margins[:, k, 0, 1]
        pm = pm[np.isfinite(pm)]
        if len(pm):
            ax.hist(pm, bins=30, color=COLOURS["real"])
        ax.axvline(REQUIRED_PM_DEG, color=COLOURS["setpoint"], ls="--", lw=1.2,
                   label=f"required {REQUIRED_PM_DEG:g} deg")
        ax.set_xlabel("phase margin [deg]")
        ax.set_title(f"{loop}: inner phase margin", fontsize=10)
        ax.grid(alpha=0.3)
    grid[0, 0].set_ylabel("samples")
    grid[1, 0].set_ylabel("samples")
    for ax in (grid[0, 0], grid[1, 0]):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title or f"{len(r)} samples, {int(ok.sum())} stable")
    fig.tight_layout()
    if path is not None:
        write_figure_atomic(fig, path)
    return fig


__all__ = ["histograms"]
