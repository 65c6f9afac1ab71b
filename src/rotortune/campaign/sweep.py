"""Design sweeps: a base vehicle file and its variants (a unit's model swapped for another
fitted one, positions, battery, mass), each tuned and checked, ranked.

This module reads the sweep file, writes each variant's vehicle file and ranks the results;
`rotortune.pipeline.sweep` runs the tunings and checks and resumes an interrupted sweep.

A sweep file (YAML; paths relative to it)::

    name: kruk-propellers
    vehicle: kruk                      # a vehicle file, or a bundled name
    tune: {budget: 8, seed: 0}         # rotortune tune's options (robust, structure too)
    check: {samples: 200, seed: 0, scenario: full-manoeuvre}
    variants:
      - name: 15in                     # the base as it is
      - name: 14in
        kinds: {single: {model: models/single-14in.json}}   # every single unit
      - name: long-arms
        units: {front-right: {position_m: [0.22, 0.50, -0.04]}}
        mass_kg: 8.1
        battery: {voltage_empty_v: 20.4}

A unit edit sets ``model``, ``position_m`` or ``rotor`` of the units named (``units``) or of
every unit of a kind (``kinds``: single, coaxial); ``battery`` is merged into the base's
battery section; ``mass_kg``, ``inertia_kgm2`` and ``center_of_mass_m`` replace the base's.

The ranking: the check's lower bound of the fraction that flies (higher first), then the
share of samples meeting every margin requirement, then tracking (the sum over axes of the
check's median ISE over the best variant's, lower first).

Examples
--------
>>> import tempfile
>>> with tempfile.TemporaryDirectory() as tmp:
...     f = Path(tmp) / "sweep.yaml"
...     _ = f.write_text("name: s\\nvehicle: kruk\\nvariants:\\n  - name: base\\n"
...                      "  - {name: heavy, mass_kg: 8.5}\\n")
...     sweep = load_sweep(f)
...     path = write_variant(sweep, sweep.variants[1], Path(tmp) / "heavy.yaml")
...     from rotortune.airframe.vehicle import load_vehicle
...     print([v.name for v in sweep.variants], load_vehicle(path).mass_kg)
['base', 'heavy'] 8.5
>>> try:
...     SweepFile.model_validate({"name": "s", "vehicle": "kruk", "variants": [
...         {"name": "a"}, {"name": "a"}]})
... except ValueError as exc:
...     print("twice" in str(exc))
True
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator

from rotortune.airframe.effectiveness import operating_point, summarize
from rotortune.airframe.vehicle import load_vehicle, resolve_vehicle_path
from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.core.yamlfile import read_yaml, validate


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class UnitEdit(_Strict):
    """What a variant changes in a unit."""

    model: str | None = None
    position_m: tuple[float, float, float] | None = None
    rotor: dict | None = None


class Variant(_Strict):
    """One design of the sweep: the base vehicle with these edits."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    units: dict[str, UnitEdit] = Field(default_factory=dict)
    kinds: dict[Literal["single", "coaxial"], UnitEdit] = Field(default_factory=dict)
    mass_kg: float | None = Field(default=None, gt=0)
    inertia_kgm2: dict[str, float] | None = None
    center_of_mass_m: tuple[float, float, float] | None = None
    battery: dict | None = None


class TuneOptions(_Strict):
    budget: int = Field(default=8, ge=0, le=200)
    seed: int = 0
    robust: Literal["cautious", "nominal"] = "cautious"
    structure: Literal["cascade", "px4", "ardupilot"] | None = None


class CheckOptions(_Strict):
    samples: int = Field(default=200, ge=1)
    seed: int = 0
    scenario: str = "full-manoeuvre"
    margins: bool = True


