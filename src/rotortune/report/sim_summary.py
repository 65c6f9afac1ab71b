"""A simulation as a `Section`: stability, steps, saturation and the ISE of every axis.

Built from the ``rotortune sim --json`` object, the summary its ``run.json`` keeps, or just
``{"ise": {...}}``, for ``sim``, the demo and the report.
"""
from __future__ import annotations

from rotortune.report.summary import (
    Column,
    Line,
    Notes,
    Section,
    Table,
    ise_unit,
    mark,
    stability,
)


def ise_table(ise: dict) -> Table:
    """The integral of squared error per axis, with its unit."""
    return Table(["axis", Column("ISE", True)],
                 [[a, "unstable" if v is None else f"{v:.4g} {ise_unit(a)}"]
                  for a, v in ise.items()])


def duty_table(min_duty: list, idle_duty: list) -> Table:
    """The lowest duty of every motor over the run beside its idle (spin-min); a motor
    commanded below its idle is marked: its rotor can stop in flight."""
    rows = []
    for m, (low, idle) in enumerate(zip(min_duty, idle_duty)):
        where = mark(False, no="BELOW IDLE") if low < idle - 1e-9 else (
            "at idle" if low <= idle + 1e-6 else "")
        rows.append([str(m), f"{low:.3f}", f"{idle:.3f}", where])
    return Table(["motor", Column("lowest duty", True), Column("idle", True), ""], rows,
                 title="Lowest duty of each motor over the run")


def simulation_section(s: dict, title: str | None = None) -> Section:
    """A simulation summary as a `Section`.

    Parameters
    ----------
    s : dict
        Any of ``vehicle``, ``scenario``, ``plant``, ``stable``, ``status`` and ``reasons``
        (the run's verdict), ``steps``, ``saturated_steps``, ``ise`` (axis -> ISE),
        ``min_duty`` and ``idle_duty`` (per motor) and ``notes``.
    title : str, optional
        Default "VEHICLE: SCENARIO" or "simulation".

    Returns
    -------
    Section
        A line of what ran and whether it stayed stable, the ISE table, each motor's lowest
        duty beside its idle, and the notes.

    Examples
    --------
    >>> s = simulation_section({"vehicle": "Kruk", "scenario": "roll-step", "plant": "roll",
    ...                         "stable": True, "steps": 1600, "saturated_steps": 0,
    ...                         "ise": {"roll": 0.005071, "vertical": None}})
    >>> s.title, s.blocks[0].plain()
    ('Kruk: roll-step', 'Kruk, roll-step on the roll plant: stable, 1600 steps, 0 saturated')
    >>> [[c.plain() for c in row] for row in s.blocks[1].rows]
    [['roll', '0.005071 rad²·s'], ['vertical', 'unstable']]
    >>> s = simulation_section({"stable": False, "status": "oscillating", "steps": 1600,
    ...                         "reasons": ["roll: sustained oscillation, 0.34 rad/s RMS"]})
    >>> s.blocks[0].plain()
    'UNSTABLE: oscillating, 1600 steps, None saturated'
    >>> s.blocks[-1].items
    ['roll: sustained oscillation, 0.34 rad/s RMS']
    >>> s = simulation_section({"min_duty": [0.155, 0.4, 0.1], "idle_duty": [0.155, 0.13, 0.13]})
    >>> [[c.plain() for c in row] for row in s.blocks[0].rows]
    [['0', '0.155', '0.155', 'at idle'], ['1', '0.400', '0.130', ''],
     ['2', '0.100', '0.130', 'BELOW IDLE']]
    """
    named = s.get("vehicle") and s.get("scenario")
    sec = Section(title or (f"{s['vehicle']}: {s['scenario']}" if named else "simulation"))
    if "stable" in s:
        what = f"{s['vehicle']}, {s['scenario']} on the {s.get('plant')} plant: " if named else ""
        sec.add(Line(what, stability(bool(s["stable"]), s.get("status")),
                     f", {s.get('steps')} steps, {s.get('saturated_steps')} saturated"))
    if s.get("ise"):
        sec.add(ise_table(s["ise"]))
    if s.get("min_duty") and s.get("idle_duty"):
        sec.add(duty_table(s["min_duty"], s["idle_duty"]))
    return sec.add(Notes(list(s.get("reasons") or []) + list(s.get("notes") or [])))


__all__ = ["duty_table", "ise_table", "simulation_section"]
