"""What a folder of rotortune runs holds, found for the report: runs, vehicle, fits, tunings...

`collect` finds a folder's runs through their ``run.json`` manifests and the files each
command writes (a ``rotortune demo`` folder, or any folder of runs) for `report.html`.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from rotortune.airframe.effectiveness import summarize
from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.core.runs import find_runs, stale_inputs
from rotortune.report.charts import Trace
from rotortune.sim.channels import AXES, PLANT_AXES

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
    demo: dict | None = None                           # demo.json, in a demo folder
    tunings: list = field(default_factory=list)        # (folder, tuning.json dict, gains path)
    #: (title, figure | None, summary dict | None, Trace | None: the trajectory drawn)
    simulations: list = field(default_factory=list)
    verifications: list = field(default_factory=list)  # (folder, verify.json dict | None, figures)
    params: list = field(default_factory=list)         # parameter files
    failures: list = field(default_factory=list)       # (failure.json path, its dict)
    checks: list = field(default_factory=list)         # (check.json path, its dict, figure)
    filters: list = field(default_factory=list)        # (filters.json path, its dict, figures)
    #: parameter file -> the gains file it was exported from (the one here when its
    #: content matches the header's sha256, else the header's path), both resolved
    exported_from: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def exported(self, gains: Path | None) -> Path | None:
        """The newest parameter file exported from `gains` (`exported_from`), or None."""
        if gains is None:
            return None
        made = [p for p, g in self.exported_from.items() if g == gains.resolve()]
        return max(made, key=lambda p: p.stat().st_mtime) if made else None

    def flown(self) -> tuple | None:
        """The tuning whose gains are to fly, as an entry of `tunings`: the demo's re-tune
        (the gains it exported), else the newest tuning with an exported parameter file,
        else the newest tuning; None without any."""
        if not self.tunings:
            return None
        export = ((self.demo or {}).get("export") or {}).get("path")
        if export:
            gains = self.exported_from.get(Path(export).resolve())
            for t in self.tunings:
                if gains is not None and t[2] is not None and gains == t[2].resolve():
                    return t
        with_export = [t for t in self.tunings if self.exported(t[2]) is not None]
        pool = with_export or self.tunings
        return max(pool, key=lambda t: (t[0] / "tuning.json").stat().st_mtime)

    def sections(self) -> dict:
        """Counts per section (the ``--json`` summary of ``rotortune report``)."""
        return {"runs": len(self.runs), "vehicle": self.vehicle_summary is not None,
                "fits": len(self.fits), "noise": len(self.noise), "tunings": len(self.tunings),
                "simulations": len(self.simulations),
                "verifications": len(self.verifications), "params": len(self.params),
                "failures": len(self.failures), "checks": len(self.checks),
                "filters": len(self.filters)}


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


_GAINS_LINE = re.compile(r"^#\s*gains (.+) sha256 ([0-9a-f]{64})\s*$")


def exported_gains(params_file: Path) -> tuple[Path, str] | None:
    """The gains file a parameter file was exported from, as `rotortune.export` writes it
    in the header (``# gains PATH sha256 HEX``): (resolved path, sha256), or None.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     f = Path(tmp) / "gains.params"
    ...     _ = f.write_text("# rotortune export for px4: Kruk\\n# gains /d/gains.yaml sha256 "
    ...                      + "ab" * 32 + "\\n1\\t1\\tMC_ROLL_P\\t6.5\\t9\\n")
    ...     path, sha = exported_gains(f)
    >>> path.name, sha[:4]
    ('gains.yaml', 'abab')
    """
    try:
        with open(params_file, encoding="utf-8", errors="replace") as fh:
            for text in fh:
                if not text.startswith("#"):
                    break
                m = _GAINS_LINE.match(text.strip())
                if m:
                    return Path(m.group(1)).resolve(), m.group(2)
    except OSError:
        return None
    return None


def _read_json(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _hidden(path: Path, root: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(root).parts)


def collect(root: str | Path) -> ReportContent:
    """Find the runs under `root` and what each left behind.

    Examples
    --------
    A folder holding one tuning report and the gains file beside it:

    >>> import json, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     folder = Path(tmp) / "gains-report"
    ...     folder.mkdir()
    ...     _ = (folder / "tuning.json").write_text(json.dumps({"stages": [
    ...         {"name": "roll.rate", "scenario": "roll-step", "cost_start": 2.5, "cost": 1.25}]}))
    ...     _ = (Path(tmp) / "gains.yaml").write_text("controller: {}\\n")
    ...     c = collect(tmp)
    ...     print(c.sections())
    ...     print(c.tunings[0][1]["stages"][0]["cost"], c.tunings[0][2].name)
    {'runs': 0, 'vehicle': False, 'fits': 0, 'noise': 0, 'tunings': 1, 'simulations': 0,
     'verifications': 0, 'params': 0, 'failures': 0, 'checks': 0, 'filters': 0}
    1.25 gains.yaml
    """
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
            made = exported_gains(p)
            if made is not None:
                path, sha = made
                local = [g for g in files if g.suffix in (".yaml", ".yml")
                         and (g.resolve() == path or g.name == path.name)]
                # the gains file itself when it is here (moved folders: by content)
                c.exported_from[p.resolve()] = next(
                    (g.resolve() for g in local if _sha256(g) == sha), path)
        elif p.name == "failure.json":  # rotortune vehicle failure --json
            doc = _read_json(p)
            if isinstance(doc, dict) and isinstance(doc.get("cases"), list):
                c.failures.append((p, doc))
            else:
                c.notes.append(f"{p}: not the JSON rotortune vehicle failure writes")
        elif p.name == "check.json":  # rotortune check
            doc = _read_json(p)
            if isinstance(doc, dict) and "stable_fraction_lower_95" in doc:
                fig = p.parent / "histograms.png"
                c.checks.append((p, doc, fig if fig.is_file() else None))
            else:
                c.notes.append(f"{p}: not the certificate rotortune check writes")
        elif p.name == "filters.json":  # rotortune filters --json (and the demo's)
            doc = _read_json(p)
            if isinstance(doc, dict) and isinstance(doc.get("parameters"), dict) \
                    and isinstance(doc.get("margins"), dict):
                figure = (doc.get("vibration") or {}).get("figure")
                figs = [f for f in [p.parent / "spectrogram.png",
                                    Path(figure) if figure else None]
                        if f is not None and f.is_file()]
                c.filters.append((p, doc, list(dict.fromkeys(figs))))
            else:
                c.notes.append(f"{p}: not the JSON rotortune filters writes")
        elif p.name == "demo.json" and c.demo is None:
            c.demo = _read_json(p)
            c.lag = (c.demo or {}).get("lag")
    _simulations(c, files)
    if not (c.runs or c.vehicle_summary or c.fits or c.tunings or c.verifications
            or c.params or c.failures or c.checks or c.filters):
        raise InputError("no rotortune outputs found here (run.json, demo.json, tuning.json, "
                         "verify.json, a .params file): give the folder of a 'rotortune demo "
                         "--out DIR' or of other runs", file=root)
    return c


def _vehicle(c: ReportContent, files: list[Path]) -> None:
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
            c.vehicle_summary = summarize(c.vehicle).to_dict()
        return
    for p in files:  # no loadable vehicle file: the summary alone still says a lot
        if p.name == "vehicle-summary.json":
            c.vehicle_summary = _read_json(p)
            return


def _fits(c: ReportContent, files: list[Path]) -> None:
    summaries: dict = {}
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
    """The gains file written with the tuning report in `folder`: by the manifests (the
    tuning's own run, or the step of a run that wrote both, as the demo's tune and re-tune
    steps do), else beside it by name (``X-report/`` and ``X.yaml``)."""
    folder = folder.resolve()
    for run_folder, doc in c.runs:
        run_folder = run_folder.resolve()
        # the tuning's own run: all its outputs; another run: the step that wrote here
        steps = [doc] if run_folder == folder else list((doc.get("steps") or {}).values())
        for step in steps:
            outs = [(run_folder / o["path"]).resolve() for o in step.get("outputs") or []
                    if isinstance(o, dict) and "path" in o]
            if run_folder != folder and not any(p.parent == folder for p in outs):
                continue
            for p in outs:
                if p.suffix in (".yaml", ".yml") and p.parent != folder and p.is_file():
                    return p
    if folder.name.endswith("-report"):
        guess = folder.with_name(folder.name[:-len("-report")] + ".yaml")
        if guess.is_file():
            return guess
    return None


def _trace(csv: Path, axes, inner_only=False, idle=None) -> Trace | None:
    """The `Trace` of a trajectory CSV that is there, with axes that are axes."""
    if not csv.is_file() or not isinstance(axes, (list, tuple)) or not axes \
            or any(a not in AXES for a in axes):
        return None
    if isinstance(idle, (list, tuple, np.ndarray)):  # one per motor: the lowest drawn
        idle = min(idle) if len(idle) and all(isinstance(x, (int, float, np.floating))
                                              for x in idle) else None
    return Trace(csv, tuple(axes), bool(inner_only),
                 float(idle) if isinstance(idle, (int, float)) else None)


def stage_trace(folder: Path, doc: dict, stage: str) -> Trace | None:
    """The trajectory a tuning report folder holds of one stage (``stand`` for the stand),
    as ``tuning.json``'s ``traces`` describe it; None for a folder without (older ones)."""
    t = (doc.get("traces") or {}).get(stage)
    if not isinstance(t, dict) or not isinstance(t.get("csv"), str):
        return None
    return _trace(folder / Path(t["csv"]).name, t.get("axes"), t.get("inner_only"),
                  t.get("idle_duty"))


def _simulations(c: ReportContent, files: list[Path]) -> None:
    for folder, doc in c.runs:
        fig, csv = folder / "trajectory.png", folder / "trajectory.csv"
        if doc.get("command") == "sim" and (fig.is_file() or csv.is_file()):
            a = doc.get("arguments", {})
            s = doc.get("summary") or {}
            # the axes the run tracks are those its ISE is of
            axes = list(s.get("ise") or ()) or list(PLANT_AXES.get(a.get("plant") or "", ()))
            c.simulations.append((f"{a.get('vehicle')}: {a.get('scenario')} ({folder.name})",
                                  fig if fig.is_file() else None, s or None,
                                  _trace(csv, axes, idle=s.get("idle_duty"))))
    ise = (c.demo or {}).get("full_manoeuvre_ise") or {}
    firmware = (c.demo or {}).get("firmware", "the firmware")
    idle = getattr(c.vehicle, "idle_duty", None)  # the demo's vehicle, when loadable
    for p in files:
        if p.parent.name == "figures" and p.name.startswith("full-manoeuvre"):
            # demo.json's tuned ISE is on the calibrated vehicle, as the tuned-gains figure
            # is; the stock-gains figure is on the nominal vehicle (its own ISE, when this
            # demo.json has it), and the stock-against-tuned table goes with it; each run's
            # trajectory is beside the figures folder
            kind = "tuned" if "tuned" in p.name else "stock"
            trace = _trace(p.parent.parent / f"full-manoeuvre-{kind}.csv", AXES, idle=idle)
            if kind == "tuned":
                c.simulations.append(("full manoeuvre with the tuned gains, calibrated vehicle",
                                      p, {"ise": ise["tuned_gains"]} if ise else None, trace))
            else:
                own = ise.get("stock_gains_nominal")
                c.simulations.append((
                    f"full manoeuvre with {firmware}'s stock gains (the firmware's defaults, "
                    "untuned), nominal vehicle", p,
                    {"stock": True, **({"ise": own} if own else {})}, trace))


__all__ = ["PARAM_SUFFIXES", "ReportContent", "collect", "stage_trace"]
