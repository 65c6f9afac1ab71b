"""A tuning as a `Section`: every stage's cost and ISE, start against tuned, and the margins.

Built from `rotortune.tuning.output.summary` (what ``rotortune tune --json`` prints and the
report folder's ``tuning.json`` holds), for ``tune``, the demo and the report.
"""
from __future__ import annotations

from rotortune.report.sim_summary import duty_table
from rotortune.report.summary import Column, Line, Notes, Section, Table, mark, num


def cost_rose(stage: dict) -> bool:
    """Whether a stage ended worse than it started: its tuned (best) cost above its starting
    cost (both finite; an unstable result is flagged as such elsewhere)."""
    start, end = stage.get("cost_start"), stage.get("cost")
    return start is not None and end is not None and end > start * (1 + 1e-9) + 1e-12


def cost_rises(stages: list[dict], where: str = "") -> list[str]:
    """One call-out per stage whose cost rose (`cost_rose`), with `where` after its name, and
    why where the stage knows: the loops whose margins it recovered from a start that
    missed them (their gains lowered: tracking traded for the margins).

    Examples
    --------
    >>> cost_rises([{"name": "roll.rate", "cost_start": 2.0, "cost": 1.0},
    ...             {"name": "merged", "cost_start": 1.617, "cost": 2.223}], " (re-tune)")
    ['merged (re-tune): the cost ROSE from 1.617 to 2.223 (+37 %): the tuned gains score
      worse than the ones the stage started from']
    >>> cost_rises([{"name": "merged", "cost_start": 1.565, "cost": 1.842,
    ...              "margins_recovered": ["roll", "yaw"]}])
    ['merged: the cost ROSE from 1.565 to 1.842 (+18 %): the tuned gains score worse than
      the ones the stage started from, which miss the margins: roll and yaw were lowered to
      recover them']
    """
    out = []
    for st in stages:
        if not cost_rose(st):
            continue
        why = ""
        if st.get("margins_recovered"):
            loops = list(st["margins_recovered"])
            named = loops[0] if len(loops) == 1 else ", ".join(loops[:-1]) + " and " + loops[-1]
            why = (f", which miss the margins: {named} "
                   f"{'was' if len(loops) == 1 else 'were'} lowered to recover them")
        out.append(f"{st['name']}{where}: the cost ROSE from {num(st['cost_start'])} to "
                   f"{num(st['cost'])} ({100 * (st['cost'] / st['cost_start'] - 1):+.0f} %): "
                   f"the tuned gains score worse than the ones the stage started from{why}")
    return out


def _cost(stage: dict) -> Line:
    text = (f"{num(stage.get('cost_start'), none='unstable')} → "
            f"{num(stage.get('cost'), none='unstable')}")
    return Line(text, mark(False, no=" ROSE")) if cost_rose(stage) else Line(text)


def _ise(stage: dict) -> str:
    # a missing ISE is an unstable run (non-finite numbers are written as null)
    start = stage.get("ise_start") or {}
    return ", ".join(f"{k} {num(start.get(k), none='unstable')} → {num(v, none='unstable')}"
                     for k, v in (stage.get("ise") or {}).items())


def stages_table(stages: list[dict]) -> Table:
    """Each stage: scenario, tuned parameters, cost and ISE from start to tuned, stability
    over the robust set."""
    rows = []
    for st in stages:
        params = ", ".join(f"{k}={num(v)}" for k, v in (st.get("parameters") or {}).items())
        unstable = ", ".join(st.get("unstable_on") or [])
        rows.append([st["name"], num(st.get("scenario")), params, _cost(st), _ise(st),
                     mark(bool(st.get("stable_everywhere")), no=f"no: {unstable}")])
    return Table(["stage", "scenario", "tuned parameters", Column("cost start → tuned", True),
                  Column("ISE start → tuned", True), Column("stable on all", True)], rows)


def _margin(v, spec: str) -> str:
    # a margin is written as null when it is infinite: the loop never reaches the crossing
    return num(v, spec, none="inf")


def margins_ok(loops: dict) -> bool | None:
    """Whether every linearised loop meets GM >= 6 dB and PM >= 45 deg; None without any."""
    found = [m for d in loops.values() if isinstance(d, dict) and (m := d.get("margins"))]
    if not found:
        return None
    return all((m.get(p) or {}).get("ok") for m in found for p in ("inner", "outer"))