class SweepFile(_Strict):
    """The sweep file's schema."""

    name: str = Field(min_length=1)
    description: str = ""
    vehicle: str
    tune: TuneOptions = TuneOptions()
    check: CheckOptions = CheckOptions()
    variants: list[Variant] = Field(min_length=1)

    @field_validator("variants")
    @classmethod
    def _unique(cls, v: list[Variant]) -> list[Variant]:
        seen: set[str] = set()
        for x in v:
            if x.name in seen:
                raise ValueError(f"variant '{x.name}' given twice")
            seen.add(x.name)
        return v


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file with its paths resolved."""

    path: Path
    spec: SweepFile
    vehicle_path: Path

    @property
    def variants(self) -> list[Variant]:
        return self.spec.variants

    def resolve(self, p: str) -> Path:
        """A path of the sweep file, absolute."""
        q = Path(p)
        return q if q.is_absolute() else (self.path.parent / q).resolve()


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; InputError naming the field and line otherwise."""

    path = Path(path)
    doc, root = read_yaml(path, "sweep file not found")
    if not isinstance(doc, dict):
        raise InputError("expected a YAML mapping of sweep fields", file=path)
    spec = validate(SweepFile, doc, file=path, root=root)
    vpath = resolve_vehicle_path(spec.vehicle)
    if not vpath.is_absolute() and not vpath.exists():
        vpath = path.parent / spec.vehicle
    if not vpath.is_file():
        raise InputError(f"vehicle file not found: {spec.vehicle}", file=path, field="vehicle")
    sweep = Sweep(path.resolve(), spec, vpath.resolve())
    base, _ = read_yaml(sweep.vehicle_path, "vehicle file not found")
    names = {u.get("name") for u in base.get("units", []) if isinstance(u, dict)}
    for i, v in enumerate(spec.variants):
        for unit in v.units:
            if unit not in names:
                raise InputError(f"variant '{v.name}': no unit '{unit}' in the vehicle file "
                                 f"({', '.join(sorted(str(n) for n in names))})", file=path,
                                 field=f"variants[{i}].units.{unit}")
        for edit in [*v.units.values(), *v.kinds.values()]:
            if edit.model is not None and not sweep.resolve(edit.model).is_file():
                raise InputError(f"variant '{v.name}': model file not found: {edit.model}",
                                 file=path, field=f"variants[{i}]")
    return sweep


def variant_document(sweep: Sweep, variant: Variant) -> dict:
    """The variant's vehicle file as a document: the base's, every model path absolute, the
    variant's edits applied."""
    base, _ = read_yaml(sweep.vehicle_path, "vehicle file not found")
    doc = copy.deepcopy(base)
    folder = sweep.vehicle_path.parent
    for u in doc["units"]:
        u["model"] = str((folder / u["model"]).resolve())
        edits = [e for e in (variant.kinds.get(u.get("kind")), variant.units.get(u["name"]))
                 if e is not None]
        for e in edits:
            if e.model is not None:
                u["model"] = str(sweep.resolve(e.model))
            if e.position_m is not None:
                u["position_m"] = list(e.position_m)
            if e.rotor is not None:
                u["rotor"] = {**(u.get("rotor") or {}), **e.rotor}
    if variant.mass_kg is not None:
        doc["mass_kg"] = variant.mass_kg
    if variant.inertia_kgm2 is not None:
        doc["inertia_kgm2"] = {**doc.get("inertia_kgm2", {}), **variant.inertia_kgm2}
    if variant.center_of_mass_m is not None:
        doc["center_of_mass_m"] = list(variant.center_of_mass_m)
    if variant.battery is not None:
        doc["battery"] = {**doc.get("battery", {}), **variant.battery}
    doc["name"] = f"{doc.get('name', 'vehicle')} ({variant.name})"
    return doc


def write_variant(sweep: Sweep, variant: Variant, path: str | Path) -> Path:
    """Write the variant's vehicle file (atomically) and check that it loads."""

    text = (f"# rotortune sweep {sweep.spec.name}: variant {variant.name} of "
            f"{sweep.vehicle_path}\n" + yaml.safe_dump(variant_document(sweep, variant),
                                                       sort_keys=False))
    path = write_text_atomic(path, text)
    load_vehicle(path)  # a variant that is no vehicle is refused here, with its field
    return path


