"""The proposed gyro filters as a `Section`: the parameters with their reasons, each unit's
rotor frequencies at hover, and the margins without them, with each group (notches,
low-pass) alone and with all.

Built from `rotortune.tuning.filters.propose_filters` (what ``rotortune filters --json``
prints).
"""
from __future__ import annotations

from rotortune.report.summary import Column, Notes, Section, Table, mark, num


def _hz(values) -> str:
    return "-" if not values else "/".join(f"{v:.0f}" for v in values)


def filters_section(p: dict) -> Section:
    """`propose_filters` output as a `Section`.

    Examples
    --------
    >>> p = {"vehicle": "X", "firmware": "px4",
    ...      "parameters": {"IMU_GYRO_NF0_FRQ": 103.3}, "reasons": {"IMU_GYRO_NF0_FRQ": "r"},
    ...      "units": {"front": {"hover_rotor_hz": [107.1], "blade_pass_hz": [214.2]}},
    ...      "margins": {"roll": {"inner": {
    ...          "without": {"phase_margin_deg": 43.7, "gain_margin_db": 9.0, "ok": False},
    ...          "with": {"phase_margin_deg": 43.5, "gain_margin_db": 8.9, "ok": False}}}},
    ...      "notes": []}
    >>> s = filters_section(p)
    >>> [c.plain() for c in s.blocks[0].rows[0]]
    ['IMU_GYRO_NF0_FRQ', '103.3', 'r']
    >>> [c.plain() for c in s.blocks[2].rows[0]]
    ['roll inner', '9.0', '8.9', '43.7', '43.5', '-0.2', '-', 'NO']
    """
    sec = Section(f"{p['vehicle']}: gyro filters ({p['firmware']})")
    sec.add(Table(["parameter", Column("value", True), "why"],
                  [[k, num(v, "g"), p["reasons"].get(k, "")]
                   for k, v in p["parameters"].items()], title="Proposed parameters"))
    sec.add(Table(["unit", Column("rotor at hover [Hz]", True), Column("blade pass [Hz]", True)],
                  [[n, _hz(u["hover_rotor_hz"]), _hz(u["blade_pass_hz"])]
                   for n, u in p["units"].items()], title="Rotors at hover, full battery"))
    groups = [g for g in ("notches", "low-pass", "esc-rpm") if g in (p.get("groups") or {})]
    rows = []
    for loop, parts in p["margins"].items():
        for part, m in parts.items():
            a, b = m["without"], m["with"]

            def cost(key, run, a=a, m=m):
                x, y = a.get(key), (m.get(run) or {}).get(key)
                return None if x is None or y is None else y - x

            rows.append([f"{loop} {part}", num(a.get("gain_margin_db"), ".1f"),
                         num(b.get("gain_margin_db"), ".1f"),
                         num(a.get("phase_margin_deg"), ".1f"),
                         num(b.get("phase_margin_deg"), ".1f"),
                         *(num(cost("phase_margin_deg", g), "+.1f") for g in groups),
                         num(cost("phase_margin_deg", "with"), "+.1f"),
                         num(cost("delay_margin_s", "with"), "+.3f"),
                         mark(bool(b.get("ok")), no="NO")])
    sec.add(Table(["loop", *(Column(c, True) for c in (
        "GM without [dB]", "GM with [dB]", "PM without [deg]", "PM with [deg]",
        *(f"PM cost, {g}{' if on' if g == 'esc-rpm' else ''} [deg]" for g in groups),
        "PM cost [deg]", "delay margin cost [s]",
        "margins met with"))], rows,
        title="What the filters cost: margins of the loop the kernel runs, without them, "
              "with each group alone and with all"))
    return sec.add(Notes(list(p.get("notes") or [])))


__all__ = ["filters_section"]
