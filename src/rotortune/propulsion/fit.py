"""Fitting unit models to bench data, with the fit report every model carries.

`fit_unit` fits a single unit's polynomial, or for a coaxial unit both the Takagi-Sugeno model
and the (3, 3, 1) polynomial baseline and keeps the one with the lower held-out error. The
report gives RMSE, R², max error, leave-one-voltage-level-out error, the validity box and
every assumption made on the way.
"""
from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from rotortune.bench.data import BenchData
from rotortune.bench.speed import rotor_speed
from rotortune.bench.start import start_duty
from rotortune.core.errors import InputError
from rotortune.propulsion.model import VOLTAGE_RULE, UnitModel, ValidityBox
from rotortune.propulsion.polynomial import PolynomialModel, design_matrix
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

Family = Literal["auto", "polynomial", "takagi-sugeno"]
DEFAULT_ORDERS = {"single": (3, 1), "coaxial": (3, 3, 1)}
MAX_CONDITION = 1e8
#: report key suffix of each output's unit
SUFFIX = {"thrust_n": "n", "torque_nm": "nm", "current_a": "a"}
SHORT = {"thrust_n": "thrust", "torque_nm": "torque", "current_a": "current"}


def fit_polynomial(data: BenchData, orders: tuple[int, ...] | None = None,
                   notes: list[str] | None = None) -> PolynomialModel:
    """Least-squares polynomial of (duty[, duty_lower], voltage) for every measured output.

    The voltage order is lowered to what the number of voltage levels can identify (one
    battery: order 0) and duty orders are lowered while the scaled design matrix is
    ill-conditioned; each change is appended to `notes`.
    """
    notes = [] if notes is None else notes
    x = data.inputs()
    fitted = list(DEFAULT_ORDERS[data.kind] if orders is None else orders)
    if len(fitted) != x.shape[1]:
        raise InputError(f"a {data.kind} unit needs {x.shape[1]} orders "
                         f"({', '.join(_input_names(data))}), got {len(fitted)}",
                         field="orders")
    if any(o < 0 for o in fitted):
        raise InputError("orders must be >= 0", field="orders")
    _, level_v = data.voltage_levels()
    if fitted[-1] > len(level_v) - 1:
        notes.append(f"data spans {len(level_v)} voltage level(s) "
                     f"({', '.join(f'{v:.2f}' for v in level_v)} V): voltage order "
                     f"{fitted[-1]} cannot be identified, fitted order {len(level_v) - 1}")
        fitted[-1] = len(level_v) - 1
    for duty_axis in range(x.shape[1] - 1):
        distinct = len(np.unique(np.round(x[:, duty_axis], 6)))
        if fitted[duty_axis] > distinct - 1:
            notes.append(f"only {distinct} distinct {_input_names(data)[duty_axis]} values: "
                         f"order lowered from {fitted[duty_axis]} to {distinct - 1}")
            fitted[duty_axis] = distinct - 1
    while True:
        a = design_matrix(x, tuple(fitted))
        if len(x) < a.shape[1]:
            raise InputError(f"{len(x)} bench points cannot fit {a.shape[1]} polynomial "
                             f"coefficients (orders {tuple(fitted)}): lower the orders or "
                             "measure more steps", file=data.sources[0])
        norms = np.linalg.norm(a, axis=0)
        norms[norms == 0] = 1.0
        cond = np.linalg.cond(a / norms)
        duty_orders = fitted[:-1]
        if cond <= MAX_CONDITION or max(duty_orders) <= 1:
            break
        k = int(np.argmax(duty_orders))
        notes.append(f"design ill-conditioned (condition {cond:.2g}): duty order lowered "
                     f"from {fitted[k]} to {fitted[k] - 1}")
        fitted[k] -= 1
    if cond > MAX_CONDITION:
        notes.append(f"warning: design matrix condition {cond:.2g} stays above "
                     f"{MAX_CONDITION:.0g}; coefficients are poorly determined")
    shape = tuple(o + 1 for o in fitted)
    outputs, validity = _voltage_reference(data, fitted[-1], notes)
    coef = {k: (np.linalg.lstsq(a / norms, y, rcond=None)[0] / norms).reshape(shape)
            for k, y in outputs.items()}
    return PolynomialModel(data.kind, validity, {}, tuple(fitted), coef)


