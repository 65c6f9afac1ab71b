"""The demo's result as `Section` s: every step's summary and the stock-against-tuned outcome.

Built from ``demo.json`` (`rotortune.pipeline.demo.run_demo`'s result; ``rotortune demo
--json``), for the terminal after a demo and for the report of a demo folder.
"""
from __future__ import annotations

from pathlib import Path

from rotortune.report.bench_summary import fit_section, lag_line
from rotortune.report.log_summary import calibration_line
from rotortune.report.summary import Column, Line, Notes, Section, Table, code, ise_unit, mark
from rotortune.report.tuning_summary import margins_ok
from rotortune.report.vehicle_summary import vehicle_section
from rotortune.report.verdict import verdict_section

AXES = ("roll", "pitch", "yaw", "vertical")


def _change(before, after) -> str:
    if before is None or after is None or before == 0:
        return "-"
    return f"{100 * (after / before - 1):+.0f} %"


def _ise(v, axis: str) -> str:
    return "unstable" if v is None else f"{v:.4g} {ise_unit(axis)}"


def result_section(d: dict) -> Section:
    """The outcome: the full manoeuvre's ISE on the calibrated vehicle with the flight
    stack's stock gains against the tuned ones, whether the margins hold, the re-tune's
    notes.

    Examples
    --------
    >>> s = result_section({"firmware": "px4", "tuning": {"wall_s": 30.0,
    ...                                                   "robust_set": ["a", "b", "c"]},
    ...                     "retuning": {"wall_s": 12.0}, "full_manoeuvre_ise": {
    ...                         "stock_gains": {"roll": 0.02, "vertical": 0.5},
    ...                         "tuned_gains": {"roll": 0.01, "vertical": 0.4}}})
    >>> print(s.blocks[0].title)
    full manoeuvre on the calibrated vehicle, ISE (noise seed 1); tuned in 42 s
    over 3 plant variations
    >>> [[c.plain() for c in row] for row in s.blocks[0].rows]
    [['roll', '0.02 rad²·s', '0.01 rad²·s', '-50 %'],
     ['vertical', '0.5 m²·s', '0.4 m²·s', '-20 %']]
    """
    ise = d["full_manoeuvre_ise"]
    stock, tuned = ise["stock_gains"], ise["tuned_gains"]
    seconds = sum((d.get(k) or {}).get("wall_s") or 0.0 for k in ("tuning", "retuning"))
    variations = len((d.get("tuning") or {}).get("robust_set") or [])
    sec = Section("tuning")
    sec.add(Table(["axis", *(Column(c, True) for c in (
        f"{d['firmware']} stock gains", "tuned gains", "change"))],
        [[a, _ise(stock.get(a), a), _ise(tuned.get(a), a), _change(stock.get(a), tuned.get(a))]
         for a in AXES if a in stock],
        title=f"full manoeuvre on the calibrated vehicle, ISE (noise seed 1); tuned in "
              f"{seconds:.0f} s over {variations} plant variations"))
    retuning = d.get("retuning") or {}
    ok = margins_ok(retuning.get("loops") or {})
    if ok is not None:
        sec.add(Line("margins GM >= 6 dB and PM >= 45 deg on every loop: ", mark(ok)))
    return sec.add(Notes(list(retuning.get("notes") or []), kind="note"))


def demo_verdict(d: dict) -> Section:
    """The verdict of the demo's result: its exported parameter file, and the checks of the
    re-tune that made it (the first tuning's cost rises called out too).

    Examples
    --------
    >>> ok = {"inner": {"ok": True}, "outer": {"ok": True}}
    >>> s = demo_verdict({"out": "demo", "firmware": "px4",
    ...                   "export": {"path": "demo/gains.params"},
    ...                   "tuning": {"stages": [{"name": "yaw.rate", "cost_start": 1.0,
    ...                                          "cost": 1.5}]},
    ...                   "retuning": {"structure": "px4", "robust_set": ["a"],
    ...                                "loops": {"yaw": {"gains": {"MC_YAWRATE_P": 0.3},
    ...                                                  "margins": ok}},
    ...                                "stages": [{"name": "merged", "cost_start": 2.0,
    ...                                            "cost": 1.0, "stable_everywhere": True}]}})
    >>> print("\\n".join(b.plain() for b in s.blocks[:3]))
    The demo's re-tune of the calibrated vehicle (demo/tuning-report-calibrated/): the gains
    it exported.
    load into the flight controller: demo/gains.params (px4 parameter file, exported from
    gains.yaml)
    verdict: every check made passed; not checked: idle / minimum duty (not a full pass)
    >>> s.blocks[-1].items
    ['yaw.rate (tuning-report/): the cost ROSE from 1 to 1.5 (+50 %): the tuned gains score
      worse than the ones the stage started from']
    """
    out = Path(str(d.get("out", ".")))
    return verdict_section(
        d.get("retuning"), gains=str(out / "gains.yaml"),
        exported=(d.get("export") or {}).get("path"),
        about=f"The demo's re-tune of the calibrated vehicle "
              f"({(out / 'tuning-report-calibrated').as_posix()}/): the gains it exported.",
        other_stages=[("tuning-report/", (d.get("tuning") or {}).get("stages") or [])])


def demo_sections(d: dict) -> list[Section]:
    """Everything the demo found, in the order it ran: the unit models, noise and lag, the
    vehicle, the verification, the outcome, the verdict, and where the outputs are."""
    sections = [fit_section(s, f"unit model: {unit}") for unit, s in d["fits"].items()]
    noise = Section("sensor noise and motor lag")
    noise.add(Line("sensors.noise: " + ", ".join(f"{k}: {v:.3g}" for k, v in d["noise"].items())),
              lag_line(d["lag"]))
    sections += [noise, vehicle_section(d["summary"])]
    if (d.get("verify") or {}).get("calibration"):
        sections.append(Section("verification on the stand (synthetic log of a \"true\" "
                                "vehicle)", [calibration_line(d["verify"])]))
    sections += [result_section(d), demo_verdict(d)]
    f = d.get("failure")
    if f:
        survived = (f"survives at both battery levels in {f['survives']} of {f['cases']}"
                    if "survives" in f else "survival not judged (a demo.json written before "
                    "it was)")
        bounds = "" if f.get("max_height_lost_m") is None else (
            f" (upright, level again, less than {f['max_height_lost_m']:g} m lost, descending "
            f"slower than {f['max_descent_m_s']:g} m/s at the end, the run stable)")
        sections.append(Section("one motor out (tuned gains)", [Line(
            f"each single-motor failure simulated in hover: {survived}{bounds}; upright in "
            f"{f['upright']}, level again in {f['level_at_end']} (",
            code(f"{d['out']}/failure.json"), "; the report lists each case and why one is "
            "not survived)")]))
    out = Section("outputs")
    out.add(Line(f"{d['firmware']} parameters: ", code(d["export"]["path"])))
    if d.get("report"):
        out.add(Line("report: ", code(d["report"])))
    out.add(Line("all outputs in ", code(f"{d['out']}/"), " (gains.yaml, verify/, "
                 "tuning-report*/, figures/, models/)"))
    sections.append(out)
    return sections


__all__ = ["demo_sections", "demo_verdict", "result_section"]