def design_numbers(vehicle) -> dict:
    """What a design offers before any tuning, at mid battery: the highest hover duty of its
    motors, thrust-to-weight at full and at empty battery, and the battery current at hover
    (the units' model currents at their hover duties)."""

    s = summarize(vehicle)
    bat = vehicle.spec.battery
    mid = 0.5 * (bat.voltage_full_v + bat.voltage_empty_v)
    hover = operating_point(vehicle, mid)
    current = 0.0
    for u, h in zip(vehicle.units, hover.units):
        if "current_a" in u.model.outputs:
            current += float(u.model.current(np.asarray(h.duty), mid)[0])
    return {"hover_duty_max": max(max(h.duty) for h in hover.units),
            "thrust_to_weight_full": s.full.thrust_to_weight,
            "thrust_to_weight_empty": s.empty.thrust_to_weight,
            "hover_current_a": current if all("current_a" in u.model.outputs
                                              for u in vehicle.units) else None,
            "voltage_v": mid}


def _margin_floor(loops: dict) -> dict:
    """The tuned gains' smallest gain and phase margins over loops and corners."""
    gm: list[float] = []
    pm: list[float] = []
    ok: list[bool] = []
    for loop in loops.values():
        margins = loop.get("margins")
        for part in margins.values() if isinstance(margins, dict) else []:
            if isinstance(part, dict):
                if part.get("gain_margin_db") is not None:
                    gm.append(float(part["gain_margin_db"]))
                if part.get("phase_margin_deg") is not None:
                    pm.append(float(part["phase_margin_deg"]))
                ok.append(bool(part.get("ok")))
    return {"gain_margin_db_min": min(gm) if gm else None,
            "phase_margin_deg_min": min(pm) if pm else None,
            "margins_ok": all(ok) if ok else None}


def variant_row(name: str, design: dict, tuning: dict, cert: dict) -> dict:
    """One row of the ranked table, from a variant's design numbers, tuning summary
    (`rotortune.tuning.output.summary`) and check certificate."""
    ise = {a: t["ise"].get("q50") for a, t in cert["tracking"].items()}
    return {"variant": name, **design, **_margin_floor(tuning.get("loops", {})),
            "stable_fraction": cert["stable_fraction"],
            "stable_fraction_lower_95": cert["stable_fraction_lower_95"],
            "margins_met_fraction": (cert.get("margins") or {}).get(
                "meets_requirements_fraction"),
            "tracking_ise_median": ise,
            "gains": {lp: v.get("gains") for lp, v in tuning.get("loops", {}).items()}}


def rank(rows: list[dict]) -> list[dict]:
    """The rows ranked (see the module's description), each with ``rank`` and
    ``tracking_score`` (1 for the best-tracking variant)."""
    axes = sorted({a for r in rows for a in r["tracking_ise_median"]})
    best = {a: min((r["tracking_ise_median"][a] for r in rows
                    if r["tracking_ise_median"].get(a) is not None), default=None)
            for a in axes}

    def score(r: dict) -> float:
        total = 0.0
        for a in axes:
            v, b = r["tracking_ise_median"].get(a), best[a]
            total += float("inf") if v is None else (v / b if b else 1.0)
        return total / max(len(axes), 1)

    for r in rows:
        r["tracking_score"] = score(r)
    ranked = sorted(rows, key=lambda r: (-r["stable_fraction_lower_95"],
                                         -(r["margins_met_fraction"] or 0.0),
                                         r["tracking_score"], r["variant"]))
    for i, r in enumerate(ranked):
        r["rank"] = i + 1
        if not np.isfinite(r["tracking_score"]):
            r["tracking_score"] = None  # a diverged median: no score
    return ranked


__all__ = ["CheckOptions", "Sweep", "SweepFile", "TuneOptions", "UnitEdit", "Variant",
           "design_numbers", "load_sweep", "rank", "variant_document", "variant_row",
           "write_variant"]