def margins_table(loops: dict) -> Table | None:
    """Gain, phase and delay margins (and the delay margin needed), crossover, whether they
    are met and the corner that decides it, of each loop's inner and outer part (``loops``:
    the summary's ``loops``, each with its ``margins``); None without any.

    Examples
    --------
    >>> inner = {"gain_margin_db": 8.3, "phase_margin_deg": 70.1, "delay_margin_s": 0.005,
    ...          "delay_margin_required_s": 0.04, "crossover_hz": 25.9, "ok": False,
    ...          "corner": "light, quick, full battery"}
    >>> t = margins_table({"yaw": {"margins": {"inner": inner, "outer": {}}}})
    >>> [c.plain() for c in t.rows[0]]
    ['yaw inner', '8.3', '70.1', '0.005', '0.040', '25.90', 'MISSED', 'light, quick, full
     battery']
    """
    rows = []
    for loop, d in loops.items():
        m = (d.get("margins") if isinstance(d, dict) else None) or {}
        for part in ("inner", "outer") if m else ():
            x = m.get(part) or {}
            rows.append([f"{loop} {part}", _margin(x.get("gain_margin_db"), ".1f"),
                         _margin(x.get("phase_margin_deg"), ".1f"),
                         _margin(x.get("delay_margin_s"), ".3f"),
                         num(x.get("delay_margin_required_s"), ".3f"),
                         num(x.get("crossover_hz"), ".2f"), mark(bool(x.get("ok")), no="MISSED"),
                         str(x.get("corner") or "")])
    if not rows:
        return None
    return Table(["loop", *(Column(c, True) for c in (
        "gain margin [dB]", "phase margin [deg]", "delay margin [s]", "delay needed [s]",
        "crossover [Hz]", "ok")), "worst corner"],
        rows, title="Margins (loops linearised around hover; each the worst over the robust "
                    "set's corners and the battery, GM >= 6 dB, PM >= 45 deg)")


def integrator_table(loops: dict) -> Table | None:
    """Each loop's inner I/P (1/s) beside the firmware default's; None without any.

    Examples
    --------
    >>> t = integrator_table({"roll": {"integrator": {"i_over_p": 0.98, "default": 1.333,
    ...                                               "default_of": "px4"}}})
    >>> [c.plain() for c in t.rows[0]]
    ['roll', '0.98', '1.33 (px4)', '0.74']
    """
    rows = []
    for loop, d in loops.items():
        x = (d.get("integrator") if isinstance(d, dict) else None) or {}
        if not x:
            continue
        mine, default = x.get("i_over_p"), x.get("default")
        share = None if mine is None or not default else mine / default
        rows.append([loop, num(mine, ".3g"), f"{num(default, '.3g')} ({x.get('default_of')})",
                     num(share, ".2f")])
    if not rows:
        return None
    return Table(["loop", Column("I/P tuned [1/s]", True), Column("firmware default", True),
                  Column("tuned / default", True)], rows,
                 title="Integrators: how much steady disturbance the gains reject")


