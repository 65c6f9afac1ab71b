"""The HTML report: one self-contained file of everything a folder of rotortune runs holds.

Its summaries are the sections the terminal prints (`rotortune.report.summary`), between the
figures. The time-series charts (each tuning stage, simulation and the demo's full manoeuvre:
setpoint against response, squared error below, the motor duties) are drawn in the browser
from the runs' trajectory CSVs by the live page's own chart code (`rotortune.report.charts`:
charts.js and uPlot, inlined with the data as JSON); the other figures (geometry, fits,
verification, histograms, spectrograms) are embedded as base64 PNG. Nothing outside the file
is referenced; all text is escaped.
"""
from __future__ import annotations

import base64
import io
from datetime import UTC, datetime
from html import escape
from pathlib import Path
from string import Template

from rotortune._version import __version__
from rotortune.airframe.figure import geometry_figure
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.report.bench_summary import fit_section, lag_line, noise_section
from rotortune.report.charts import Trace, chart_html, scripts_html, style_html
from rotortune.report.check_summary import check_section
from rotortune.report.collect import ReportContent, collect, stage_trace
from rotortune.report.demo_summary import result_section
from rotortune.report.failure_summary import failure_section
from rotortune.report.filters_summary import filters_section
from rotortune.report.html_blocks import blocks_html, line_html, section_html, table_html
from rotortune.report.log_summary import verification_section
from rotortune.report.sim_summary import simulation_section
from rotortune.report.summary import Column, Table, mark, num
from rotortune.report.tuning_summary import tuning_section
from rotortune.report.vehicle_summary import vehicle_section
from rotortune.report.verdict import verdict_section
from rotortune.report.vibration_summary import vibration_section

# ------------------------------------------------------------------------------- rendering
_PAGE = Template("""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>$title</title>
<style>
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1150px; color: #222;
       line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; } h2 { border-bottom: 2px solid #ccc; margin-top: 2em; }
h3 { margin-top: 1.4em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th { background: #f2f2f2; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.4em 0; display: block; }
pre { background: #f6f6f6; padding: 0.7em; overflow-x: auto; font-size: 0.85em; }
.bad { color: #b00; font-weight: bold; } .ok { color: #070; }
.warn { color: #a60; font-weight: bold; }
#verdict { border: 2px solid #888; padding: 0 1em 0.6em; margin-top: 1em; }
.note { background: #fff6dd; border-left: 4px solid #e0b000; padding: 0.3em 0.8em; }
nav a { margin-right: 1em; }
</style>$head</head>
<body>
<h1>$title</h1>
<p>From <code>$root</code>, made by rotortune $version on $created.</p>
<nav>$nav</nav>
$body
$scripts
</body></html>
""")


def _png(path: Path) -> str:
    return _img(path.read_bytes(), path.name)


def _img(data: bytes, alt: str) -> str:
    return (f'<img alt="{escape(alt)}" src="data:image/png;base64,'
            f'{base64.b64encode(data).decode("ascii")}">')


class _Charts:
    """The report's time-series charts: each an element with its data (`chart_html`); the
    chart code is inlined once, at the end, when there is any."""

    def __init__(self) -> None:
        self.count = 0

    def html(self, trace: Trace | None, png: Path | None) -> str:
        """The chart of `trace`, else (a folder from before the traces) its PNG figure,
        where that file is there."""
        png = png if png is not None and png.is_file() else None
        if trace is not None:
            try:
                data = trace.data()
            except (InputError, KeyError, ValueError) as exc:
                alt = "; its figure instead" if png is not None else ""
                return f'<p class="note">{escape(str(exc))}{alt}</p>' + \
                    (_png(png) if png is not None else "")
            self.count += 1
            return chart_html(data, f"rt-chart-{self.count}")
        return _png(png) if png is not None else ""


