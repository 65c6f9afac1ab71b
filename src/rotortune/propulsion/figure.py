"""The fit report's residual figure: model against bench points, residuals below.

Single units: each output against duty, one colour per voltage level, the model drawn at
each level's median voltage. Coaxial units: model against measured (the 1:1 line), and
residuals against the mean duty. Written as PNG, atomically.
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


def residual_figure(model: UnitModel, data: BenchData, path: str | Path) -> Path:
    """Draw the fit of every output and its residuals; save as PNG at `path`.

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
        for k, v in enumerate(level_v):
            sel = level == k
            c = colours[k]
            if data.kind == "single":
                d = np.linspace(model.validity.lower[0], model.validity.upper[0], 200)
                top.plot(d, model.evaluate(np.column_stack([d, np.full_like(d, v)]), name),
                         color=c, lw=1.4)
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
    return write_figure_atomic(fig, path)
