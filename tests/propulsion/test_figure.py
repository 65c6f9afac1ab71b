"""Tests of rotortune.propulsion.figure: the fit report's residual PNG.

The PNG is checked byte-wise (signature, IHDR size) independently of matplotlib, then decoded
with matplotlib to see it holds a drawn image, not a blank canvas.
"""
from __future__ import annotations

import struct
from dataclasses import replace
from pathlib import Path

import matplotlib.figure
import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from rotortune.propulsion.figure import residual_figure

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DPI = 110


def png_size(path: Path) -> tuple[int, int]:
    raw = path.read_bytes()
    assert raw[:8] == PNG_SIGNATURE
    assert raw[12:16] == b"IHDR"
    return struct.unpack(">II", raw[16:24])


def expected_size(n_outputs: int) -> tuple[int, int]:
    """figsize (4.6 in per output, 6.4 in) at 110 dpi."""
    return round(4.6 * n_outputs * DPI), round(6.4 * DPI)


@pytest.mark.parametrize("bench_name, fit_name", [("single_bench", "single_fit"),
                                                  ("coaxial_bench", "coaxial_poly_fit"),
                                                  ("coaxial_bench", "coaxial_ts_fit")])
def test_residual_figure_writes_png(tmp_path, request, bench_name, fit_name):
    bench, model = request.getfixturevalue(bench_name), request.getfixturevalue(fit_name)
    n_figures = len(plt.get_fignums())
    out = residual_figure(model, bench.data, tmp_path / "fit" / "residuals.png")
    assert out == tmp_path / "fit" / "residuals.png"
    assert out.stat().st_size > 10_000
    width, height = png_size(out)
    assert (width, height) == expected_size(3)  # thrust, torque, current
    img = matplotlib.image.imread(out)
    assert img.shape[:2] == (height, width)
    assert np.std(img[..., :3]) > 0.05  # something is drawn on the white canvas
    assert sorted(p.name for p in out.parent.iterdir()) == ["residuals.png"]  # no temporary
    assert len(plt.get_fignums()) == n_figures  # the figure is closed


def test_residual_figure_of_outputs_present(tmp_path, single_bench, single_fit):
    thrust_only = replace(single_bench.data, torque_nm=None, current_a=None)
    out = residual_figure(single_fit, thrust_only, tmp_path / "t.png")
    assert png_size(out) == expected_size(1)


def test_residual_figure_replaces_and_leaves_nothing_on_failure(tmp_path, monkeypatch,
                                                                single_bench, single_fit):
    target = tmp_path / "residuals.png"
    target.write_bytes(b"old")
    residual_figure(single_fit, single_bench.data, target)
    assert target.read_bytes()[:8] == PNG_SIGNATURE

    target.write_bytes(b"old")

    def broken_savefig(self, *args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken_savefig)
    n_figures = len(plt.get_fignums())
    with pytest.raises(RuntimeError, match="disk full"):
        residual_figure(single_fit, single_bench.data, target)
    assert target.read_bytes() == b"old"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["residuals.png"]
    assert len(plt.get_fignums()) == n_figures  # closed on failure too


def _levels_cut(data, level_cut: int, duty_max: float):
    """`data` without the rows of voltage level `level_cut` above `duty_max`."""
    level, _ = data.voltage_levels()
    keep = ~((level == level_cut) & (data.duty[:, 0] > duty_max))
    return replace(data, **{f: getattr(data, f)[keep] for f in (
        "duty", "voltage_v", "thrust_n", "torque_nm", "current_a", "run", "lines")})


def test_fit_figure_marks_the_model_beyond_a_levels_data():
    from rotortune.bench.data import load_bench
    from rotortune.pipeline.reference import reference_folder
    from rotortune.propulsion.figure import EXTRAPOLATED, EXTRAPOLATED_LABEL, fit_figure
    from rotortune.propulsion.model_file import load_model

    folder = reference_folder("kruk")
    data = load_bench(sorted((folder / "bench").glob("single_*.csv")))
    model = load_model(folder / "models" / "single.json")
    assert model.validity.upper[0] == pytest.approx(1.0)
    full = fit_figure(model, data)  # every level measured up to full duty: nothing dashed
    assert not [ln for ax in full.axes for ln in ax.lines if ln.get_gid() == EXTRAPOLATED]

    fig = fit_figure(model, _levels_cut(data, 0, 0.7))  # the lowest battery stopped at 70 %
    for ax in fig.axes[:3]:  # thrust, torque, current (the residual axes draw no model)
        dashed = [ln for ln in ax.lines if ln.get_gid() == EXTRAPOLATED]
        assert len(dashed) == 1
        x = np.asarray(dashed[0].get_xdata(), float)
        assert dashed[0].get_linestyle() == "--"
        assert 0.69 < x.min() <= 0.7 + 1e-9 and x.max() == pytest.approx(1.0)
        solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"
                 and ln.get_color() is not None and ln.get_gid() is None]
        # the solid curve of the cut level stops where its data stops
        cut_colour = dashed[0].get_color()
        same = [ln for ln in solid if np.allclose(np.asarray(ln.get_color())[:3],
                                                  np.asarray(cut_colour)[:3])]
        assert len(same) == 1
        xs = np.asarray(same[0].get_xdata(), float)
        assert np.nanmax(xs) <= 0.7 + 1e-9
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert EXTRAPOLATED_LABEL in labels
