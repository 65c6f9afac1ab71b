"""Logs and their replay as `Section` s: what a log holds, and a verification against it.

Built from ``Log.to_dict()`` (``rotortune log info --json``) and ``VerifyResult.to_dict()``
(``verify.json``), for ``log info``, ``verify``, the demo and the report.
"""
from __future__ import annotations

from pathlib import Path

from rotortune.report.summary import (
    Block,
    Column,
    Line,
    Notes,
    Section,
    Table,
    code,
    mark,
    num,
    stability,
)


def log_section(d: dict) -> Section:
    """A log's format, duration, streams and rates, axes and the gains it carries.

    Examples
    --------
    >>> from rotortune.logs import read_log
    >>> from rotortune.pipeline.reference import stand_log_path
    >>> s = log_section(read_log(*stand_log_path("kruk")).to_dict())
    >>> s.title, s.blocks[0].plain()
    ('log: stand-pitch.csv', '.../kruk/logs/stand-pitch.csv: csv, 8.0 s, 0 parameters')
    >>> [c.plain() for c in s.blocks[1].rows[0]], s.blocks[2].plain()
    (['table', '3200', '400.0', '0'], 'axes with setpoint and measurement: pitch')
    """
    params = d.get("parameters") or {}
    sec = Section(f"log: {Path(str(d.get('source'))).name}")
    sec.add(Line(code(d.get("source")), f": {d.get('format')}, {num(d.get('duration_s'), '.1f')}"
                 f" s, {params.get('count', 0)} parameters"))
    sec.add(Table(["stream", *(Column(c, True) for c in ("samples", "rate (median) Hz", "gaps"))],
                  [[name, str(st["samples"]), num(st.get("rate_hz"), ".1f"), str(len(st["gaps"]))]
                   for name, st in (d.get("streams") or {}).items()], title="streams"))
    sec.add(Line("axes with setpoint and measurement: " + (", ".join(d.get("axes") or {})
                                                          or "none")))
    gains = params.get("gains") or {}
    if gains:
        sec.add(Line("gains: " + ", ".join(f"{k}={v:g}" for k, v in sorted(gains.items()))))
    return sec.add(Notes(list(d.get("notes") or [])))


def _rmse(m: dict) -> str:
    unit = "m" if m.get("unit") == "m" else "deg"
    v = m.get(f"rmse_{unit}")
    return "-" if v is None else f"{v:.3g} {unit}"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def comparison_table(axes: dict, title: str = "real against simulated") -> Table:
    """Real against simulated per axis: RMSE (deg or m), correlation, delay (ms, positive
    when the simulation lags the log), overshoot of each (% of the step), and the squared
    tracking error simulated over real on the whole record and from the moment the real
    response reached 90 % of the step."""
    return Table(["axis", *(Column(c, True) for c in (
        "RMSE", "correlation", "delay [ms]", "overshoot real / sim [% of step]",
        "ISE sim / real (whole / settled)"))],
        [[a, _rmse(m), num(m.get("correlation"), ".3f"),
          "-" if m.get("delay_s") is None else f"{1e3 * m['delay_s']:.0f}",
          f"{_pct(m.get('overshoot_real'))} / {_pct(m.get('overshoot_simulated'))}",
          f"{num(m.get('ise_ratio'), '.3g')} / {num(m.get('settled_ise_ratio'), '.3g')}"]
         for a, m in axes.items()], title=title)


#: units of the calibrated values (verify.calibrate's names)
CALIBRATION_UNITS = {"viscous_nms_rad": "N·m·s/rad", "coulomb_nm": "N·m",
                     "inertia_scale": "× nominal", "rise_s": "s", "fall_s": "s",
                     "attitude_rad": "rad", "rate_rad_s": "rad/s", "thrust_scale": "× nominal"}


def _on_bound(cal: dict) -> set[str]:
    if "on_bound" in cal:
        return set(cal["on_bound"] or [])
    # files written before the calibration listed them: its note names each
    return {n.split(" ended on its bound")[0] for n in cal.get("notes") or []
            if " ended on its bound" in n}


