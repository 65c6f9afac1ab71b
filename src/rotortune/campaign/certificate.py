"""A check's samples reduced to a certificate: how many fly, how sure that is, how close the
rest come, and the worst samples to replay.

The fraction that flies counts a sample only when its verdict is ``stable``: not diverged,
not oscillating and tracking (a vehicle that falls or saturates is no pass). Its lower
bound is the one-sided Clopper-Pearson bound: the smallest success probability p for which
seeing at least the observed successes has probability 5 %, the 0.05 quantile of
Beta(k, n - k + 1) (0 when none flew). All N samples flying gives 0.05^(1/N), about
1 - 3/N (the rule of three).

Examples
--------
>>> round(clopper_pearson_lower(100, 100), 5), round(0.05 ** (1 / 100), 5)
(0.97049, 0.97049)
>>> round(clopper_pearson_lower(95, 100), 4), clopper_pearson_lower(0, 10)
(0.8977, 0.0)
"""
from __future__ import annotations

import numpy as np

from rotortune.campaign.check import MARGINS, PARTS, STATUSES, Campaign, SampleResults
from rotortune.control.layout import LOOPS
from rotortune.sim.channels import AXES
from rotortune.tuning.margins import REQUIRED_GM_DB, REQUIRED_PM_DEG

CONFIDENCE = 0.95
QUANTILES = (0.01, 0.05, 0.5, 0.95, 0.99)


def clopper_pearson_lower(successes: int, n: int, confidence: float = CONFIDENCE) -> float:
    """One-sided Clopper-Pearson lower bound of a success probability."""
    if n <= 0 or successes <= 0:
        return 0.0
    from scipy.stats import beta  # deferred: scipy.stats costs the CLI's start 0.65 s

    return float(beta.ppf(1.0 - confidence, successes, n - successes + 1))