def _voltage_reference(data: BenchData, voltage_order: int, notes: list[str] | None):
    """Outputs to fit and the validity: with no voltage term (one battery), the outputs are
    first normalised by the voltage rule to the level's median voltage, which the model then
    scales from at every voltage (the sag within the run included)."""
    x = data.inputs()
    box = ValidityBox.of(x)
    outputs = data.outputs()
    if voltage_order > 0:
        return outputs, box
    _, level_v = data.voltage_levels()
    v_ref = float(np.median(data.voltage_v))
    scale = (v_ref / data.voltage_v) ** 2  # the voltage rule, from each row's voltage
    if notes is not None and len(level_v) == 1:
        notes.append(f"one voltage level: the outputs normalised to {v_ref:.2f} V by the "
                     f"voltage rule (the run sagged from {data.voltage_v.max():.2f} to "
                     f"{data.voltage_v.min():.2f} V), the model scaled by it from there")
    return ({k: y * scale for k, y in outputs.items()},
            replace(box, fitted_v=(v_ref, v_ref)))


def fit_takagi_sugeno(data: BenchData, rules: int = 6, seed: int = 0,
                      notes: list[str] | None = None) -> TakagiSugenoModel:
    """Takagi-Sugeno model of a coaxial unit (see `TakagiSugenoModel.fit`).

    The consequents' voltage slopes are fitted only where the data spans two or more
    voltage levels (one battery: none, noted in `notes`), as the polynomial's voltage order.
    """
    if data.kind != "coaxial":
        raise InputError("the Takagi-Sugeno model is for coaxial units (two duties)")
    x = data.inputs()
    if len(x) < rules * 4 * 2:
        raise InputError(f"{len(x)} bench points are too few for {rules} fuzzy rules "
                         f"(need at least {rules * 8})", file=data.sources[0])
    _, level_v = data.voltage_levels()
    voltage_order = min(1, len(level_v) - 1)
    if voltage_order == 0 and notes is not None:
        notes.append(f"data spans 1 voltage level ({level_v[0]:.2f} V): the fuzzy rules' "
                     "voltage slopes cannot be identified, fitted without (order 0)")
    outputs, validity = _voltage_reference(data, voltage_order, notes)
    return TakagiSugenoModel.fit(x, outputs, validity, rules=rules, seed=seed,
                                 voltage_order=voltage_order)


def fit_unit(
    data: BenchData,
    *,
    family: Family = "auto",
    orders: tuple[int, ...] | None = None,
    rules: int = 6,
    seed: int = 0,
) -> UnitModel:
    """Fit a unit model to bench data and attach its fit report.

    Parameters
    ----------
    data : BenchData
        From `rotortune.bench.load_bench`.
    family : {"auto", "polynomial", "takagi-sugeno"}
        ``auto``: polynomial for single units; for coaxial units both families are fitted
        and the one with the lower held-out thrust error is kept.
    orders : tuple of int, optional
        Polynomial orders; default (3, 1) single, (3, 3, 1) coaxial.
    rules : int
        Fuzzy rules of the Takagi-Sugeno model.
    seed : int
        Seed of the Takagi-Sugeno start and of cross-validation folds.

    Returns
    -------
    UnitModel
        With ``model.report`` holding the fit report.

    Examples
    --------
    >>> from rotortune.bench.data import load_bench
    >>> from rotortune.pipeline.reference import reference_folder
    >>> bench = reference_folder("kruk") / "bench"
    >>> model = fit_unit(load_bench(sorted(bench.glob("single_*.csv"))))
    >>> r = model.report
    >>> model.family, model.orders, r["validation"], r["voltages_v"]
    ('polynomial', (3, 1), 'leave-one-voltage-level-out', [20.958, 23.058, 25.153])
    >>> thrust = r["thrust"]
    >>> round(thrust["rmse_n"], 4), round(thrust["r2"], 5), round(thrust["lovo_rmse_n"], 4)
    (0.0546, 0.99993, 0.0822)

    One battery voltage cannot identify a voltage term; the order is lowered, and noted:

    >>> notes = []
    >>> fit_polynomial(load_bench(bench / "single_25.2v.csv"), notes=notes).orders, notes
    ((3, 0), ['data spans 1 voltage level(s) (25.15 V): voltage order 1 cannot be identified,
    fitted order 0', 'one voltage level: the outputs normalised to 25.15 V by the voltage rule
    (the run sagged from 25.20 to 24.81 V), the model scaled by it from there'])
    """
    if family == "takagi-sugeno" and data.kind != "coaxial":
        raise InputError("the Takagi-Sugeno model is for coaxial units", field="family")
    names: list[str] = []
    if family in ("auto", "takagi-sugeno") and data.kind == "coaxial":
        names.append("takagi-sugeno")
    if family in ("auto", "polynomial"):
        names.append("polynomial")
    groups, validation = _validation_groups(data, seed)
    results = []
    skipped = []
    for name in names:
        notes: list[str] = []
        seeds = [seed] if name == "polynomial" else [seed + k for k in range(TS_SEEDS)]

        def fit(d: BenchData, s: int, notes: list[str] | None = None,
                name: str = name) -> UnitModel:
            if name == "polynomial":
                return fit_polynomial(d, orders, notes)
            return fit_takagi_sugeno(d, rules, s, notes)

        try:
            model = fit(data, seed, notes)
        except InputError as exc:
            if family != "auto" or len(names) == 1:
                raise
            skipped.append(f"{name} model not fitted: {exc.message}")
            continue
        held = [_held_out(lambda d, s=s: fit(d, s), data, groups) for s in seeds[:1]]
        results.append(_Candidate(name, model, notes, held, groups, data.thrust_n,
                                  lambda s, fit=fit: _held_out(lambda d: fit(d, s), data,
                                                                groups), seeds[1:]))
    if not results:
        raise InputError("no model family could be fitted: " + "; ".join(skipped),
                         file=data.sources[0])
    best, why = _choose(results, validation)
    chosen = results[best]
    report = _report(data, chosen.model, chosen.held[0], validation, chosen.notes + skipped)
    if len(results) > 1:
        report["candidates"] = [c.to_dict(i == best) for i, c in enumerate(results)]
        report["assumptions"].append(why)
    object.__setattr__(chosen.model, "report", report)
    return chosen.model


