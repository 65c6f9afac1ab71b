"""A design sweep as a `Section`: the variants ranked, with what decided the ranking and what
each design offers (margins, tracking, hover duty, thrust-to-weight, current at hover).

Built from what ``rotortune sweep --json`` prints (``sweep.json``).

Examples
--------
>>> row = {"rank": 1, "variant": "prop-16in", "stable_fraction_lower_95": 0.9851,
...        "stable_fraction": 1.0, "margins_met_fraction": 0.62, "tracking_score": 1.0,
...        "gain_margin_db_min": 7.1, "phase_margin_deg_min": 45.2, "margins_ok": True,
...        "hover_duty_max": 0.705, "thrust_to_weight_empty": 1.85,
...        "thrust_to_weight_full": 2.58, "hover_current_a": 50.4, "gains": {}}
>>> sec = sweep_section({"name": "kruk-propellers", "vehicle": "kruk", "samples": 200,
...                      "budget": 8, "scenario": "full-manoeuvre", "ranking": [row]})
>>> [c.plain() for c in sec.blocks[1].rows[0]][:4]
['1', 'prop-16in', '98.51 %', '62.0 %']
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Section, Table, mark, num, strong


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2f} %"


def sweep_section(s: dict) -> Section:
    """The ranked table of a sweep, best first."""
    rows = s["ranking"]
    sec = Section(f"Sweep {s['name']}: {len(rows)} variants of {s['vehicle']}")
    best = rows[0]["variant"] if rows else "-"
    sec.add(Line(strong(s["name"]), f": best {best}; each tuned (budget {s['budget']}) and "
                 f"checked on {s['samples']} random plants of {s['scenario']}"))
    table = []
    for r in rows:
        table.append([str(r["rank"]), r["variant"], _pct(r["stable_fraction_lower_95"]),
                      num(None if r["margins_met_fraction"] is None
                          else 100 * r["margins_met_fraction"], ".1f") + " %",
                      num(r["tracking_score"], ".3f"), num(r["gain_margin_db_min"], ".1f"),
                      num(r["phase_margin_deg_min"], ".1f"),
                      mark(bool(r["margins_ok"]), "yes", "NO"),
                      num(r["hover_duty_max"], ".3f"), num(r["thrust_to_weight_empty"], ".2f"),
                      num(r["thrust_to_weight_full"], ".2f"), num(r["hover_current_a"], ".1f")])
    sec.add(Table(["rank", "variant", Column("flies, 95 % lower", True),
                   Column("margins met", True), Column("tracking (1: best)", True),
                   Column("GM min [dB]", True), Column("PM min [deg]", True),
                   "tuned margins ok", Column("hover duty max", True),
                   Column("T/W empty", True), Column("T/W full", True),
                   Column("hover current [A]", True)], table,
                  title="Ranked: the check's lower bound, then margins met over the samples, "
                        "then tracking (median ISE over the best variant's)"))
    return sec


__all__ = ["sweep_section"]
