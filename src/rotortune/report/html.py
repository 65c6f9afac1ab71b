"""The HTML report: one self-contained file of everything a folder of rotortune runs holds.

`build_report` walks a folder (a ``rotortune demo`` output, or any folder of runs), finds its
runs through their ``run.json`` manifests and the files each command writes, and renders the
vehicle (summary and top view), unit fits with residual figures, noise, every tuning stage with
its figures and margins, simulations, verification and exported parameters. Figures are
embedded as base64 PNG; nothing outside the file is referenced. All text is HTML-escaped.
"""
from __future__ import annotations

import base64
import io
import json
from dataclasses import dataclass, field
from datetime import datetime, timezone
from html import escape
from pathlib import Path
from string import Template

import yaml

from rotortune.core.errors import InputError
from rotortune.core.runs import find_runs, stale_inputs

PARAM_SUFFIXES = (".params", ".param", ".parm")


@dataclass
class ReportContent:
    """What `collect` found under a folder, by section; paths are files that exist."""

    root: Path
    runs: list = field(default_factory=list)           # (folder, manifest)
    vehicle: object = None                             # Vehicle, when one could be loaded
    vehicle_summary: dict | None = None
    fits: list = field(default_factory=list)           # (unit, fit summary | None, figure | None)
    noise: list = field(default_factory=list)          # (source path, dict)
    lag: dict | None = None
    tunings: list = field(default_factory=list)        # (folder, tuning.json dict, gains path)
    simulations: list = field(default_factory=list)    # (title, figure, summary dict | None)
    verifications: list = field(default_factory=list)  # (folder, verify.json dict | None, figures)
    params: list = field(default_factory=list)         # parameter files
    notes: list = field(default_factory=list)

    def sections(self) -> dict:
        """Counts per section (the ``--json`` summary of ``rotortune report``)."""
        return {"runs": len(self.runs), "vehicle": self.vehicle_summary is not None,
                "fits": len(self.fits), "noise": len(self.noise), "tunings": len(self.tunings),
                "simulations": len(self.simulations),
                "verifications": len(self.verifications), "params": len(self.params)}


def _read_json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts)


def collect(root: str | Path) -> ReportContent:
    """Find the runs under `root` and what each left behind."""
    root = Path(root)
    if not root.is_dir():
        raise InputError("not a folder of rotortune runs", file=root)
    c = ReportContent(root=root, runs=find_runs(root))
    files = sorted(p for p in root.rglob("*") if p.is_file() and not _hidden(p, root))
    for folder, doc in c.runs:
        if doc.get("status") != "complete":
            c.notes.append(f"{folder}: the {doc.get('command')} run is {doc.get('status')} "
                           "(interrupted or failed); its outputs may be incomplete")
        stale = stale_inputs(doc)
        if stale:
            c.notes.append(f"{folder}: made from inputs that have changed or gone since: "
                           + ", ".join(stale))
    _vehicle(c, files)
    _fits(c, files)
    for p in files:
        if p.name == "noise.yaml":
            try:
                c.noise.append((p, yaml.safe_load(p.read_text(encoding="utf-8")) or {}))
            except (OSError, yaml.YAMLError):
                c.notes.append(f"{p}: not readable YAML")
        elif p.name == "tuning.json":
            doc = _read_json(p)
            if doc is not None:
                c.tunings.append((p.parent, doc, _gains_for(c, p.parent)))
        elif p.name == "verify.json" or (p.parent.name.startswith("verif") and
                                         p.suffix == ".png"):
            if all(v[0] != p.parent for v in c.verifications):
                ver = p.parent / "verify.json"
                c.verifications.append((p.parent, _read_json(ver) if ver.is_file() else None,
                                        sorted(p.parent.glob("*.png"))))
        elif p.suffix.lower() in PARAM_SUFFIXES:
            c.params.append(p)
        elif p.name == "demo.json" and c.lag is None:
            c.lag = (_read_json(p) or {}).get("lag")
    _simulations(c, files)
    if not (c.runs or c.vehicle_summary or c.fits or c.tunings or c.verifications
            or c.params):
        raise InputError("no rotortune outputs found here (run.json, demo.json, tuning.json, "
                         "verify.json, a .params file): give the folder of a 'rotortune demo "
                         "--out DIR' or of other runs", file=root)
    return c