def _fig_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _table(header: list[str], rows: list[list], numeric_from: int = 1) -> str:
    """Rows of already-escaped cell HTML (a value tree's, nested tables in cells)."""
    h = "".join(f"<th>{escape(x)}</th>" for x in header)
    body = "".join("<tr>" + "".join(
        f'<td{" class=num" if j >= numeric_from else ""}>{cell}</td>'
        for j, cell in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def _value_html(obj, depth: int = 0) -> str:
    """Any JSON value as nested tables; long numeric lists are summarised."""
    if isinstance(obj, dict):
        if not obj:
            return "-"
        rows = [[escape(str(k)), _value_html(v, depth + 1)] for k, v in obj.items()]
        return _table(["field", "value"], rows, numeric_from=9)
    if isinstance(obj, list):
        if obj and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in obj):
            if len(obj) > 8:
                return escape(f"{len(obj)} values, {min(obj):.4g} .. {max(obj):.4g}")
            return escape(", ".join(format(v, ".4g") for v in obj))
        if len(obj) > 40:
            return escape(f"{len(obj)} items")
        return "<br>".join(_value_html(v, depth + 1) for v in obj) or "-"
    return escape(num(obj))


def _section(anchor: str, title: str, content: str) -> tuple[str, str]:
    return (f'<a href="#{anchor}">{escape(title)}</a>',
            f'<section id="{anchor}"><h2>{escape(title)}</h2>\n{content}\n</section>')


def _runs_html(c: ReportContent) -> str:
    rows = []
    for folder, doc in c.runs:
        rel = folder.relative_to(c.root).as_posix() if folder != c.root else "."
        status = doc.get("status", "?")
        rows.append([rel, str(doc.get("command")), mark(status == "complete", status, status),
                     str(doc.get("started_utc")), str(doc.get("ended_utc")),
                     num(len(doc.get("inputs", []))), num(len(doc.get("outputs", [])))])
    names = ["folder", "command", "status", "started (UTC)", "ended (UTC)", "inputs", "outputs"]
    html = table_html(Table([Column(n, k >= 5) for k, n in enumerate(names)], rows)) \
        if rows else "<p>no run manifests</p>"
    return html + "".join(f'<p class="note">{escape(n)}</p>' for n in c.notes)


def _vehicle_html(c: ReportContent, summary: dict) -> str:
    html = blocks_html(vehicle_section(summary))
    if c.vehicle is not None:
        html += "\n<h3>Geometry</h3>" + _img(_fig_png(geometry_figure(c.vehicle)),
                                              "top view of the units")
    return html


def _fits_html(c: ReportContent) -> str:
    parts = []
    for unit, s, fig in c.fits:
        parts.append(section_html(fit_section(s, unit)) if s else f"<h3>{escape(unit)}</h3>")
        if fig is not None:
            parts.append(_png(fig))
    return "\n".join(parts)


def _noise_html(c: ReportContent) -> str:
    parts = [blocks_html(noise_section(doc, path.relative_to(c.root).as_posix()))
             for path, doc in c.noise]
    if c.lag:
        parts.append(f"<p>{line_html(lag_line(c.lag))}</p>")
    return "\n".join(parts)


def _rel(c: ReportContent, path: Path) -> str:
    try:
        return path.resolve().relative_to(c.root.resolve()).as_posix()
    except ValueError:  # outside the folder (a tuning report beside its gains file)
        return str(path)


def _about(c: ReportContent, folder: Path) -> str:
    rel = _rel(c, folder)
    if c.demo and folder.name == "tuning-report-calibrated":
        return (f"The demo's re-tune of the calibrated vehicle ({rel}/): the gains it "
                "exported.")
    others = len(c.tunings) - 1
    return (f"The tuning in {rel}/" + (f" (of {others + 1} tunings here: the newest with an "
                                       "exported parameter file, else the newest)"
                                       if others else "") + ".")


def _verdict_html(c: ReportContent) -> str:
    """The verdict of the tuning whose gains are to fly (`ReportContent.flown`); the cost
    rises of every other tuning here are called out with it."""
    flown = c.flown()
    if flown is None:
        return blocks_html(verdict_section(None))
    folder, doc, gains = flown
    others = [(_rel(c, f) + "/", d.get("stages") or []) for f, d, _ in c.tunings if f != folder]
    return blocks_html(verdict_section(doc, gains=None if gains is None else gains.resolve(),
                                       exported=_export_of(c, gains), about=_about(c, folder),
                                       other_stages=others))


def _export_of(c: ReportContent, gains: Path | None) -> str | None:
    made = c.exported(gains)
    return None if made is None else str(made)


def _tuning_html(c: ReportContent, charts: _Charts) -> str:
    parts = []
    flown = c.flown()
    for folder, doc, gains in c.tunings:
        rel = _rel(c, folder)
        made = ("; gains file <code>" + escape(_rel(c, gains)) + "</code>") if gains else \
            "; its gains file is not in this folder"
        parts.append(f"<h3>Tuning in <code>{escape(rel)}</code>{made}</h3>")
        alone = None if flown is None or folder == flown[0] else (
            "This tuning's own verdict (the verdict at the top is of the gains to fly):")
        parts.append(blocks_html(verdict_section(
            doc, gains=None if gains is None else gains.resolve(),
            exported=_export_of(c, gains), about=alone), level=4))
        parts.append(blocks_html(tuning_section(doc), level=4))
        for st in doc.get("stages", []):
            fig = folder / f"stage-{st['name'].replace('.', '-')}.png"
            trace = stage_trace(folder, doc, st["name"])
            if trace is not None or fig.is_file():
                parts.append(f"<h4>{escape(st['name'])}: {escape(str(st.get('scenario')))}"
                             f"</h4>" + charts.html(trace, fig))
        stand = doc.get("stand")
        fig, trace = folder / "stage-stand.png", stage_trace(folder, doc, "stand")
        if stand and (trace is not None or fig.is_file()):
            parts.append("<h4>stand: " + escape(str(stand.get("scenario"))) + "</h4>"
                         + _value_html(stand)
                         + charts.html(trace, fig))
        if (folder / "cost-history.png").is_file():
            parts.append("<h4>cost history</h4>" + _png(folder / "cost-history.png"))
        if gains is not None:
            parts.append(f"<h4>gains file <code>{escape(_rel(c, gains))}</code> (written by "
                         f"this tuning)</h4><pre>"
                         f"{escape(gains.read_text(encoding='utf-8'))}</pre>")
    return "\n".join(parts)


def _sims_html(c: ReportContent, charts: _Charts) -> str:
    parts = []
    for title, fig, summary, trace in c.simulations:
        parts.append(section_html(simulation_section(summary or {}, title)))
        if (summary or {}).get("stock") and c.demo and c.demo.get("full_manoeuvre_ise"):
            # the run with the firmware's defaults: the comparison the demo prints
            parts.append(table_html(result_section(c.demo).blocks[0], level=4))
        parts.append(charts.html(trace, fig))
    return "\n".join(parts)


def _verify_html(c: ReportContent) -> str:
    if not c.verifications:
        return ("<p>No verification in this folder (<code>rotortune verify VEHICLE --log LOG "
                "--gains GAINS --out DIR</code> writes <code>verify.json</code> and its "
                "figures).</p>")
    parts = []
    for folder, doc, figures in c.verifications:
        parts.append(f"<h3><code>{escape(folder.relative_to(c.root).as_posix())}</code></h3>")
        if doc is not None and isinstance(doc.get("comparison"), dict):
            parts.append(blocks_html(verification_section(doc), level=4))
        elif doc is not None:
            parts.append("<p>This <code>verify.json</code> is not one rotortune verify "
                         "writes; its fields as they are:</p>" + _value_html(doc))
        parts.extend(_png(f) for f in figures)
    return "\n".join(parts)


def _failures_html(c: ReportContent) -> str:
    return "\n".join(f"<h3><code>{escape(_rel(c, p))}</code></h3>"
                     + blocks_html(failure_section(doc), level=4) for p, doc in c.failures)


def _checks_html(c: ReportContent) -> str:
    return "\n".join(f"<h3><code>{escape(_rel(c, p))}</code></h3>"
                     + blocks_html(check_section(doc), level=4)
                     + (_png(fig) if fig is not None else "") for p, doc, fig in c.checks)


def _filters_html(c: ReportContent) -> str:
    parts = []
    for p, doc, figures in c.filters:
        parts.append(f"<h3><code>{escape(_rel(c, p))}</code></h3>"
                     + blocks_html(filters_section(doc), level=4))
        if isinstance(doc.get("vibration"), dict):
            parts.append(blocks_html(vibration_section(doc["vibration"]), level=4))
        parts.extend(_png(f) for f in figures)
    return "\n".join(parts)


def _params_html(c: ReportContent) -> str:
    if not c.params:
        return ("<p>No exported parameter file in this folder (<code>rotortune export GAINS "
                "--format px4|ardupilot --out FILE.params</code>).</p>")
    return "\n".join(f"<h3><code>{escape(p.relative_to(c.root).as_posix())}</code></h3><pre>"
                     f"{escape(p.read_text(encoding='utf-8', errors='replace'))}</pre>"
                     for p in c.params)


def render(c: ReportContent) -> str:
    """The report of `c` as one HTML document (a string)."""

    charts = _Charts()
    sections = [_section("verdict", "Verdict", _verdict_html(c))]
    if c.demo and c.demo.get("full_manoeuvre_ise"):
        sections.append(_section("result", "Result", blocks_html(result_section(c.demo))))
    sections.append(_section("runs", "Runs", _runs_html(c)))
    if c.vehicle_summary is not None:
        sections.append(_section("vehicle", "Vehicle", _vehicle_html(c, c.vehicle_summary)))
    if c.fits:
        sections.append(_section("fits", "Unit models", _fits_html(c)))
    if c.noise or c.lag:
        sections.append(_section("noise", "Sensor noise and motor lag", _noise_html(c)))
    if c.tunings:
        sections.append(_section("tuning", "Tuning", _tuning_html(c, charts)))
    if c.simulations:
        sections.append(_section("simulation", "Simulations", _sims_html(c, charts)))
    sections.append(_section("verification", "Verification", _verify_html(c)))
    if c.failures:
        sections.append(_section("failure", "One motor out", _failures_html(c)))
    if c.checks:
        sections.append(_section("check", "Monte Carlo check", _checks_html(c)))
    if c.filters:
        sections.append(_section("filters", "Gyro filters", _filters_html(c)))
    sections.append(_section("parameters", "Exported parameters", _params_html(c)))
    name = c.vehicle_summary["name"] if c.vehicle_summary else c.root.name
    return _PAGE.substitute(
        title=escape(f"rotortune report: {name}"), root=escape(str(c.root)),
        version=escape(__version__),
        created=escape(datetime.now(UTC).isoformat(timespec="seconds")),
        nav="".join(s[0] for s in sections), body="\n".join(s[1] for s in sections),
        head=style_html() if charts.count else "",
        scripts=scripts_html() if charts.count else "")


def build_report(root: str | Path, out: str | Path | None = None) -> Path:
    """Write the HTML report of the runs under `root` to `out` (default
    ``<root>/report.html``), atomically, and return its path.

    Examples
    --------
    >>> import json, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     folder = Path(tmp) / "gains-report"
    ...     folder.mkdir()
    ...     _ = (folder / "tuning.json").write_text(json.dumps({"stages": [
    ...         {"name": "roll.rate", "scenario": "roll-step", "cost_start": 2.5, "cost": 1.25}]}))
    ...     page = build_report(tmp)
    ...     html = page.read_text(encoding="utf-8")
    ...     print(page.name, html.count("<section"))
    ...     print(html[html.index("<h3>Tuning"):].splitlines()[0])
    report.html 5
    <h3>Tuning in <code>gains-report</code>; its gains file is not in this folder</h3>
    >>> html.count("<td class=num>2.5 → 1.25</td>")  # the stage's cost, start to tuned
    1
    """

    c = collect(root)
    out = Path(out) if out is not None else Path(root) / "report.html"
    return write_text_atomic(out, render(c))


__all__ = ["ReportContent", "build_report", "collect", "render"]
