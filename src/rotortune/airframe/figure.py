"""The airframe's top view: every unit at its arm from the centre of mass, spins, outputs."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rotortune.core.plotting import new_figure, write_figure_atomic


def geometry_figure(vehicle, path: str | Path | None = None):
    """Top view of the airframe: every unit at its arm from the centre of mass, its spin
    seen from above, motor outputs, coaxial units as two rings (upper outside).

    Body FRD seen from above: x (forward) points up the page, y (right) to the right, so
    a clockwise arrow on the page is clockwise seen from above. Returns the figure; with
    `path`, saves it (PNG, atomically).

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> fig = geometry_figure(load_vehicle("kruk"))
    >>> fig.axes[0].get_title()
    'Kruk: top view, 8 motors in 6 units (positions from the centre of mass)'
    >>> len(fig.axes[0].patches)  # a ring and a spin arrow per motor
    16
    """
    from matplotlib.patches import Circle, FancyArrowPatch

    units = vehicle.units
    reach = max(float(np.hypot(u.arm_m[0], u.arm_m[1])) for u in units) or 1.0
    r = 0.22 * reach  # drawn disc radius
    fig = new_figure((6.4, 6.4))
    ax = fig.subplots()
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
                                         connectionstyle="arc3,rad="
                                                         f"{-0.45 if spin == 'cw' else 0.45}",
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
