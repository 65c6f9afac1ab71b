"""Figures: fixed colours and labelled units; the airframe's top view."""
from __future__ import annotations

import matplotlib.colors as mcolors
from matplotlib.patches import Circle

import rotortune as rt
from rotortune.airframe.figure import geometry_figure
from rotortune.core.plotting import COLOURS


def test_tracking_figure_uses_the_fixed_colours_and_units():
    fig = rt.simulate("falcon-v5", "roll-step", seed=0).plot()
    top, bottom = fig.axes[0], fig.axes[1]
    colours = {ln.get_label(): mcolors.to_hex(ln.get_color()) for ln in top.get_lines()}
    assert colours["setpoint"] == mcolors.to_hex(COLOURS["setpoint"])
    assert colours["simulated"] == mcolors.to_hex(COLOURS["simulated"])
    assert [ln.get_linestyle() for ln in top.get_lines() if ln.get_label() == "setpoint"] == ["--"]
    assert mcolors.to_hex(bottom.get_lines()[0].get_color()) == colours["simulated"]
    assert top.get_ylabel() == "roll [deg]" and bottom.get_ylabel() == "squared error [deg²]"
    assert bottom.get_xlabel() == "time [s]"
    assert COLOURS["real"] != COLOURS["simulated"]


def test_geometry_figure_draws_a_ring_per_motor(tmp_path):
    kruk = rt.load_vehicle("kruk")
    fig = geometry_figure(kruk)
    rings = [p for p in fig.axes[0].patches if isinstance(p, Circle)]
    assert len(rings) == kruk.n_motors  # coaxial units: two rings
    assert fig.axes[0].get_xlabel() == "body y, right [m]"
    path = tmp_path / "g.png"
    geometry_figure(kruk, path)
    assert (path.read_bytes()[:4] == b"\x89PNG"
            and [p.name for p in tmp_path.iterdir()] == ["g.png"])