#: Takagi-Sugeno fits per candidate (seeds seed, seed + 1, ...): their held-out spread is
#: part of what a family must beat to be chosen over the simpler polynomial
TS_SEEDS = 3


class _Candidate:
    """One family's fit and its held-out thrust errors per seed and validation fold."""

    def __init__(self, family, model, notes, held, groups, thrust, held_at=None,
                 more_seeds=()):
        self.family, self.model, self.notes, self.held = family, model, notes, held
        self._groups, self._thrust = groups, thrust
        self._held_at, self._more_seeds = held_at, list(more_seeds)
        self._score()

    def _score(self) -> None:
        held, groups, thrust = self.held, self._groups, self._thrust
        ok = [h for h in held if h is not None]
        self.score = (float(np.mean([_rmse(h["thrust_n"] - thrust) for h in ok]))
                      if ok and len(ok) == len(held) else np.inf)
        self.folds = np.full((len(held), 0), np.nan)
        if groups is not None and np.isfinite(self.score):
            g = np.unique(groups)
            self.folds = np.array([[_rmse(h["thrust_n"][groups == k] - thrust[groups == k])
                                    for k in g] for h in ok])

    def more_seeds(self) -> None:
        """Held-out errors at the further seeds too (fitted only when they can decide)."""
        if self._held_at is not None and self._more_seeds:
            self.held = self.held + [self._held_at(s) for s in self._more_seeds]
            self._more_seeds = []
            self._score()

    def to_dict(self, chosen: bool) -> dict[str, Any]:
        return {"family": self.family, "heldout_rmse_n": _num(self.score), "chosen": chosen,
                "seeds": len(self.held),
                "fold_rmse_n": [[_num(v) for v in row] for row in self.folds]}


def _choose(results: list[_Candidate], validation: str) -> tuple[int, str]:
    """The candidate kept and why: the lowest held-out thrust error, unless the polynomial
    (the simpler family: linear in its coefficients, one solution, no seed) is within the
    spread of the per-fold differences across seeds and folds."""
    scores = [c.score for c in results]
    text = " vs ".join(f"{c.family} {c.score:.4g} N" for c in results)
    if not np.isfinite(scores).any():
        return 0, f"no held-out error ({validation}): {results[0].family} kept"
    best = int(np.argmin(scores))
    poly = next((i for i, c in enumerate(results) if c.family == "polynomial"), None)
    if poly is None or poly == best or not np.isfinite(scores[poly]):
        return best, f"model chosen by {validation} thrust error: {results[best].family} ({text})"
    results[best].more_seeds()
    scores = [c.score for c in results]
    text = " vs ".join(f"{c.family} {c.score:.4g} N" for c in results)
    a, b = results[best].folds, results[poly].folds
    diff = (a - b[0][None, :]).ravel() if a.size and b.size else np.zeros(0)
    spread = float(np.std(diff, ddof=1)) if diff.size > 1 else 0.0
    gain = scores[poly] - scores[best]
    if gain <= spread:
        return poly, (f"model chosen by {validation} thrust error: polynomial ({text}); "
                      f"{results[best].family} is better by {gain:.3g} N, within the spread "
                      f"of its per-fold differences across {a.shape[0]} seed(s) and "
                      f"{a.shape[1]} folds ({spread:.3g} N), so the simpler family is kept "
                      "(linear in its coefficients: one solution, no seed)")
    return best, (f"model chosen by {validation} thrust error: {results[best].family} ({text}; "
                  f"better by {gain:.3g} N, beyond the spread across seeds and folds, "
                  f"{spread:.3g} N)")


def _input_names(data: BenchData) -> tuple[str, ...]:
    return ("duty", "voltage") if data.kind == "single" else ("duty_upper", "duty_lower",
                                                              "voltage")