def _vehicle(c: ReportContent, files: list[Path]) -> None:
    from rotortune.airframe.vehicle import load_vehicle

    candidates = [p for p in files if p.name == "vehicle.yaml"]
    for _, doc in c.runs:  # vehicle_inputs() records the vehicle file first
        ins = doc.get("inputs") or []
        if ins and doc.get("command") != "demo":
            candidates.append(Path(ins[0]["path"]))
    for p in candidates:
        if p.suffix not in (".yaml", ".yml"):
            continue
        try:
            c.vehicle = load_vehicle(p)
        except (InputError, OSError, ValueError):  # not (or no longer) a vehicle file
            continue
        summary = p.parent / "vehicle-summary.json"
        c.vehicle_summary = _read_json(summary) if summary.is_file() else None
        if c.vehicle_summary is None:
            from rotortune.airframe.effectiveness import summarize

            c.vehicle_summary = summarize(c.vehicle).to_dict()
        return
    for p in files:  # no loadable vehicle file: the summary alone still says a lot
        if p.name == "vehicle-summary.json":
            c.vehicle_summary = _read_json(p)
            return


def _fits(c: ReportContent, files: list[Path]) -> None:
    summaries = {}
    for p in files:
        if p.name == "demo.json":
            summaries.update((_read_json(p) or {}).get("fits") or {})
    for _, doc in c.runs:
        for name, step in (doc.get("steps") or {}).items():
            if name.startswith("fit-") and step.get("summary"):
                summaries.setdefault(name[4:], step["summary"])
    figures = {p.stem[4:]: p for p in files if p.name.startswith("fit-") and p.suffix == ".png"}
    for unit in sorted(set(summaries) | set(figures)):
        c.fits.append((unit, summaries.get(unit), figures.get(unit)))


def _gains_for(c: ReportContent, folder: Path) -> Path | None:
    for run_folder, doc in c.runs:
        if run_folder == folder:
            for out in doc.get("outputs", []):
                p = (folder / out["path"])
                if p.suffix in (".yaml", ".yml") and p.is_file():
                    return p
    guess = [folder.parent / "gains.yaml", folder.with_name(folder.name[:-len("-report")]
                                                            + ".yaml")
             if folder.name.endswith("-report") else None]
    return next((g for g in guess if g is not None and g.is_file()), None)