def _num(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _spread(values: np.ndarray, worst: str) -> dict:
    """Worst value and quantiles of one number over the samples (NaN left out; inf kept:
    a diverged run's tracking)."""
    v = np.asarray(values, dtype=float)
    v = v[~np.isnan(v)]
    if len(v) == 0:
        return {"samples": 0}
    q = np.quantile(v, QUANTILES, method="inverted_cdf")
    out = {"samples": int(len(v)), "worst": _num(v.max() if worst == "max" else v.min())}
    out.update({f"q{round(100 * p):02d}": _num(x) for p, x in zip(QUANTILES, q)})
    return out


def meets_margins(r: SampleResults) -> np.ndarray:
    """(n,) bool: every loop with margins meets GM >= 6 dB, PM >= 45 deg and the delay
    margin it requires (False where a loop's margins could not be made)."""
    m = r.margins
    on = ~np.all(np.isnan(m), axis=(2, 3))  # (n, loops): a loop with gains
    gm, pm, dm = m[..., 0], m[..., 1], m[..., 2]
    ok = (gm >= REQUIRED_GM_DB) & (pm >= REQUIRED_PM_DEG) & (
        dm >= r.delay_required_s[:, None, None])
    return np.all(ok.all(axis=2) | ~on, axis=1)


def tracking_score(r: SampleResults) -> np.ndarray:
    """(n,) each sample's tracking against the typical sample: the sum over axes of its
    ISE over the median ISE of that axis (inf when it diverged)."""
    med = np.median(r.ise, axis=0)
    med = np.where(np.isfinite(med) & (med > 0), med, 1.0)
    return np.sum(r.ise / med, axis=1)


def worst_rows(r: SampleResults, k: int = 5) -> list[int]:
    """The rows of the `k` worst samples: by verdict (diverged, oscillating, not tracking,
    stable), then by `tracking_score`, then missed margins first; ties by sample number."""
    score = tracking_score(r)
    missed = ~meets_margins(r) if r.margins.size else np.zeros(len(r), bool)
    order = sorted(range(len(r)), key=lambda i: (-int(r.status[i]), -score[i],
                                                 -int(missed[i]), int(r.index[i])))
    return order[:k]


def sample_record(c: Campaign, r: SampleResults, row: int) -> dict:
    """One sample as the certificate lists it: verdict, tracking, margins and its plant."""
    loops = {}
    for k, loop in enumerate(LOOPS):
        if np.all(np.isnan(r.margins[row, k])):
            continue
        loops[loop] = {part: {name: _num(r.margins[row, k, j, i])
                              for i, name in enumerate(MARGINS)}
                       for j, part in enumerate(PARTS)}
    units = [u.name for u in c.vehicle.units]
    plant = r.samples.sample(row)
    plant["units"] = units
    return {"index": int(r.index[row]), "status": STATUSES[int(r.status[row])],
            "reasons": list(r.reasons[row]), "steps": int(r.steps[row]),
            "saturated_steps": int(r.saturated_steps[row]),
            "ise": {a: _num(r.ise[row, j]) for j, a in enumerate(AXES)},
            "margins": loops, "delay_margin_required_s": _num(r.delay_required_s[row]),
            "plant": plant}


def certificate(c: Campaign, r: SampleResults, *, worst: int = 5) -> dict:
    """The certificate of a check (what ``rotortune check --json`` prints).

    Keys: ``vehicle``, ``gains``, ``scenario``, ``seed``, ``samples``, ``distributions``,
    ``status_counts``, ``stable``, ``stable_fraction``, ``stable_fraction_lower_95`` (the
    one-sided Clopper-Pearson bound), ``meets_requirements``, ``meets_requirements_fraction``
    and ``meets_requirements_lower_95`` (stable *and* every loop's margins met; None without
    margins), ``tracking`` (per axis: the ISE's worst and
    quantiles), ``margins`` (per loop and part: each margin's worst and quantiles; with
    ``meets_requirements_fraction``), ``worst`` (the `worst` worst samples, each with its
    plant for ``rotortune sim --sample``), ``assumptions``.
    """
    n = len(r)
    counts = {s: int(np.count_nonzero(r.status == i)) for i, s in enumerate(STATUSES)}
    ok = counts["stable"]
    meets = (int(np.count_nonzero((r.status == STATUSES.index("stable")) & meets_margins(r)))
             if c.margins and n else None)
    margins: dict = {}
    if c.margins:
        for k, loop in enumerate(LOOPS):
            if np.all(np.isnan(r.margins[:, k])):
                continue
            margins[loop] = {part: {name: _spread(r.margins[:, k, j, i], "min")
                                    for i, name in enumerate(MARGINS)}
                             for j, part in enumerate(PARTS)}
        margins["meets_requirements_fraction"] = _num(np.mean(meets_margins(r))) if n else None
        margins["requirements"] = {"gain_margin_db": REQUIRED_GM_DB,
                                   "phase_margin_deg": REQUIRED_PM_DEG,
                                   "delay_margin_s": "two control periods plus the sample's "
                                                     "motor rise time"}
    return {
        "vehicle": c.vehicle.name, "gains": c.gains_label, "scenario": c.scenario,
        "duration_s": _num(len(c.time) * (c.time[1] - c.time[0])) if len(c.time) > 1 else None,
        "seed": c.seed, "samples": n, "distributions": c.distributions.to_dict(),
        "status_counts": counts, "stable": ok,
        "stable_fraction": ok / n if n else None,
        "stable_fraction_lower_95": clopper_pearson_lower(ok, n),
        "meets_requirements": meets,
        "meets_requirements_fraction": meets / n if meets is not None else None,
        "meets_requirements_lower_95": (clopper_pearson_lower(meets, n) if meets is not None
                                        else None),
        "confidence": CONFIDENCE,
        "tracking": {a: {"ise": _spread(r.ise[:, j], "max")} for j, a in enumerate(AXES)},
        "margins": margins,
        "worst": [sample_record(c, r, i) for i in worst_rows(r, worst)],
        "assumptions": [
            "a sample passes when its verdict is stable: not diverged, not oscillating, "
            "tracking and not saturated most of the run (rotortune.sim.verdict)",
            "the samples are independent draws from the stated distributions: the bound holds "
            "for plants drawn so, not for a plant outside them",
            "the controller keeps the nominal hover thrust, mixer and inverse tables",
            "margins are each loop's linear model at the sample's hover; the products of "
            "inertia are in the runs, not in the margins",
        ],
    }


__all__ = ["CONFIDENCE", "QUANTILES", "certificate", "clopper_pearson_lower", "meets_margins",
           "sample_record", "tracking_score", "worst_rows"]