def _validation_groups(data: BenchData, seed: int):
    level, level_v = data.voltage_levels()
    if len(level_v) >= 2:
        return level, "leave-one-voltage-level-out"
    if len(data) >= 10:
        rng = np.random.default_rng(seed)
        return rng.permutation(len(data)) % 5, "5-fold cross-validation"
    return None, "none (too few points)"


def _held_out(fit, data: BenchData, groups) -> dict[str, np.ndarray] | None:
    """Every row predicted by a model fitted without its group."""
    if groups is None:
        return None
    pred = {k: np.full(len(data), np.nan) for k in data.outputs()}
    for g in np.unique(groups):
        test = groups == g
        try:
            model = fit(data.select(~test))
        except InputError:
            return None
        for k in pred:
            pred[k][test] = model.evaluate(data.inputs()[test], k)
    return pred


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e)))


def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _report(data, model, held, validation, notes) -> dict[str, Any]:
    x = data.inputs()
    level, level_v = data.voltage_levels()
    out: dict[str, Any] = {
        "family": model.family, "kind": data.kind, "rows": len(data),
        "voltages_v": [round(float(v), 3) for v in level_v],
        "validation": validation,
        "validity": {"lower": list(model.validity.lower), "upper": list(model.validity.upper),
                     "inputs": list(model.inputs)},
        "voltage_rule": VOLTAGE_RULE,
    }
    if isinstance(model, PolynomialModel):
        out["orders"] = list(model.orders)
    else:
        out["rules"] = model.rules
    lovo = validation.startswith("leave-one")
    for k in ("thrust_n", "torque_nm", "current_a"):
        short, sfx = SHORT[k], SUFFIX[k]
        if k not in model.outputs:
            out[short] = None
            continue
        y = data.outputs()[k]
        e = model.evaluate(x, k) - y
        ss = float(np.sum((y - y.mean()) ** 2))
        entry: dict[str, Any] = {f"rmse_{sfx}": _rmse(e),
                                 "r2": 1.0 - float(np.sum(e * e)) / ss if ss > 0 else None,
                                 f"max_err_{sfx}": float(np.max(np.abs(e))),
                                 f"lovo_rmse_{sfx}": None}
        if held is not None:
            eh = held[k] - y
            if lovo:
                entry[f"lovo_rmse_{sfx}"] = _rmse(eh)
                entry["lovo_by_level"] = [
                    {"voltage_v": round(float(v), 3), f"rmse_{sfx}": _rmse(eh[level == i])}
                    for i, v in enumerate(level_v)]
            else:
                entry[f"cv_rmse_{sfx}"] = _rmse(eh)
        out[short] = entry
    out["monotone"] = _monotone(model, 2 * out["thrust"]["rmse_n"])
    out["esc_start"] = start_duty(data).to_dict()
    out["rotor_speed"] = rotor_speed(data).to_dict()
    assumptions = list(data.assumptions) + notes
    if lovo and len(level_v) == 2:
        assumptions.append("two voltage levels: each leave-one-level-out fit sees a single "
                           "voltage, so its error measures extrapolation to the other battery "
                           "without any voltage dependence; three or more battery voltages "
                           "make it an interpolation check")
    assumptions.append(VOLTAGE_RULE)
    box = model.validity
    if box.support is not None:
        out["validity"].update(support=[list(p) for p in box.support], band=box.band,
                               measures_split=box.measures_split)
        if not box.measures_split:
            ends = " to ".join(f"({a:.3g}, {b:.3g})" for a, b in box.support)
            assumptions.append(
                f"the bench drove both motors along one duty line only ({ends}, upper and "
                "lower duty): a yaw torque made by splitting the duties is extrapolated; "
                f"every evaluation farther than {box.band:g} in duty from the measured pairs "
                "is flagged")
    if not out["monotone"]:
        assumptions.append("warning: fitted thrust is not increasing with duty everywhere in "
                           "the validity box; the inverse may jump where it falls")
    out["assumptions"] = assumptions
    out["sources"] = [{"file": Path(s).name, "sha256": _sha256(s)} for s in data.sources]
    return out


def _monotone(model: UnitModel, tolerance_n: float) -> bool:
    """Thrust non-decreasing along the equal-duty path at the box's voltage extremes.

    Dips smaller than `tolerance_n` (twice the fit RMSE: noise, mostly in the ESC dead zone)
    do not count.
    """
    lo, hi = model.validity.lower, model.validity.upper
    s = np.linspace(max(lo[0], 0.0), hi[0], 201)
    for v in (lo[-1], hi[-1]):
        duty = s if model.kind == "single" else np.column_stack([s, s])
        t = model.thrust(duty, v)
        if np.any(np.maximum.accumulate(t) - t > tolerance_n):
            return False
    return True


def _sha256(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None
