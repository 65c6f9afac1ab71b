"""The verdict of a tuning: which file to load into the flight controller, and whether it passed.

Built from a tuning summary (`rotortune.tuning.output.summary`, ``tuning.json``) and where its
gains file and exported parameter file are; drawn first in the HTML report, after a demo and
after ``rotortune tune``. Every check says passed, failed or "not checked" (a check rotortune
does not make yet is never shown as passed); the gains on a documented limit come from
`rotortune.core.firmware_params.limit_hits`.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rotortune.core.firmware_params import FIRMWARES, defaults, limit_hits, spec
from rotortune.report.summary import (
    Column,
    Line,
    Notes,
    Section,
    Table,
    check_mark,
    code,
    mark,
    num,
    warn,
)
from rotortune.report.tuning_summary import cost_rises

GM_MIN_DB, PM_MIN_DEG = 6.0, 45.0
SUFFIX = {"px4": ".params", "ardupilot": ".param"}
LOOPS = ("roll", "pitch", "yaw", "vertical")


@dataclass(frozen=True)
class Check:
    """One check of the verdict: `ok` True (passed), False (failed) or None (not checked)."""

    name: str
    ok: bool | None
    detail: str


@dataclass
class Verdict:
    """What to load, the checks, the gains on a limit and the stages whose cost rose."""

    load: Line
    checks: list[Check]
    on_limit: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    about: str | None = None

    @property
    def passed(self) -> bool | None:
        """False when a check failed, None when none failed but some were not made, True
        only when every check was made and passed."""
        if any(c.ok is False for c in self.checks):
            return False
        return None if any(c.ok is None for c in self.checks) else True

    def headline(self) -> Line:
        """One line: passed, NOT PASSED with the failed checks, or what was not checked."""
        failed = [c for c in self.checks if c.ok is False]
        if failed:
            return Line("verdict: ", mark(False, no="NOT PASSED"), " (failed: "
                        + "; ".join(f"{c.name}: {c.detail}" for c in failed) + ")")
        unchecked = [c.name for c in self.checks if c.ok is None]
        if unchecked:
            return Line("verdict: ", mark(True, "every check made passed"), "; ",
                        warn("not checked: " + ", ".join(unchecked)), " (not a full pass)")
        return Line("verdict: ", mark(True, "every check passed"))

    def section(self, title: str = "verdict") -> Section:
        """The verdict as a `Section`: the file to load, the headline, the checks' table,
        the gains on a limit and the cost rises as warnings."""
        sec = Section(title)
        if self.about:
            sec.add(Line(self.about))
        sec.add(self.load, self.headline())
        sec.add(Table(["check", Column("result", True), "detail"],
                      [[c.name, check_mark(c.ok, "passed", "FAILED"), c.detail]
                       for c in self.checks]))
        sec.add(Notes([f"on a documented limit (the search wanted to go further): "
                       f"{', '.join(self.on_limit)}"] if self.on_limit else [], kind="warning"))
        return sec.add(Notes(list(self.warnings), kind="warning"))


def firmware_of(tuning: dict) -> str | None:
    """The flight stack of a tuning summary: its ``structure`` when recorded, else the
    firmware whose parameter names its gains are; None for the cascade structure.

    Examples
    --------
    >>> firmware_of({"loops": {"yaw": {"gains": {"MC_YAWRATE_P": 0.6}}}})
    'px4'
    >>> print(firmware_of({"loops": {"yaw": {"gains": {"rate": {"p": 0.3}}}}}))
    None
    """

    if tuning.get("structure") is not None:
        return None if tuning["structure"] == "cascade" else str(tuning["structure"])
    names = list(tuning_gains(tuning, any_structure=True))
    for fw in FIRMWARES:
        if names and all(spec(fw, n) is not None for n in names):
            return fw
    return None


def tuning_gains(tuning: dict, any_structure: bool = False) -> dict[str, float]:
    """The firmware parameters of a tuning's loops, by name (empty for cascade gains, whose
    loops hold sections, unless `any_structure`)."""
    out: dict[str, float] = {}
    for d in (tuning.get("loops") or {}).values():
        gains = (d or {}).get("gains") if isinstance(d, dict) else None
        for k, v in (gains or {}).items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k] = float(v)
            elif any_structure:
                out[k] = float("nan")
    return out


def _margin_check(loops: dict) -> Check:
    failed, missing, checked = [], [], []
    for loop, d in loops.items():
        if not isinstance(d, dict) or not d.get("gains"):
            continue  # a loop this tuning has no gains for
        m = d.get("margins")
        if not m:
            missing.append(loop)
            continue
        checked.append(loop)
        for part in ("inner", "outer"):
            x = m.get(part) or {}
            if not x.get("ok"):
                failed.append(f"{loop} {part} (GM {num(x.get('gain_margin_db'), '.1f', 'inf')} "
                              f"dB, PM {num(x.get('phase_margin_deg'), '.1f', 'inf')} deg)")
    if failed:
        return Check("margins", False, ", ".join(failed))
    if missing or not checked:
        return Check("margins", None, "not linearised: " + (", ".join(missing) or "no loop")
                     + (f"; met on {', '.join(checked)}" if checked else ""))
    return Check("margins", True, f"GM >= {GM_MIN_DB:g} dB and PM >= {PM_MIN_DEG:g} deg on "
                 f"every loop, inner and outer ({', '.join(checked)})")


def _stability_check(stages: list[dict], variations: int) -> Check:
    if not stages:
        return Check("stable over the robust set", None, "no stage")
    bad = [f"{st['name']} (unstable on {', '.join(st.get('unstable_on') or []) or 'nominal'})"
           for st in stages if not st.get("stable_everywhere") or st.get("cost") is None]
    if bad:
        return Check("stable over the robust set", False, ", ".join(bad))
    return Check("stable over the robust set", True,
                 f"every stage ({', '.join(st['name'] for st in stages)}) on all "
                 f"{variations or 'its'} plant variations")


def _range_check(firmware: str | None, gains: dict[str, float]) -> tuple[Check, list[str]]:
    name = "gains within firmware ranges"
    if firmware is None:
        return Check(name, None, "cascade gains (SI torques) have no firmware ranges"), []

    if not gains:
        return Check(name, None, "no gains in the summary"), []
    hits = limit_hits(firmware, gains)
    stock = defaults(firmware)
    outside = [h.text() for h in hits if h.outside]
    # a firmware default sitting on its bound (a feed-forward or D of 0) is the firmware's
    # own choice, not the search pressing against the range
    on = [h.text() for h in hits if not h.outside and stock.get(h.name) != h.value]
    unknown = [n for n in gains if spec(firmware, n) is None]
    if outside:
        return Check(name, False, "outside: " + ", ".join(outside)), on
    if unknown:
        return Check(name, None, f"not tabled for {firmware}: {', '.join(unknown)}"), on
    return Check(name, True, f"{len(gains)} gains within {firmware}'s documented ranges"
                 + (f"; {len(on)} on a limit" if on else "")), on


def _idle_check(idle: dict | None) -> Check:
    name = "idle / minimum duty"
    if not idle:
        return Check(name, None, "not in this tuning summary (made before rotortune checked "
                     "the idle; tune again)")
    return Check(name, bool(idle.get("ok")), str(idle.get("detail") or ""))


def _load_line(firmware: str | None, gains: str | Path | None,
               exported: str | Path | None) -> Line:
    if exported is not None:
        return Line("load into the flight controller: ", code(exported),
                    f" ({firmware or 'firmware'} parameter file"
                    + (f", exported from {Path(gains).name})" if gains else ")"))
    if firmware is None:
        return Line("nothing to load: these are cascade gains (SI torques), which no flight "
                    "controller runs; tune with ", code("--structure px4"), " or ",
                    code("--structure ardupilot"), ", then export that gains file")
    g = str(gains) if gains is not None else "GAINS.yaml"
    return Line("no parameter file exported yet: make the file to load with ",
                code(f"rotortune export {g} --format {firmware}"),
                f" (writes {Path(g).with_suffix(SUFFIX.get(firmware, '.params')).name})")


def tuning_verdict(tuning: dict | None, *, gains: str | Path | None = None,
                   exported: str | Path | None = None, about: str | None = None,
                   other_stages: Sequence[tuple[str, list[dict]]] = ()) -> Verdict:
    """The verdict of a tuning summary.

    Parameters
    ----------
    tuning : dict or None
        `rotortune.tuning.output.summary` of the tuning whose gains are to fly
        (``tuning.json``); None when there is none.
    gains : path, optional
        Its gains file.
    exported : path, optional
        The parameter file exported from that gains file, when there is one.
    about : str, optional
        A line saying which tuning this is.
    other_stages : list of (label, stages)
        Stages of other tunings in the same run (the demo's first tuning), whose cost rises
        are called out too.

    Examples
    --------
    >>> loops = {"yaw": {"gains": {"MC_YAW_P": 2.0, "MC_YAWRATE_P": 0.6, "MC_YAWRATE_D": 0.0},
    ...                  "margins": {"inner": {"ok": True}, "outer": {"ok": True}}},
    ...          "vertical": {"gains": {"MPC_Z_P": 1.2},
    ...                       "margins": {"inner": {"ok": True}, "outer": {
    ...                           "ok": False, "gain_margin_db": 4.2,
    ...                           "phase_margin_deg": 50.0}}}}
    >>> idle = {"ok": True, "detail": "every motor above its idle"}
    >>> v = tuning_verdict({"structure": "px4", "loops": loops, "robust_set": ["a", "b"],
    ...                     "stages": [{"name": "merged", "cost_start": 1.6, "cost": 2.2,
    ...                                 "stable_everywhere": True}], "idle": idle},
    ...                    gains="gains.yaml")
    >>> v.load.plain()
    'no parameter file exported yet: make the file to load with rotortune export gains.yaml
     --format px4 (writes gains.params)'
    >>> v.headline().plain()
    'verdict: NOT PASSED (failed: margins: vertical outer (GM 4.2 dB, PM 50.0 deg))'
    >>> [(c.name, c.ok) for c in v.checks]
    [('margins', False), ('stable over the robust set', True),
     ('gains within firmware ranges', True), ('idle / minimum duty', True)]
    >>> v.on_limit  # MC_YAWRATE_D 0 sits on its minimum, but it is PX4's default
    ['MC_YAWRATE_P 0.6 (at max 0.6)']
    >>> v.warnings
    ['merged: the cost ROSE from 1.6 to 2.2 (+38 %): the tuned gains score worse than the
      ones the stage started from']
    """
    if tuning is None:
        return Verdict(Line("nothing to load: no tuning here (",
                            code("rotortune tune VEHICLE --structure px4 --out gains.yaml"),
                            ", then ", code("rotortune export gains.yaml --format px4"), ")"),
                       [Check("tuning", None, "no tuning found"), _idle_check(None)], about=about)
    firmware = firmware_of(tuning)
    stages = list(tuning.get("stages") or [])
    ranges, on_limit = _range_check(firmware, tuning_gains(tuning))
    checks = [_margin_check(tuning.get("loops") or {}),
              _stability_check(stages, len(tuning.get("robust_set") or [])), ranges,
              _idle_check(tuning.get("idle"))]
    warnings = cost_rises(stages)
    for label, other in other_stages:
        warnings += cost_rises(other, f" ({label})")
    return Verdict(_load_line(firmware, gains, exported), checks, on_limit, warnings, about)


def verdict_section(tuning: dict | None, *, title: str = "verdict", **kwargs) -> Section:
    """`tuning_verdict` as a `Section` (keywords as `tuning_verdict`)."""
    return tuning_verdict(tuning, **kwargs).section(title)


__all__ = ["Check", "Verdict", "firmware_of", "tuning_gains",
           "tuning_verdict", "verdict_section"]
