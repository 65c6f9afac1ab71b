"""A Monte Carlo check as a `Section`: how many random plants fly, the lower bound, tracking
and margins over the samples, and the worst samples.

Built from the certificate ``rotortune check --json`` prints (``check.json``), for that
command and the report.

Examples
--------
>>> cert = {"vehicle": "Kruk", "gains": "gains.yaml", "scenario": "full-manoeuvre",
...         "samples": 200, "stable": 199, "stable_fraction": 0.995,
...         "stable_fraction_lower_95": 0.9765, "confidence": 0.95,
...         "status_counts": {"stable": 199, "not tracking": 0, "oscillating": 1,
...                           "diverged": 0},
...         "tracking": {"roll": {"ise": {"samples": 200, "worst": 0.05, "q50": 0.02,
...                                       "q95": 0.03, "q99": 0.04}}},
...         "margins": {}, "worst": [], "distributions": {}, "assumptions": []}
>>> sec = check_section(cert)
>>> sec.blocks[0].plain()
'Kruk with gains.yaml: 199 of 200 random plants fly (99.50 %); at 95 % confidence at least 97.65 %'
>>> [c.plain() for c in sec.blocks[1].rows[0]]
['199', '0', '1', '0']

With the margins checked, the second bound: stable *and* meeting every margin requirement:

>>> cert.update(meets_requirements=180, meets_requirements_fraction=0.9,
...             meets_requirements_lower_95=0.8580)
>>> check_section(cert).blocks[1].plain()
'180 of 200 fly and meet every margin requirement (90.00 %); at 95 % confidence at least 85.80 %'
"""
from __future__ import annotations

from rotortune.report.summary import Column, Line, Notes, Section, Table, mark, num, strong

STATUSES = ("stable", "not tracking", "oscillating", "diverged")
PARTS = ("inner", "outer")


def _q(d: dict, key: str, spec: str) -> str:
    v = d.get(key)
    return "inf" if v is None and d.get("samples") else num(v, spec)


def check_section(cert: dict) -> Section:
    """The certificate as a `Section`: the verdict line, the verdicts counted, tracking and
    margin quantiles, the worst samples, the distributions and assumptions."""
    n, ok = cert["samples"], cert["stable"]
    sec = Section(f"{cert['vehicle']}: Monte Carlo check ({n} samples of "
                  f"{cert['scenario']})")
    sec.add(Line(strong(f"{cert['vehicle']}"), f" with {cert['gains']}: ",
                 mark(ok == n, f"{ok} of {n}", f"{ok} of {n}"),
                 f" random plants fly ({100 * cert['stable_fraction']:.2f} %); at "
                 f"{100 * cert['confidence']:.0f} % confidence at least "
                 f"{100 * cert['stable_fraction_lower_95']:.2f} %"))
    meets = cert.get("meets_requirements")
    if meets is not None:  # the second bound: stable and every loop's margins met
        sec.add(Line(mark(meets == n, f"{meets} of {n}", f"{meets} of {n}"),
                     f" fly and meet every margin requirement "
                     f"({100 * cert['meets_requirements_fraction']:.2f} %); at "
                     f"{100 * cert['confidence']:.0f} % confidence at least "
                     f"{100 * cert['meets_requirements_lower_95']:.2f} %"))
    counts = cert["status_counts"]
    sec.add(Table([Column(s, True) for s in STATUSES], [[str(counts[s]) for s in STATUSES]],
                  title="Verdicts (a pass is stable: not diverged, not oscillating, tracking)"))
    rows = [[axis, _q(t["ise"], "q50", ".3g"), _q(t["ise"], "q95", ".3g"),
             _q(t["ise"], "q99", ".3g"), _q(t["ise"], "worst", ".3g")]
            for axis, t in cert["tracking"].items()]
    sec.add(Table(["axis", Column("ISE median", True), Column("95 %", True),
                   Column("99 %", True), Column("worst", True)], rows,
                  title="Tracking: integral of squared error (rad²·s; vertical m²·s; inf: "
                        "a diverged run)"))
    m = cert.get("margins") or {}
    rows = []
    for loop, parts in m.items():
        if not isinstance(parts, dict) or "inner" not in parts:
            continue
        for part in PARTS:
            g, p, d = (parts[part][k] for k in ("gain_margin_db", "phase_margin_deg",
                                                 "delay_margin_s"))
            rows.append([f"{loop} {part}", _q(g, "worst", ".1f"), _q(g, "q05", ".1f"),
                         _q(p, "worst", ".1f"), _q(p, "q05", ".1f"), _q(p, "q50", ".1f"),
                         _q(d, "worst", ".3f"), _q(d, "q05", ".3f")])
    if rows:
        share = m.get("meets_requirements_fraction")
        sec.add(Table(["loop", Column("GM worst [dB]", True), Column("GM 5 %", True),
                       Column("PM worst [deg]", True), Column("PM 5 %", True),
                       Column("PM median", True), Column("DM worst [s]", True),
                       Column("DM 5 %", True)], rows,
                      title="Margins over the samples (each loop's model at the sample's "
                            "hover); every requirement met in "
                            f"{num(None if share is None else 100 * share, '.1f')} % of them"))
    worst = cert.get("worst") or []
    if worst:
        rows = []
        for w in worst:
            pl = w["plant"]
            units = pl.get("units") or []
            weak = units[pl["weak_unit"]] if pl["weak_unit"] < len(units) else pl["weak_unit"]
            rows.append([str(w["index"]), mark(w["status"] == "stable", "stable",
                                                w["status"].upper()),
                         "; ".join(w["reasons"]) or "-", num(pl["mass_scale"], ".3f"),
                         f"{weak} x{pl['weak_factor']:.2f}", num(pl["lag_scale"], ".2f"),
                         num(pl["compute_delay"]), num(pl["voltage_v"], ".1f"),
                         num(pl["noise_scale"], ".2f"), w.get("sample_file", "-")])
        sec.add(Table(["sample", "verdict", "why", Column("mass x", True), "weak unit",
                       Column("lag x", True), "delay", Column("battery [V]", True),
                       Column("noise x", True), "file (rotortune sim --sample)"], rows,
                      title="The worst samples"))
    dist = cert.get("distributions") or {}
    sec.add(Notes([f"{k}: {v}" for k, v in dist.items()], title="Drawn from", folded=True))
    return sec.add(Notes(list(cert.get("assumptions") or []), title="Assumed"))


__all__ = ["check_section"]