def _ratio(before, after) -> str:
    if before is None or after is None or before == 0:
        return "-"
    return f"{after / before:.3g}"


def calibration_tables(cal: dict) -> list[Table]:
    """The calibrated parameters (unit, nominal, calibrated, its standard deviation from the
    Jacobian or UNIDENTIFIABLE, search bounds, whether one ended on its bound) and per axis
    the RMSE before and after with the squared-error ratio (after / before).

    Examples
    --------
    >>> cal = {"params": ["friction"], "values": {"viscous_nms_rad": 0.319, "coulomb_nm": 0.0},
    ...        "nominal": {"viscous_nms_rad": 0.05, "coulomb_nm": 0.05},
    ...        "bounds": {"viscous_nms_rad": [0.0, 7.7], "coulomb_nm": [0.0, 7.7]},
    ...        "on_bound": ["coulomb_nm"], "cost_before": 100.0, "cost_after": 4.0,
    ...        "sd": {"viscous_nms_rad": 0.0123, "coulomb_nm": None},
    ...        "unidentifiable": ["coulomb_nm"],
    ...        "before": {"pitch": {"unit": "rad", "rmse_deg": 1.0}},
    ...        "after": {"pitch": {"unit": "rad", "rmse_deg": 0.2}}}
    >>> params, rmse = calibration_tables(cal)
    >>> [c.name for c in params.columns][2:]
    ['nominal', 'calibrated', 'sd (Jacobian)', 'search bounds', 'on a bound']
    >>> [[c.plain() for c in r] for r in params.rows]
    [['viscous_nms_rad', 'N·m·s/rad', '0.05', '0.319', '0.012', '[0, 7.7]', 'no'],
     ['coulomb_nm', 'N·m', '0.05', '0', 'UNIDENTIFIABLE', '[0, 7.7]', 'ON ITS BOUND']]
    >>> [[c.plain() for c in r] for r in rmse.rows]
    [['pitch', '1 deg', '0.2 deg', '0.04'], ['fit (weighted, all axes)', '-', '-', '0.04']]
    """
    bounds = cal.get("bounds") or {}
    hit = _on_bound(cal)
    sd = cal.get("sd") or {k: f.get("sd") for k, f in (cal.get("fitted") or {}).items()}
    blind = set(cal.get("unidentifiable") or [k for k, f in (cal.get("fitted") or {}).items()
                                              if not f.get("identifiable", True)])
    rows = []
    for k, v in cal["values"].items():
        b = bounds.get(k)
        fitted = k in bounds or k in hit
        rows.append([k, CALIBRATION_UNITS.get(k, ""), num(cal["nominal"].get(k), ".6g"),
                     num(v, ".6g"),
                     (mark(False, "", "UNIDENTIFIABLE") if k in blind else
                      num(sd.get(k), ".2g")) if fitted and k in sd else "-",
                     f"[{num(b[0], '.4g')}, {num(b[1], '.4g')}]" if b else
                     ("measured (not fitted)" if k in ("attitude_rad", "rate_rad_s") else "-"),
                     mark(k not in hit, "no", "ON ITS BOUND") if fitted else "-"])
    params = Table(["parameter", "unit", *(Column(c, True) for c in (
        "nominal", "calibrated", "sd (Jacobian)", "search bounds", "on a bound"))], rows,
        title="calibrated parameters")
    rmse_rows = []
    for a in cal["after"]:
        before, after = cal["before"][a], cal["after"][a]
        key = "rmse_m" if after.get("unit") == "m" else "rmse_deg"
        r0, r1 = before.get(key), after.get(key)
        rmse_rows.append([a, _rmse(before), _rmse(after),
                          _ratio(None if r0 is None else r0 ** 2,
                                 None if r1 is None else r1 ** 2)])
    if cal.get("cost_before") is not None:
        rmse_rows.append(["fit (weighted, all axes)", "-", "-",
                          _ratio(cal.get("cost_before"), cal.get("cost_after"))])
    rmse = Table(["axis", *(Column(c, True) for c in (
        "RMSE before (no noise)", "RMSE after", "squared-error ratio after / before"))],
        rmse_rows, title="replay against the log, before and after calibration")
    return [params, rmse]


