"""A unit model at one operating point (``rotortune model eval``) as a `Section`.

Built from `rotortune.propulsion.query.model_point`, what ``model eval --json`` prints.

Examples
--------
>>> s = point_section({"kind": "single", "family": "polynomial", "duty": [0.6],
...                    "voltage_v": 23.1, "thrust_n": 7.04, "torque_nm": 0.14,
...                    "current_a": None, "rpm": None, "extrapolated": False, "reasons": []})
>>> print(s.blocks[0].plain())
single unit (polynomial) at duty 0.6, 23.1 V: measured on the bench (no extrapolation)
>>> [[c.plain() for c in row] for row in s.blocks[1].rows][2:]
[['current [A]', 'not modelled'], ['rotor speed [rpm]', 'no speed sensor on the bench']]
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table


def point_section(p: dict) -> Section:
    """The outputs of a unit model at one point, and every way the point extrapolates."""
    duty = "/".join(f"{d:g}" for d in p["duty"])
    where = ("beyond the bench data (extrapolated)" if p["extrapolated"]
             else "measured on the bench (no extrapolation)")

    def value(v, fmt=".4g", missing="not modelled") -> str:
        return missing if v is None else format(v, fmt)

    rpm = p.get("rpm")
    rows = [["thrust [N]", value(p["thrust_n"])], ["torque [N·m]", value(p["torque_nm"])],
            ["current [A]", value(p["current_a"])],
            ["rotor speed [rpm]", "no speed sensor on the bench" if rpm is None else
             "/".join("-" if r is None else f"{r:.0f}" for r in rpm)]]
    sec = Section(f"unit model at duty {duty}, {p['voltage_v']:g} V")
    sec.add(Line(f"{p['kind']} unit ({p['family']}) at duty {duty}, {p['voltage_v']:g} V: "
                 f"{where}"))
    sec.add(Table(["output", Column("value", True)], rows))
    if p["reasons"]:
        sec.add(Notes(list(p["reasons"]), title="extrapolated"))
    return sec
