"""Firmware parameters as `Section` s: an export's thrust curve and a parameter file's values.

Built from ``Export.to_dict()`` (``rotortune export --json``) and the ``rotortune params
--json`` object, with each parameter's documented range and meaning.
"""
from __future__ import annotations

from pathlib import Path

from rotortune.core.firmware_params import spec
from rotortune.report.summary import Column, Line, Notes, Section, Span, Table, code, mark


def export_section(d: dict) -> Section:
    """An export: the global thrust curve's remaining error per unit, the derivation's notes,
    range warnings and the files written."""
    fit = d["derived"]["thrust_curve"]
    sec = Section(f"{d['firmware']} parameters")
    sec.add(Table(["unit", "kind", *(Column(c, True) for c in (
        "RMS", "max", f"own {fit['parameter']}"))],
        [[u["unit"], u["kind"], f"{u['rms_n']:.3f} N ({u['rms_pct']:.1f} %)",
          f"{u['max_n']:.3f} N ({u['max_pct']:.1f} %)", f"{u['own_value']:.3f}"]
         for u in fit["units"]],
        title=f"{fit['parameter']} = {fit['value']:.3f}: remaining error per unit"))
    sec.add(Notes(list(d["derived"].get("notes") or [])),
            Notes(list(d.get("warnings") or []), kind="warning"))
    return sec.add(Line(f"{len(d['params'])} parameters written to ", code(d["file"]),
                        *((", motor matrix script to ", code(d["script"])) if d.get("script")
                          else ())))


def params_section(d: dict) -> Section:
    """A parameter file's values (``params --json``), with each known parameter's range and
    meaning, and those outside their range marked.

    Examples
    --------
    >>> s = params_section({"file": "tuned.params", "firmware": "px4", "count": 3,
    ...                     "params": {"MC_ROLLRATE_P": 0.15, "MC_PITCHRATE_P": 9.0},
    ...                     "outside_range": ["MC_PITCHRATE_P"]})
    >>> s.title, s.blocks[0].title
    ('parameters of tuned.params', 'tuned.params: px4, 3 parameters, 2 known to rotortune')
    >>> [c.plain() for c in s.blocks[0].rows[0]]
    ['MC_PITCHRATE_P', '9', '[0.01, 0.6]',
     'pitch rate proportional gain (normalised torque per rad/s) [OUTSIDE RANGE]']
    """
    firmware, params = d["firmware"], d["params"]
    outside = set(d.get("outside_range") or [])
    known = [k for k in params if spec(firmware, k) is not None]
    rows = []
    for k in sorted(params):
        s = spec(firmware, k)
        meaning: list[str | Span] = [] if s is None else [s.description]
        if k in outside:
            meaning.append(mark(False, no=" [OUTSIDE RANGE]"))
        rows.append([k, f"{params[k]:g}", "" if s is None else s.range_text(), Line(*meaning)])
    title = (f"{Path(d['file']).name}: {firmware}, {d['count']} parameters, {len(known)} known "
             "to rotortune")
    return Section(f"parameters of {Path(d['file']).name}").add(
        Table(["name", Column("value", True), "range", "description"], rows, title=title))


__all__ = ["export_section", "params_section"]