def calibration_blocks(cal: dict) -> list:
    """What a calibration fitted and how much closer the simulation came to the log."""
    blocks: list[Block] = [Line(f"calibrated ({', '.join(cal['params'])}) in "
                                f"{num(cal.get('wall_s'), '.1f')} s, {cal.get('evaluations')} "
                                "simulations")]
    blocks += calibration_tables(cal)
    hit = sorted(_on_bound(cal))
    blocks.append(Notes([f"{', '.join(hit)} ended on a bound of its search range: the "
                         "recording does not pin it down, or it lies outside the range"]
                        if hit else [], kind="warning"))
    if cal.get("vehicle_file"):
        blocks.append(Line("calibrated vehicle: ", code(cal["vehicle_file"])))
    blocks.append(Notes(list(cal.get("notes") or [])))
    return blocks


def verification_section(d: dict, title: str = "verification") -> Section:
    """A verification (``verify.json``) as a `Section`: the replay, the comparison table,
    the calibration when there was one, and the notes.

    Examples
    --------
    >>> pitch = {"unit": "rad", "rmse_deg": 1.0256, "correlation": 0.9938, "delay_s": 0.01997,
    ...          "overshoot_real": 0.656, "overshoot_simulated": 0.463}
    >>> s = verification_section({"vehicle": "Kruk", "log": "logs/stand-pitch.csv",
    ...                           "plant": "stand", "comparison": {
    ...                               "stable": True, "steps": 3200, "samples": 3200,
    ...                               "axes": {"pitch": pitch}}})
    >>> s.blocks[0].plain()
    'Kruk replaying stand-pitch.csv on the stand plant: stable, 3200 of 3200 steps'
    >>> [c.plain() for c in s.blocks[1].rows[0]]
    ['pitch', '1.03 deg', '0.994', '20', '65.6 % / 46.3 %', '- / -']
    """
    c = d["comparison"]
    sec = Section(title)
    for p in d.get("predictions") or []:  # the held-out numbers first
        sec.add(comparison_table(p.get("axes") or {}, title=f"frozen prediction of "
                                 f"{p.get('log')} (held out)"))
    sec.add(Line(f"{d.get('vehicle')} replaying {Path(str(d.get('log'))).name} on the "
                 f"{d.get('plant')} plant{' ' + d['mode'] if d.get('mode') else ''}: ",
                 stability(bool(c.get("stable"))),
                 f", {c.get('steps')} of {c.get('samples')} steps"))
    sec.add(comparison_table(c.get("axes") or {}))
    for g in d.get("logs") or []:
        if g.get("kind") == "in-sample":
            sec.add(comparison_table(g.get("axes") or {}, title=f"calibrated against "
                                     f"{g.get('log')} (in-sample)"))
    if d.get("calibration"):
        sec.add(*calibration_blocks(d["calibration"]))
        sec.add(Notes(list(d["calibration"].get("warnings") or []), kind="warning"))
    return sec.add(Notes(list(d.get("notes") or [])))


def calibration_line(d: dict) -> Line:
    """One line of a calibrated verification: the first axis's RMSE before and after, and
    the calibrated values."""
    cal = d["calibration"]
    axis = next(iter(d["axes"]))  # verify.json's axes: the replayed axes with their numbers
    return Line(f"{axis} RMSE against the log: {_rmse(cal['before'][axis])} before "
                f"calibration, {_rmse(cal['after'][axis])} after; calibrated: "
                + ", ".join(f"{k} {v:.3g}" for k, v in cal["values"].items()))


__all__ = ["CALIBRATION_UNITS", "calibration_blocks", "calibration_line", "calibration_tables",
           "comparison_table", "log_section", "verification_section"]
