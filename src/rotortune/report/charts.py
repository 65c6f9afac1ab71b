"""The time-series charts the HTML report and the live page share: uPlot and ``charts.js``.

One implementation draws both: ``static/charts.js`` over the bundled uPlot 1.6.32 (MIT,
``static/uPlot.LICENSE``), which ``rotortune ui`` serves and the report inlines. Here: the
assets' texts, the colours as CSS, and a recorded run (a `Trajectory` or its CSV) as the data
a report chart draws (`chart_data`), embedded as JSON (`chart_html`, `scripts_html`).

Examples
--------
>>> from rotortune.sim.run import simulate
>>> tr = simulate("kruk", "roll-step", duration_s=1.0)
>>> d = chart_data(tr.columns(), ["roll"], idle_duty=0.155)
>>> [a["axis"] for a in d["axes"]], d["axes"][0]["unit"], len(d["time"]), len(d["duties"])
(['roll'], 'rad', 400, 8)
>>> d["axes"][0]["response"] == tr.response("roll")[1].tolist()
True
>>> "rtCharts" in asset("charts.js") and "uPlot" in asset("uPlot.iife.min.js")
True
"""
from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rotortune.sim.channels import AXES, CHANNELS, REFERENCE, response_columns
from rotortune.sim.trajectory import read_trajectory_csv

#: charts.js, the bundled uPlot (script, stylesheet, licence): served by the live page at
#: ``/static``, inlined by the report
ASSETS = Path(__file__).with_name("static")
#: `rotortune.core.plotting`'s matplotlib colours as CSS (setpoint black dashed, real blue,
#: simulated orange, the sensed signal light grey) and the page's ghost traces
CSS_COLOURS = {"setpoint": "#000000", "real": "#1f77b4", "simulated": "#ff7f0e",
               "sensed": "#999999", "ghost": "#9a9a9a", "compare": "#2ca02c"}

_REPORT_CSS = """
.rt-chart { margin: 0.4em 0; }
.rt-axes { display: flex; flex-wrap: wrap; gap: 16px; }
.rt-chart .u-title { font-size: 0.95em; font-weight: 600; }
"""


def asset(name: str) -> str:
    """The text of one chart asset (``charts.js``, ``uPlot.iife.min.js``, ``uPlot.min.css``)."""
    return (ASSETS / name).read_text(encoding="utf-8")


def _values(a: np.ndarray) -> list:
    """Floats for JSON: a non-finite value (a run diverging) becomes null, a gap."""
    return [x if math.isfinite(x) else None for x in np.asarray(a, float).tolist()]


def chart_data(columns: dict, axes: Sequence[str], *, inner_only: bool = False,
               idle_duty: float | None = None, full_duty: float = 1.0) -> dict:
    """What ``charts.js`` draws of one run: per axis the setpoint, the true response and
    what the controller sensed; the motors' duties, where the mixer saturated.

    Parameters
    ----------
    columns : a run's columns by CSV name (`Trajectory.columns`,
        `rotortune.sim.trajectory.read_trajectory_csv`)
    axes : roll, pitch, yaw, vertical: those drawn
    inner_only : the response is the inner loop's rate (a rate stage of the tuner)
    idle_duty, full_duty : the lines under and over the duties (None: no idle line)

    The values are the columns' own (SI: rad, rad/s, m, m/s), so the chart holds the
    recorded numbers; the squared error is computed by the chart from them.
    """
    time = columns["time_s"]
    out = []
    for axis in axes:
        if axis not in AXES:
            raise ValueError(f"{axis!r} is not an axis ({', '.join(AXES)})")
        ref_col, out_col, sign = response_columns(axis, inner_only)
        name = CHANNELS[out_col]
        unit = "rad/s" if name.endswith("rad_s") else "m/s" if name.endswith("m_s") else \
            "rad" if name.endswith("rad") else "m"
        out.append({"axis": axis + (" rate" if inner_only else ""), "unit": unit,
                    "setpoint": _values(columns["ref_" + REFERENCE[ref_col]]),
                    "response": _values(sign * columns["true_" + name]),
                    "sensed": _values(sign * columns["meas_" + name])})
    motors = sorted((k for k in columns if k.startswith("duty_")), key=lambda k: int(k[5:]))
    return {"colours": CSS_COLOURS, "time": _values(time), "axes": out,
            "duties": [_values(columns[k]) for k in motors],
            "saturated": _values(columns.get("saturated", np.zeros(len(time)))),
            "idle_duty": idle_duty, "full_duty": full_duty}


@dataclass(frozen=True)
class Trace:
    """A recorded run the report draws: its trajectory CSV and what the CSV does not say
    (the axes drawn, whether they are the inner loop's rates, the idle line)."""

    csv: Path
    axes: tuple[str, ...]
    inner_only: bool = False
    idle_duty: float | None = None

    def data(self) -> dict:
        return chart_data(read_trajectory_csv(self.csv), self.axes, inner_only=self.inner_only,
                          idle_duty=self.idle_duty)


def _script_json(data: dict) -> str:
    # inside <script>: no "</script>", "<!--" or "&" can appear in the text
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def chart_html(data: dict, element_id: str) -> str:
    """The element a run's charts are drawn into and its data (JSON in a script element
    that ``rtCharts.drawAll`` reads)."""
    return (f'<div class="rt-chart" id="{element_id}"></div>'
            f'<script type="application/json" class="rt-chart-data" '
            f'data-target="{element_id}">{_script_json(data)}</script>')


def _inline(name: str) -> str:
    text = asset(name)
    if "</script" in text.lower() or "</style" in text.lower():
        raise ValueError(f"{name} cannot be inlined: it holds a closing tag")
    return text


def style_html() -> str:
    """uPlot's stylesheet and the report's chart layout, for the page's head."""
    return f"<style>{_inline('uPlot.min.css')}{_REPORT_CSS}</style>"


def scripts_html() -> str:
    """uPlot and charts.js inlined, then every chart drawn (the end of the body)."""
    return (f"<script>{_inline('uPlot.iife.min.js')}</script>\n"
            f"<script>{_inline('charts.js')}</script>\n"
            "<script>rtCharts.drawAll();</script>")


__all__ = ["ASSETS", "CSS_COLOURS", "Trace", "asset", "chart_data", "chart_html",
           "scripts_html", "style_html"]