def _simulations(c: ReportContent, files: list[Path]) -> None:
    for folder, doc in c.runs:
        if doc.get("command") == "sim" and (folder / "trajectory.png").is_file():
            a = doc.get("arguments", {})
            c.simulations.append((f"{a.get('vehicle')}: {a.get('scenario')} ({folder.name})",
                                  folder / "trajectory.png", doc.get("summary")))
    demo = next((p for p in files if p.name == "demo.json"), None)
    ise = (_read_json(demo) or {}).get("full_manoeuvre_ise") if demo else None
    for p in files:
        if p.parent.name == "figures" and p.name.startswith("full-manoeuvre"):
            which = "tuned gains" if "tuned" in p.name else "the vehicle file's gains"
            key = "tuned_gains" if "tuned" in p.name else "file_gains"
            c.simulations.append((f"full manoeuvre with {which}", p,
                                  {"ise": ise.get(key)} if ise else None))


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
.note { background: #fff6dd; border-left: 4px solid #e0b000; padding: 0.3em 0.8em; }
nav a { margin-right: 1em; }
</style></head>
<body>
<h1>$title</h1>
<p>From <code>$root</code>, made by rotortune $version on $created.</p>
<nav>$nav</nav>
$body
</body></html>
""")


def _png(path: Path) -> str:
    return _img(path.read_bytes(), path.name)


def _img(data: bytes, alt: str) -> str:
    return (f'<img alt="{escape(alt)}" src="data:image/png;base64,'
            f'{base64.b64encode(data).decode("ascii")}">')


def _fig_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _num(v, fmt: str = ".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return format(v, fmt)
    return escape(str(v))


def _table(header: list[str], rows: list[list], numeric_from: int = 1) -> str:
    """Rows of already-escaped cell HTML (use `_num` / `escape` for the cells)."""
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
    return _num(obj)


def _section(anchor: str, title: str, content: str) -> tuple[str, str]:
    return (f'<a href="#{anchor}">{escape(title)}</a>',
            f'<section id="{anchor}"><h2>{escape(title)}</h2>\n{content}\n</section>')


def _runs_html(c: ReportContent) -> str:
    rows = []
    for folder, doc in c.runs:
        rel = folder.relative_to(c.root).as_posix() if folder != c.root else "."
        status = doc.get("status", "?")
        cls = "ok" if status == "complete" else "bad"
        rows.append([escape(rel), escape(str(doc.get("command"))),
                     f'<span class="{cls}">{escape(status)}</span>',
                     escape(str(doc.get("started_utc"))), escape(str(doc.get("ended_utc"))),
                     _num(len(doc.get("inputs", []))), _num(len(doc.get("outputs", [])))])
    html = _table(["folder", "command", "status", "started (UTC)", "ended (UTC)", "inputs",
                   "outputs"], rows, numeric_from=5) if rows else "<p>no run manifests</p>"
    return html + "".join(f'<p class="note">{escape(n)}</p>' for n in c.notes)


def _vehicle_html(c: ReportContent) -> str:
    d = c.vehicle_summary
    full, empty = d["battery_full"], d["battery_empty"]
    parts = [f"<p><b>{escape(d['name'])}</b>: {_num(d['mass_kg'])} kg, {_num(d['motors'])} "
             f"motors in {len(d['units'])} units (file <code>{escape(str(d['file']))}</code>)"
             "</p>"]
    inertia = d.get("inertia_kgm2")
    if inertia:
        parts.append("<h3>Inertia about the centre of mass [kg·m²], body FRD</h3>" + _table(
            ["", "x", "y", "z"], [[n] + [_num(v) for v in row]
                                  for n, row in zip("xyz", inertia)]))
    rows = [["battery voltage [V]", _num(full["voltage_v"]), _num(empty["voltage_v"])],
            ["max thrust [N]", _num(full["max_thrust_n"], ".1f"),
             _num(empty["max_thrust_n"], ".1f")],
            ["thrust / weight", _num(full["thrust_to_weight"], ".2f"),
             _num(empty["thrust_to_weight"], ".2f")],
            ["can hover", _num(full["can_hover"]), _num(empty["can_hover"])]]
    for axis in ("roll", "pitch", "yaw"):
        def f(a):
            x = a["authority_nm"][axis]
            return "n/a" if x["negative"] is None else escape(
                f"{x['negative']:+.2f} / {x['positive']:+.2f}")
        rows.append([f"{axis} authority at hover [N·m]", f(full), f(empty)])
    parts.append("<h3>At full and empty battery</h3>" + _table(["", "full", "empty"], rows))
    urows = []
    for spec, a, b in zip(d["units"], full["units"], empty["units"]):
        urows.append([escape(spec["name"]), escape(spec["kind"]),
                      escape(",".join(map(str, spec["motors"]))),
                      escape(",".join(spec["spin"])),
                      escape(", ".join(f"{v:+.3f}" for v in spec["arm_m"])),
                      _num(a["hover_thrust_n"], ".2f"), _num(a["max_thrust_n"], ".2f"),
                      escape("/".join(f"{v:.3f}" for v in a["hover_duty"])),
                      escape("/".join(f"{v:.3f}" for v in b["hover_duty"])) +
                      (" (extrapolated)" if b["extrapolated"] else "")])
    parts.append("<h3>Units at hover</h3>" + _table(
        ["unit", "kind", "motors", "spin", "arm from CoM [m]", "hover thrust [N]",
         "max thrust [N]", "hover duty full", "hover duty empty"], urows, numeric_from=5))
    for w in d.get("warnings", []):
        parts.append(f'<p class="note">warning: {escape(w)}</p>')
    if c.vehicle is not None:
        from rotortune.airframe.figure import geometry_figure

        parts.append("<h3>Geometry</h3>" + _img(_fig_png(geometry_figure(c.vehicle)),
                                                 "top view of the units"))
    return "\n".join(parts)


_FIT_UNITS = (("thrust", "n", "N"), ("torque", "nm", "N·m"), ("current", "a", "A"))


def _fits_html(c: ReportContent) -> str:
    parts = []
    for unit, s, fig in c.fits:
        parts.append(f"<h3>{escape(unit)}</h3>")
        if s:
            parts.append(f"<p>{escape(str(s.get('kind')))} unit, {escape(str(s.get('family')))}"
                         f" model, {_num(s.get('rows'))} bench points at "
                         f"{escape(', '.join(f'{v:g}' for v in s.get('voltages_v', [])))} V</p>")
            rows = []
            for name, sfx, unit_txt in _FIT_UNITS:
                e = s.get(name)
                if e:
                    rows.append([escape(name), _num(e.get(f"rmse_{sfx}")) + f" {unit_txt}",
                                 _num(e.get("r2"), ".5f"),
                                 _num(e.get(f"max_err_{sfx}")) + f" {unit_txt}",
                                 _num(e.get(f"lovo_rmse_{sfx}")) + f" {unit_txt}"])
            parts.append(_table(["output", "RMSE", "R²", "max error",
                                 "leave-one-voltage-out RMSE"], rows))
            if s.get("candidates"):
                parts.append("<p>candidates: " + escape(", ".join(
                    f"{k['family']} {k['heldout_rmse_n']:.4g} N"
                    + (" (chosen)" if k.get("chosen") else "") for k in s["candidates"]))
                    + "</p>")
            if s.get("assumptions"):
                parts.append("<details><summary>import notes and assumptions</summary><ul>"
                             + "".join(f"<li>{escape(a)}</li>" for a in s["assumptions"])
                             + "</ul></details>")
        if fig is not None:
            parts.append(_png(fig))
    return "\n".join(parts)


def _noise_html(c: ReportContent) -> str:
    parts = []
    for path, doc in c.noise:
        noise = ((doc.get("sensors") or {}).get("noise")) or {}
        parts.append(f"<p>from <code>{escape(path.relative_to(c.root).as_posix())}</code>: "
                     "standard deviations for the vehicle file's <code>sensors.noise</code></p>")
        parts.append(_table(["channel", "std (SI)"], [[escape(k), _num(v)]
                                                       for k, v in noise.items()]))
        levels = doc.get("noise_by_throttle") or []
        if levels:
            chans = list(levels[0].get("std", {}))
            parts.append("<h3>By throttle level</h3>" + _table(
                ["ESC [us]", "samples"] + chans,
                [[_num(lv.get("esc_us")), _num(lv.get("samples"))]
                 + [_num(lv["std"].get(k)) for k in chans] for lv in levels], numeric_from=0))
    if c.lag:
        parts.append(f"<p>motor lag: rise {_num(c.lag.get('rise_s'))} s, fall "
                     f"{_num(c.lag.get('fall_s'))} s (first order, from the ESC step test)</p>")
    return "\n".join(parts)


def _margins_rows(loops: dict) -> list:
    rows = []
    for loop, d in loops.items():
        m = d.get("margins") if isinstance(d, dict) else None
        if not m:
            continue
        for part in ("inner", "outer"):
            x = m.get(part) or {}
            ok = x.get("ok")
            rows.append([escape(f"{loop} {part}"), _num(x.get("gain_margin_db"), ".1f"),
                         _num(x.get("phase_margin_deg"), ".1f"),
                         _num(x.get("delay_margin_s"), ".3f"), _num(x.get("crossover_hz"), ".2f"),
                         '<span class="ok">yes</span>' if ok else '<span class="bad">NO</span>'])
    return rows


def _tuning_html(c: ReportContent) -> str:
    parts = []
    for folder, doc, gains in c.tunings:
        rel = folder.relative_to(c.root).as_posix()
        parts.append(f"<h3>Tuning in <code>{escape(rel)}</code></h3>")
        if doc.get("wall_s") is not None:
            parts.append(f"<p>{len(doc.get('stages', []))} stages in {_num(doc['wall_s'], '.1f')}"
                         f" s over {len(doc.get('robust_set') or [])} plant variations</p>")
        rows = []
        for st in doc.get("stages", []):
            ise = ", ".join(f"{k} {_num(st['ise_start'].get(k))} → {_num(v)}"
                            for k, v in (st.get("ise") or {}).items())
            stable = st.get("stable_everywhere")
            rows.append([escape(st["name"]), escape(str(st.get("scenario"))),
                         escape(", ".join(f"{k}={v:.4g}" for k, v in
                                          (st.get("parameters") or {}).items())),
                         f"{_num(st.get('cost_start'))} → {_num(st.get('cost'))}", ise,
                         '<span class="ok">yes</span>' if stable else
                         '<span class="bad">no: ' + escape(", ".join(st.get("unstable_on")
                                                                     or [])) + "</span>"])
        parts.append(_table(["stage", "scenario", "tuned parameters", "cost start → tuned",
                             "ISE start → tuned", "stable on all"], rows, numeric_from=3))
        margins = _margins_rows(doc.get("loops") or {})
        if margins:
            parts.append("<h3>Margins (loops linearised around hover)</h3>" + _table(
                ["loop", "gain margin [dB]", "phase margin [deg]", "delay margin [s]",
                 "crossover [Hz]", "ok"], margins))
        for st in doc.get("stages", []):
            fig = folder / f"stage-{st['name'].replace('.', '-')}.png"
            if fig.is_file():
                parts.append(f"<h4>{escape(st['name'])}: {escape(str(st.get('scenario')))}"
                             f"</h4>{_png(fig)}")
        stand = doc.get("stand")
        if stand and (folder / "stage-stand.png").is_file():
            parts.append("<h4>stand: " + escape(str(stand.get("scenario"))) + "</h4>"
                         + _value_html(stand) + _png(folder / "stage-stand.png"))
        if (folder / "cost-history.png").is_file():
            parts.append("<h4>cost history</h4>" + _png(folder / "cost-history.png"))
        for n in doc.get("notes") or []:
            parts.append(f'<p class="note">{escape(str(n))}</p>')
        if gains is not None:
            parts.append(f"<h4>gains file <code>{escape(gains.name)}</code></h4><pre>"
                         f"{escape(gains.read_text(encoding='utf-8'))}</pre>")
    return "\n".join(parts)


def _sims_html(c: ReportContent) -> str:
    parts = []
    for title, fig, summary in c.simulations:
        parts.append(f"<h3>{escape(title)}</h3>")
        ise = (summary or {}).get("ise")
        if ise:
            parts.append(_table(["axis", "ISE [rad²·s or m²·s]"],
                                [[escape(k), _num(v)] for k, v in ise.items()]))
        parts.append(_png(fig))
    return "\n".join(parts)


def _verify_html(c: ReportContent) -> str:
    if not c.verifications:
        return ("<p>No verification in this folder (<code>rotortune verify VEHICLE --log LOG "
                "--gains GAINS --out DIR</code> writes <code>verify.json</code> and its "
                "figures).</p>")
    parts = []
    for folder, doc, figures in c.verifications:
        parts.append(f"<h3><code>{escape(folder.relative_to(c.root).as_posix())}</code></h3>")
        if doc is not None:
            parts.append(_value_html(doc))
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
    from rotortune._version import __version__

    sections = [_section("runs", "Runs", _runs_html(c))]
    if c.vehicle_summary is not None:
        sections.append(_section("vehicle", "Vehicle", _vehicle_html(c)))
    if c.fits:
        sections.append(_section("fits", "Unit models", _fits_html(c)))
    if c.noise or c.lag:
        sections.append(_section("noise", "Sensor noise and motor lag", _noise_html(c)))
    if c.tunings:
        sections.append(_section("tuning", "Tuning", _tuning_html(c)))
    if c.simulations:
        sections.append(_section("simulation", "Simulations", _sims_html(c)))
    sections.append(_section("verification", "Verification", _verify_html(c)))
    sections.append(_section("parameters", "Exported parameters", _params_html(c)))
    name = c.vehicle_summary["name"] if c.vehicle_summary else c.root.name
    return _PAGE.substitute(
        title=escape(f"rotortune report: {name}"), root=escape(str(c.root)),
        version=escape(__version__),
        created=escape(datetime.now(timezone.utc).isoformat(timespec="seconds")),
        nav="".join(s[0] for s in sections), body="\n".join(s[1] for s in sections))


def build_report(root: str | Path, out: str | Path | None = None) -> Path:
    """Write the HTML report of the runs under `root` to `out` (default
    ``<root>/report.html``), atomically, and return its path."""
    from rotortune.core.files import write_text_atomic

    c = collect(root)
    out = Path(out) if out is not None else Path(root) / "report.html"
    return write_text_atomic(out, render(c))
