"""Unit out as a `Section`: each single-motor failure, whether it can still hover at full and
empty battery, and the authority left per axis.

Built from `rotortune.airframe.failure.failure_summary` (what ``rotortune vehicle failure
--json`` prints), for that command and the report.
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table, mark, strong

AXES = ("roll", "pitch", "yaw")


def _least(point: dict, axis: str) -> float | None:
    a = point["authority_nm"][axis]
    if a["negative"] is None or a["positive"] is None:
        return None
    return min(abs(a["negative"]), abs(a["positive"]))


def _left(case_point: dict, nominal: dict, axis: str) -> str:
    """The authority left (the weaker way) as N·m and a share of the nominal vehicle's."""
    got = _least(case_point, axis)
    if got is None:
        return "none"
    full = min(abs(nominal[axis]["negative"] or 0.0), abs(nominal[axis]["positive"] or 0.0))
    share = f" ({100.0 * got / full:.0f} %)" if full > 0 else ""
    return f"{got:.2f}{share}"


def failure_section(s: dict) -> Section:
    """The failure cases as a `Section`: one row per failed motor.

    Examples
    --------
    >>> from rotortune.airframe.vehicle import load_vehicle
    >>> from rotortune.airframe.failure import failure_summary
    >>> sec = failure_section(failure_summary(load_vehicle("kruk"), unit="front-right"))
    >>> sec.blocks[0].plain()
    'Kruk: 1 motor failure checked, hovers at both battery levels in 1 (yaw held)'
    >>> [c.plain() for c in sec.blocks[1].rows[0]][:6]
    ['2', 'front-right', '-', 'yes', 'yes', 'yes']
    """
    cases, nominal = s["cases"], s["nominal_authority_nm"]
    both = [c for c in cases if c["battery_full"]["hover"] and c["battery_empty"]["hover"]]
    sec = Section(f"{s['vehicle']}: one motor out")
    sec.add(Line(strong(f"{s['vehicle']}: "), f"{len(cases)} motor failure"
                 f"{'s' if len(cases) != 1 else ''} checked, hovers at both battery levels in "
                 f"{len(both)} (yaw held)"))
    rows = []
    for c in cases:
        full, empty = c["battery_full"], c["battery_empty"]
        rows.append([str(c["motor"]), c["unit"], c["rotor"] or "-",
                     mark(full["hover"], no="NO"), mark(empty["hover"], no="NO"),
                     mark(empty["hover_yawing"], no="NO"),
                     *(_left(full, nominal, a) for a in AXES)])
    sec.add(Table(["motor", "unit", "rotor", Column("hovers, full", True),
                   Column("hovers, empty", True), Column("hovers yawing, empty", True),
                   *(Column(f"{a} left [N·m]", True) for a in AXES)], rows,
                  title="Each motor out (authority: the weaker way, share of the nominal)"))
    return sec.add(Notes(list(s.get("assumptions") or []), title="Assumed"))


__all__ = ["failure_section"]
