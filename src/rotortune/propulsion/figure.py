"""The fit report's residual figure: model against bench points, residuals below.

Single units: each output against duty, one colour per voltage level, the model drawn at
each level's median voltage: solid over the duties that level was measured at, dashed (and
labelled as extrapolated) where the curve runs past them. Coaxial units: model against
measured (the 1:1 line, at the measured points only), and residuals against the mean duty.
Written as PNG, atomically.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rotortune.bench.data import BenchData
from rotortune.core.plotting import new_figure, write_figure_atomic
from rotortune.propulsion.model import UnitModel

_LABEL = {"thrust_n": "thrust [N]", "torque_nm": "reaction torque [N·m]",
          "current_a": "current [A]"}
_UNIT = {"thrust_n": "N", "torque_nm": "N·m", "current_a": "A"}
#: gid of the model's segments beyond the bench data of their voltage level
EXTRAPOLATED = "extrapolated"
EXTRAPOLATED_LABEL = "model beyond the bench data (extrapolated)"


def _model_curve(ax, model: UnitModel, name: str, voltage: float, seen: tuple[float, float],
                 colour, label_extrapolated: bool) -> bool:
    """The model at `voltage` over its validity box's duty range: solid within `seen` (the
    duties measured at that voltage), dashed beyond; True when a dashed part was drawn."""
    d = np.linspace(model.validity.lower[0], model.validity.upper[0], 200)
    y = model.evaluate(np.column_stack([d, np.full_like(d, voltage)]), name)
    lo, hi = seen
    tol = 1e-9 * max(1.0, hi - lo)
    inside = (d >= lo - tol) & (d <= hi + tol)
    ax.plot(np.where(inside, d, np.nan), np.where(inside, y, np.nan), color=colour, lw=1.4)
    drawn = False
    for part in (d < lo - tol, d > hi + tol):
        if not part.any():
            continue
        # one point into the measured range so the dashed part meets the solid one
        idx = np.flatnonzero(part)
        idx = np.union1d(idx, [max(idx[0] - 1, 0), min(idx[-1] + 1, len(d) - 1)])
        ax.plot(d[idx], y[idx], color=colour, lw=1.2, ls="--", gid=EXTRAPOLATED,
                label=EXTRAPOLATED_LABEL if label_extrapolated and not drawn else None)
        drawn = True
    return drawn


def fit_figure(model: UnitModel, data: BenchData):
    """The fit of every output and its residuals as a matplotlib Figure (not saved).

    Examples
    --------
    >>> from rotortune.bench.data import load_bench
    >>> from rotortune.pipeline.reference import reference_folder
    >>> from rotortune.propulsion.model_file import load_model
    >>> folder = reference_folder("kruk")
    >>> data = load_bench(sorted((folder / "bench").glob("single_*.csv")))
    >>> fig = fit_figure(load_model(folder / "models" / "single.json"), data)
    >>> len(fig.axes), [ln.get_gid() for ax in fig.axes for ln in ax.lines].count(EXTRAPOLATED)
    (6, 0)
    """
    outputs = [k for k in data.outputs() if k in model.outputs]
    fig = new_figure((4.6 * len(outputs), 6.4))
    axes = fig.subplots(2, len(outputs), sharex="col" if data.kind == "single" else False,
                        squeeze=False, gridspec_kw={"height_ratios": [2.2, 1]})
    level, level_v = data.voltage_levels()
    from matplotlib import colormaps

    colours = colormaps["viridis"](np.linspace(0.05, 0.85, len(level_v)))
    x = data.inputs()
    for j, name in enumerate(outputs):
        top, bottom = axes[0, j], axes[1, j]
        y = data.outputs()[name]
        resid = y - model.evaluate(x, name)
        extrapolated = False
        for k, v in enumerate(level_v):
            sel = level == k
            c = colours[k]
            if data.kind == "single":
                seen = (float(x[sel, 0].min()), float(x[sel, 0].max()))
                extrapolated |= _model_curve(top, model, name, v, seen, c, not extrapolated)
                top.plot(x[sel, 0], y[sel], "o", ms=3.5, color=c, label=f"{v:.2f} V")
                bottom.plot(x[sel, 0], resid[sel], "o", ms=3, color=c)
            else:
                top.plot(y[sel], model.evaluate(x[sel], name), "o", ms=3, color=c,
                         label=f"{v:.2f} V")
                bottom.plot(x[sel, :2].mean(axis=1), resid[sel], "o", ms=3, color=c)
        if data.kind == "coaxial":
            lim = [float(y.min()), float(y.max())]
            top.plot(lim, lim, "k--", lw=0.8)
            top.set_xlabel(f"measured {_LABEL[name]}")
            top.set_ylabel(f"model {_LABEL[name]}")
            bottom.set_xlabel("mean duty (upper, lower) [-]")
        else:
            top.set_ylabel(_LABEL[name])
            bottom.set_xlabel("duty [-]")
        rmse = float(np.sqrt(np.mean(resid ** 2)))
        top.set_title(f"{_LABEL[name].split(' [')[0]}: RMSE {rmse:.3g} {_UNIT[name]}",
                      fontsize=10)
        bottom.axhline(0.0, color="k", lw=0.8)
        bottom.set_ylabel(f"residual, measured - model [{_UNIT[name]}]")
        top.grid(alpha=0.3)
        bottom.grid(alpha=0.3)
        top.legend(fontsize=8, title="battery", title_fontsize=8)
    fig.suptitle(f"{model.kind} unit, {model.family} model, {len(data)} bench points")
    fig.tight_layout()
    return fig


def residual_figure(model: UnitModel, data: BenchData, path: str | Path) -> Path:
    """Draw the fit of every output and its residuals (`fit_figure`); save as PNG at `path`.

    Examples
    --------
    >>> import tempfile
    >>> from rotortune.bench.data import load_bench
    >>> from rotortune.pipeline.reference import reference_folder
    >>> from rotortune.propulsion.model_file import load_model
    >>> folder = reference_folder("kruk")
    >>> data = load_bench(sorted((folder / "bench").glob("single_*.csv")))
    >>> model = load_model(folder / "models" / "single.json")
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     png = residual_figure(model, data, Path(tmp) / "single.png")
    ...     print(png.name, png.read_bytes()[1:4])
    single.png b'PNG'
    """
    return write_figure_atomic(fit_figure(model, data), path)
