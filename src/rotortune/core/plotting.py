"""The figures' common ground: fixed colours, a new figure without pyplot, atomic PNG output.

Colours are fixed across rotortune (`COLOURS`, `STYLES`; every figure takes them from here):
setpoint black dashed, real (measured on hardware: a stand or flight recording) blue,
simulated orange, the noisy sensor signal a simulated controller saw light grey. Figures are
made as `matplotlib.figure.Figure` objects, not through pyplot, so drawing one never selects
or switches the user's matplotlib backend (a notebook keeps its own) and no figure stays
alive in pyplot's registry; matplotlib itself is imported only when a figure is drawn.

Examples
--------
>>> fig = new_figure((3, 2))
>>> ax = fig.subplots()
>>> _ = ax.plot([0, 1], [0, 1], **STYLES["setpoint"])
>>> type(fig).__name__
'Figure'
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rotortune.core.files import atomic_path

if TYPE_CHECKING:
    from matplotlib.figure import Figure

COLOURS = {"setpoint": "black", "real": "tab:blue", "measured": "tab:blue",
           "simulated": "tab:orange", "sensed": "0.6"}
STYLES = {  # matplotlib keyword arguments of each kind of line
    "setpoint": {"color": COLOURS["setpoint"], "ls": "--", "lw": 1.2, "label": "setpoint"},
    "real": {"color": COLOURS["real"], "lw": 1.3, "label": "real (measured)"},
    "simulated": {"color": COLOURS["simulated"], "lw": 1.5, "label": "simulated"},
    "sensed": {"color": COLOURS["sensed"], "lw": 0.7, "label": "simulated sensor (with noise)"},
}


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A new matplotlib figure of `figsize` inches, outside pyplot (no backend involved)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def write_figure_atomic(fig: Figure, target: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG to `target` atomically; returns the target path.

    A figure made by pyplot is closed afterwards (also on failure: pyplot would keep it
    alive); one made by `new_figure` is simply left to the garbage collector.
    """
    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    finally:
        import sys

        if "matplotlib.pyplot" in sys.modules:
            sys.modules["matplotlib.pyplot"].close(fig)
    return Path(target)
