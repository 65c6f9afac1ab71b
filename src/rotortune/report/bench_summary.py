"""Bench results as `Section` s: a unit model's fit, sensor noise, motor lag.

Built from the dicts the commands print with ``--json`` (``bench fit``, ``bench noise``,
``bench lag``) and the files they write (``noise.yaml``), for the terminal and the report.
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table, code, num, quantity

#: fitted output, key suffix of its errors, unit shown
FIT_OUTPUTS = (("thrust", "n", "N"), ("torque", "nm", "N·m"), ("current", "a", "A"))


def fit_section(s: dict, title: str | None = None) -> Section:
    """A unit model's fit summary (the ``bench fit --json`` object) as a `Section`.

    Parameters
    ----------
    s : dict
        Holds ``kind``, ``family``, ``rows``, ``voltages_v``, per output (``thrust``,
        ``torque``, ``current``) its errors or None; ``validity``, ``candidates`` and
        ``assumptions`` when known.
    title : str, optional
        Default "unit model: KIND".

    Returns
    -------
    Section
        The model and its bench points, the error table (RMSE, R², max error,
        leave-one-voltage-out RMSE), the validity box, the candidate families and the
        import notes and assumptions.

    Examples
    --------
    >>> s = fit_section({"kind": "single", "family": "polynomial", "rows": 63,
    ...                  "voltages_v": [21.0, 23.1, 25.2],
    ...                  "thrust": {"rmse_n": 0.0546, "r2": 0.99993, "max_err_n": 0.145,
    ...                             "lovo_rmse_n": 0.127}})
    >>> s.title, s.blocks[0].plain()
    ('unit model: single', 'single unit, polynomial model: 63 bench points at 21, 23.1, 25.2 V')
    >>> [c.plain() for c in s.blocks[1].rows[0]]
    ['thrust', '0.0546 N', '0.99993', '0.145 N', '0.127 N']
    >>> lag_line({"rise_s": 0.06, "fall_s": 0.09}).plain()
    'motor lag: rise 60.0 ms, fall 90.0 ms (first order, from the ESC step test)'
    """
    volts = ", ".join(f"{v:g}" for v in s.get("voltages_v") or [])
    sec = Section(title or f"unit model: {s.get('kind')}")
    sec.add(Line(f"{s.get('kind')} unit, {s.get('family')} model: {num(s.get('rows'))} bench "
                 f"points at {volts} V"))
    rows = []
    for name, sfx, unit in FIT_OUTPUTS:
        e = s.get(name)
        if e:
            rows.append([name, quantity(e.get(f"rmse_{sfx}"), unit), num(e.get("r2"), ".5f"),
                         quantity(e.get(f"max_err_{sfx}"), unit),
                         quantity(e.get(f"lovo_rmse_{sfx}"), unit)])
    sec.add(Table(["output", *(Column(c, True) for c in (
        "RMSE", "R²", "max error", "leave-one-voltage-out RMSE"))], rows))
    v = s.get("validity")
    if v:
        sec.add(Line("validity box: " + ", ".join(
            f"{n} {lo:.3g}..{hi:.3g}" for n, lo, hi in zip(v["inputs"], v["lower"], v["upper"]))))
    if s.get("candidates"):
        sec.add(Line("candidates: " + ", ".join(
            f"{c['family']} {c['heldout_rmse_n']:.4g} N" + (" (chosen)" if c.get("chosen") else "")
            for c in s["candidates"])))
    assumptions = list(s.get("assumptions") or [])
    warnings = [a.replace("warning: ", "", 1) for a in assumptions if "warning: " in a]
    if warnings:  # in front, not only folded among the notes
        sec.add(Notes(warnings, kind="warning"))
    sec.add(Notes(assumptions, title="import notes and assumptions", folded=True))
    return sec


def _levels(d: dict) -> list[dict]:
    """Throttle levels as ``{"signal": {...}, "samples", "std"}``, from either shape: the
    ``bench noise --json`` object or ``noise.yaml`` (signal keys beside the numbers)."""
    if "by_throttle" in d:
        return list(d["by_throttle"] or [])
    return [{"signal": {k: v for k, v in lv.items() if k not in ("samples", "std")},
             "samples": lv.get("samples"), "std": lv.get("std") or {}}
            for lv in d.get("noise_by_throttle") or []]


def noise_section(d: dict, source: str | None = None) -> Section:
    """A noise estimate as a `Section`: the vehicle file's ``sensors.noise``, the standard
    deviation of every channel and per throttle level, and the notes.

    Parameters
    ----------
    d : dict
        The ``bench noise --json`` object or a ``noise.yaml`` document.
    source : str, optional
        Where it came from (default the object's ``file`` or ``source``).
    """
    source = source or d.get("file") or d.get("source")
    sec = Section("sensor noise")
    if source:
        sec.add(Line("from ", code(source), ": standard deviations for the vehicle file's ",
                     code("sensors.noise")))
    noise = (d.get("sensors") or {}).get("noise") or {}
    sec.add(Table(["channel", Column("std (SI)", True)], [[k, num(v)] for k, v in noise.items()],
                  title="sensors.noise"))
    std = d.get("std") or (d.get("noise_overall") or {}).get("std")
    if std:
        sec.add(Table(["channel", Column("std (SI)", True)], [[k, num(v)] for k, v in std.items()],
                      title="Every channel, all levels pooled"))
    levels = _levels(d)
    if levels:
        signals, chans = list(levels[0]["signal"]), list(levels[0]["std"])
        sec.add(Table([Column(n, True) for n in (*signals, "samples", *chans)],
                      [[*(num(lv["signal"].get(k), "g") for k in signals), num(lv["samples"]),
                        *(num(lv["std"].get(k)) for k in chans)] for lv in levels],
                      title="By throttle level"))
    return sec.add(Notes(list(d.get("notes") or [])))


def _ms(seconds) -> str:
    return "-" if seconds is None else f"{seconds * 1000:.1f} ms"


def lag_line(d: dict) -> Line:
    """Rise, fall (and dead) time of a motor-lag fit, in ms."""
    dead = f", dead time {_ms(d['dead_s'])}" if "dead_s" in d else ""
    return Line(f"motor lag: rise {_ms(d.get('rise_s'))}, fall {_ms(d.get('fall_s'))}{dead} "
                "(first order, from the ESC step test)")


def lag_section(d: dict) -> Section:
    """A motor-lag fit (the ``bench lag --json`` object) as a `Section`: the medians, every
    fitted step (time, direction, time constant, dead time) and the notes.

    Examples
    --------
    >>> sec = lag_section({"rise_s": 0.04, "fall_s": 0.065, "dead_s": 0.025, "steps": 1,
    ...                    "step_fits": [{"t0_s": 0.5, "direction": "up", "tau_s": 0.0401,
    ...                                   "dead_s": 0.0249}]})
    >>> [c.plain() for c in sec.blocks[2].rows[0]]
    ['0.5 s', 'up', '40.1 ms', '24.9 ms']
    """
    sec = Section("motor lag")
    if d.get("steps") is not None:
        sec.add(Line(f"{d['steps']} steps of {d.get('response')} at "
                     f"{num(d.get('sample_rate_hz'), '.0f')} Hz in ", code(d.get("file"))))
    sec.add(lag_line(d))
    fits = d.get("step_fits") or []
    if fits:
        sec.add(Table([Column("step at", True), "direction", Column("time constant", True),
                       Column("dead time", True)],
                      [[f"{f['t0_s']:g} s", f["direction"], _ms(f["tau_s"]), _ms(f["dead_s"])]
                       for f in fits], title="Every fitted step"))
    return sec.add(Notes(list(d.get("notes") or [])))


__all__ = ["FIT_OUTPUTS", "fit_section", "lag_line", "lag_section", "noise_section"]