def tuning_section(s: dict, *, title: str = "tuning", vehicle: str | None = None,
                   robust: str | None = None) -> Section:
    """A tuning summary as a `Section`.

    Parameters
    ----------
    s : dict
        `rotortune.tuning.output.summary` of a result (``stages``, ``loops``, ``robust_set``,
        ``notes``, ``wall_s``), or a ``tuning.json`` document.
    title : str
    vehicle : str, optional
        The vehicle's name, to lead the first line.
    robust : str, optional
        The robust-set mode (cautious, nominal), when known.

    Returns
    -------
    Section
        A line of stages, time and plant variations, the stage table, the margins with
        whether every loop meets them, and the tuning's notes.

    Examples
    --------
    >>> inner = {"gain_margin_db": 9.5, "phase_margin_deg": 52.0, "delay_margin_s": 0.021,
    ...          "crossover_hz": 6.3, "ok": True}
    >>> outer = dict(inner, gain_margin_db=None, crossover_hz=1.1)  # null: infinite margin
    >>> s = tuning_section({
    ...     "wall_s": 12.34, "robust_set": ["nominal", "heavy", "light"],
    ...     "stages": [{"name": "roll.rate", "scenario": "roll-step",
    ...                 "parameters": {"p": 0.1234, "d": 0.0021}, "cost_start": 2.5,
    ...                 "cost": 1.25, "ise_start": {"roll": 0.01}, "ise": {"roll": 0.005},
    ...                 "stable_everywhere": True}],
    ...     "loops": {"roll": {"margins": {"inner": inner, "outer": outer}}}},
    ...     vehicle="Kruk", robust="cautious")
    >>> s.blocks[0].plain()
    'Kruk: 1 stages tuned in 12.3 s over 3 plant variations (robust set: cautious)'
    >>> [c.plain() for c in s.blocks[1].rows[0]]
    ['roll.rate', 'roll-step', 'p=0.1234, d=0.0021', '2.5 → 1.25', 'roll 0.01 → 0.005', 'yes']
    >>> [[c.plain() for c in row] for row in s.blocks[2].rows]
    [['roll inner', '9.5', '52.0', '0.021', '-', '6.30', 'yes', ''],
     ['roll outer', 'inf', '52.0', '0.021', '-', '1.10', 'yes', '']]
    >>> s.blocks[3].plain()
    'margins GM >= 6 dB and PM >= 45 deg on every loop: yes'
    """
    sec = Section(title)
    stages = s.get("stages") or []
    if s.get("wall_s") is not None:
        sec.add(Line(f"{vehicle}: " if vehicle else "",
                     f"{len(stages)} stages tuned in {num(s['wall_s'], '.1f')} s over "
                     f"{len(s.get('robust_set') or [])} plant variations",
                     f" (robust set: {robust})" if robust else ""))
    rr = s.get("robust_ranges") or {}
    if rr:  # what the verdict covers: each varied factor's range over the robust set
        names = {"mass_scale": "mass", "inertia_scale": "inertia", "lag_scale": "motor lag",
                 "rotor_scale": "rotors' momentum (inertia x speed)"}
        sec.add(Line("robust set ranges: ", "; ".join(
            f"{label} x{rr[k][0]:.3g}-{rr[k][1]:.3g}" for k, label in names.items()
            if k in rr and rr[k][0] != rr[k][1]) + (
            f"; battery {', '.join(rr['battery'])}" if rr.get("battery") else "") + (
            "; compute delay "
            + "-".join(str(d) for d in rr["compute_delay_samples"]) + " sample(s)"
            if rr.get("compute_delay_samples") else "")))
    sec.add(stages_table(stages))
    loops = s.get("loops") or {}
    sec.add(margins_table(loops))
    ok = margins_ok(loops)
    if ok is not None:
        sec.add(Line("margins GM >= 6 dB and PM >= 45 deg on every loop: ", mark(ok)))
    sec.add(integrator_table(loops))
    idle = s.get("idle") or {}
    if idle.get("motors"):  # each motor's lowest duty over the robust set, beside its idle
        # beside the floor the structure applies (ArduPilot's MOT_SPIN_MIN for every motor)
        table = duty_table([m["lowest_duty"] for m in idle["motors"]],
                           [m.get("floor_duty", m["idle_duty"]) for m in idle["motors"]])
        table.title = (f"Lowest duty of each motor with the tuned gains ({idle.get('scenario')}, "
                       "every variation of the robust set)")
        sec.add(table)
    start_bad = [st["name"] for st in stages if st.get("cost_start") is None]
    tuned_bad = [st["name"] for st in stages if st.get("cost") is None]
    sec.add(Notes([f"the starting gains are unstable on {', '.join(start_bad)}"]
                  if start_bad else [], kind="warning"))
    sec.add(Notes([f"the result is UNSTABLE on {', '.join(tuned_bad)}: do not fly these gains"]
                  if tuned_bad else [], kind="warning"))
    sec.add(Notes(cost_rises(stages), kind="warning"))
    return sec.add(Notes(list(s.get("notes") or []), kind="note"))


__all__ = ["cost_rises", "cost_rose", "integrator_table", "margins_ok", "margins_table",
           "stages_table", "tuning_section"]
