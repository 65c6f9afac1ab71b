"""Unit-model files: JSON with a schema version, read back exactly as written.

Floats are written with Python's shortest round-trip representation, so a model saved and
loaded again evaluates bit for bit the same.

Examples
--------
>>> import tempfile
>>> from rotortune.pipeline.reference import reference_folder
>>> single = load_model(reference_folder("kruk") / "models" / "single.json")
>>> single.family, single.orders, model_to_dict(single)["inputs"]
('polynomial', (3, 1), ['duty', 'voltage_v'])
>>> with tempfile.TemporaryDirectory() as tmp:
...     again = load_model(save_model(single, Path(tmp) / "single.json"))
>>> again.thrust([0.3, 0.7], 23.0) - single.thrust([0.3, 0.7], 23.0)  # bit for bit
array([0., 0.])
>>> doc = model_to_dict(single)
>>> doc["schema_version"] = 2
>>> try:
...     model_from_dict(doc, "single.json")
... except InputError as exc:
...     print(exc)
single.json, field 'schema_version': expected an integer from 1 to 1 (got 2; a newer rotortune
wrote it?)
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rotortune.core.errors import InputError
from rotortune.core.files import write_text_atomic
from rotortune.propulsion.model import SUPPORT_BAND, UnitModel, ValidityBox
from rotortune.propulsion.polynomial import PolynomialModel
from rotortune.propulsion.takagi_sugeno import TakagiSugenoModel

SCHEMA = "rotortune.unit-model"
SCHEMA_VERSION = 1
_FAMILIES: dict[str, type[PolynomialModel] | type[TakagiSugenoModel]] = {
    "polynomial": PolynomialModel, "takagi-sugeno": TakagiSugenoModel}


def model_to_dict(model: UnitModel) -> dict[str, Any]:
    """The JSON document of `model`."""
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "kind": model.kind,
        "family": model.family,
        "inputs": list(model.inputs),
        "outputs": list(model.outputs),
        "validity": _validity_doc(model.validity),
        "parameters": model.to_dict(),
        "report": _plain(model.report),
    }


def model_from_dict(doc: Any, source: str | None = None) -> UnitModel:
    """Build a model from its JSON document; errors name the field that is wrong."""
    def need(cond, field, what):
        if not cond:
            raise InputError(f"expected {what}", file=source, field=field)

    need(isinstance(doc, dict), "(top)", "a JSON object")
    need(doc.get("schema") == SCHEMA, "schema", f"'{SCHEMA}' (is this a unit-model file?)")
    ver = doc.get("schema_version")
    need(isinstance(ver, int) and 1 <= ver <= SCHEMA_VERSION, "schema_version",
         f"an integer from 1 to {SCHEMA_VERSION} (got {ver!r}; a newer rotortune wrote it?)")
    need(doc.get("kind") in ("single", "coaxial"), "kind", "'single' or 'coaxial'")
    need(doc.get("family") in _FAMILIES, "family", "'polynomial' or 'takagi-sugeno'")
    need(doc["family"] != "takagi-sugeno" or doc["kind"] == "coaxial", "kind",
         "'coaxial' for a takagi-sugeno model (it takes two duties)")
    n_inputs = 2 if doc["kind"] == "single" else 3
    val = doc.get("validity")
    need(isinstance(val, dict), "validity", "an object with 'lower' and 'upper'")
    for side in ("lower", "upper"):
        need(isinstance(val.get(side), list) and len(val[side]) == n_inputs
             and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                     and math.isfinite(v) for v in val[side]),
             f"validity.{side}", f"{n_inputs} finite numbers")
    support = val.get("support")
    need(support is None or (doc["kind"] == "coaxial" and isinstance(support, list)
                             and 1 <= len(support) and all(
                                 isinstance(p, list) and len(p) == 2 and all(
                                     isinstance(c, (int, float)) and not isinstance(c, bool)
                                     and math.isfinite(c) for c in p) for p in support)),
         "validity.support", "a list of [duty_upper, duty_lower] pairs (coaxial units only)")
    band = val.get("band", SUPPORT_BAND)
    need(isinstance(band, (int, float)) and not isinstance(band, bool) and 0 <= band < 1,
         "validity.band", "a duty distance from 0 to 1")
    fitted_v = val.get("fitted_v")
    need(fitted_v is None or (isinstance(fitted_v, list) and len(fitted_v) == 2 and all(
        isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) and c > 0
        for c in fitted_v) and fitted_v[0] <= fitted_v[1]),
         "validity.fitted_v", "[lowest, highest] voltage evaluated as fitted (V > 0)")
    need(isinstance(doc.get("parameters"), dict), "parameters", "an object")
    validity = ValidityBox(tuple(map(float, val["lower"])), tuple(map(float, val["upper"])),
                           None if support is None else tuple((float(a), float(b))
                                                              for a, b in support),
                           float(band),
                           None if fitted_v is None else (float(fitted_v[0]), float(fitted_v[1])))
    try:
        model = _FAMILIES[doc["family"]].from_dict(doc["kind"], validity,
                                                   doc.get("report") or {}, doc["parameters"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed {doc['family']} parameters ({exc})", file=source,
                         field="parameters") from None
    need("thrust_n" in model.outputs, "parameters", "a thrust_n output")
    if isinstance(model, PolynomialModel):
        need(len(model.orders) == n_inputs, "parameters.orders", f"{n_inputs} orders")
    need(all(np.all(np.isfinite(v)) for v in _arrays(model.to_dict())), "parameters",
         "finite numbers")
    return model


def _validity_doc(validity: ValidityBox) -> dict[str, Any]:
    doc: dict[str, Any] = {"lower": list(validity.lower), "upper": list(validity.upper)}
    if validity.support is not None:
        doc["support"] = [list(p) for p in validity.support]
        doc["band"] = validity.band
    if validity.fitted_v is not None:
        doc["fitted_v"] = list(validity.fitted_v)
    return doc


def save_model(model: UnitModel, path: str | Path) -> Path:
    """Write `model` to `path` as JSON, atomically."""
    text = json.dumps(model_to_dict(model), indent=1, allow_nan=False)
    return write_text_atomic(path, text + "\n")


def load_model(path: str | Path) -> UnitModel:
    """Read a unit-model JSON file.

    Raises
    ------
    InputError
        Missing file, invalid JSON (with line and column), or a document that is not a
        unit model; the message names the field.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("unit-model file not found", file=path) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg} (column {exc.colno})", file=path,
                         line=exc.lineno) from None
    return model_from_dict(doc, str(path))


def _arrays(params):
    """Every number of a model's parameters, as float arrays (nested dicts included)."""
    if isinstance(params, dict):
        for v in params.values():
            yield from _arrays(v)
    else:
        yield np.asarray(params, dtype=float)


def _plain(obj):
    """Report values as JSON-safe plain Python (non-finite floats become null)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if np.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj
