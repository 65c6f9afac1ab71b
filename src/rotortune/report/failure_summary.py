"""Unit out as a `Section`: each single-motor failure, whether it can still hover at full and
empty battery, and the authority left per axis.

Built from `rotortune.sim.failure.failure_report` (what ``rotortune vehicle failure
--json`` prints: `rotortune.airframe.failure.failure_summary` with each case simulated in
hover), for that command and the report.
"""
from __future__ import annotations

from rotortune.report.summary import (
    Column,
    Line,
    Notes,
    Section,
    Table,
    check_mark,
    mark,
    strong,
)
from rotortune.sim.failure import failure_counts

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
    simulated = [c for c in cases if c.get("simulation")]
    if simulated:
        sec.add(survival_line(s), simulation_table(simulated, s.get("gains")))
        why = not_survived(simulated)
        if why:
            sec.add(Notes(why, title="Not survived, and why"))
    return sec.add(Notes(list(s.get("assumptions") or []), title="Assumed"))


def survival_line(s: dict) -> Line:
    """How many of a `failure_report`'s simulated failures it survives at both battery
    levels (`rotortune.sim.failure.failure_counts`), and by what bounds."""
    n = failure_counts(s)
    lost, descent = n["max_height_lost_m"], n["max_descent_m_s"]
    bounds = "" if lost is None else (
        f" (upright, level again, less than {lost:g} m lost, descending slower than "
        f"{descent:g} m/s at the end, the run stable)")
    return Line(strong("Simulated: "), f"survives at both battery levels in {n['survives']} "
                f"of {n['cases']}{bounds}; upright in {n['upright']}, level again in "
                f"{n['level_at_end']}")


def not_survived(cases: list[dict]) -> list[str]:
    """One line per simulated case not survived: the motor, the battery and why."""
    out = []
    for c in cases:
        for battery in ("full", "empty"):
            r = c["simulation"][battery]
            if r.get("survives") is True:
                continue
            rotor = f" {c['rotor']}" if c["rotor"] else ""
            out.append(f"motor {c['motor']} ({c['unit']}{rotor}), {battery} battery: "
                       + ("; ".join(r.get("reasons") or []) or "not judged (a file written "
                                                                 "before survival was)"))
    return out


def _cell(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def simulation_table(cases: list[dict], gains: str | None = None) -> Table:
    """Each failure simulated in hover (`rotortune.sim.failure`), at full and empty battery:
    survived or not, upright or not, level again or not, the largest tilt and the last, the
    height lost, the descent rate at the end, the heading turned."""
    rows = []
    for c in cases:
        for battery in ("full", "empty"):
            r = c["simulation"][battery]
            rows.append([str(c["motor"]), c["unit"], c["rotor"] or "-", battery,
                         check_mark(r.get("survives"), unknown="not judged"),
                         mark(r["upright"], no="NO"), mark(r["level_at_end"], no="NO"),
                         r["status"], _cell(r["max_tilt_deg"], ".1f"),
                         _cell(r["end_tilt_deg"], ".1f"), _cell(r["height_lost_m"], ".2f"),
                         _cell(r.get("descent_end_m_s"), ".2f"),
                         _cell(r["yaw_turned_deg"], ".0f"),
                         _cell(r["yaw_rate_end_deg_s"], ".1f")])
    return Table(["motor", "unit", "rotor", "battery", Column("survives", True),
                  Column("upright", True), Column("level at end", True), "run",
                  Column("max tilt [deg]", True), Column("tilt at end [deg]", True),
                  Column("height lost [m]", True), Column("descent at end [m/s]", True),
                  Column("yawed [deg]", True), Column("yaw rate at end [deg/s]", True)], rows,
                 title="The failure simulated in hover with "
                       + (f"the gains of {gains}" if gains else "the vehicle file's gains"))


__all__ = ["failure_section", "not_survived", "simulation_table", "survival_line"]
