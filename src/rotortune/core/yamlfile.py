"""YAML documents read with the location of every field, for errors that name the line.

One reader for every YAML file rotortune takes (vehicle, scenario, gains): the document and
its node tree. One translation of a pydantic validation error into a located `InputError`
(`validate`, `validation_error`): the field path, the line of that field, a message in the
file's terms.

Examples
--------
>>> from pydantic import BaseModel, ConfigDict
>>> class Battery(BaseModel):
...     model_config = ConfigDict(extra="forbid")
...     cells: int
>>> text = "battery:\\n  celss: 6\\n"
>>> try:
...     validate(Battery, yaml.safe_load(text)["battery"], file="v.yaml",
...              root=yaml.compose(text), prefix=("battery",))
... except InputError as exc:
...     print(exc)
v.yaml:2, field 'battery.celss': unknown field: did you mean 'cells'? (check its
spelling against docs/file-formats.md)

A key given twice is an error at the second one (PyYAML alone keeps the last silently):

>>> import tempfile
>>> with tempfile.TemporaryDirectory() as tmp:
...     path = Path(tmp) / "v.yaml"
...     _ = path.write_text("mass_kg: 2.0\\nname: x\\nmass_kg: 3.0\\n")
...     try:
...         read_yaml(path, "no file")
...     except InputError as exc:
...         print(exc.line, exc.message)
3 not valid YAML: key 'mass_kg' given twice (first on line 1)
"""
from __future__ import annotations

import difflib
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import yaml

from rotortune.core.errors import InputError

if TYPE_CHECKING:
    from pydantic import BaseModel

Model = TypeVar("Model", bound="BaseModel")


class UniqueKeyLoader(yaml.SafeLoader):
    """`yaml.SafeLoader` that refuses a mapping key given twice (the YAML spec says keys are
    unique; PyYAML silently keeps the last), marking the second occurrence."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the constructor reports it
                    continue
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} given twice (first on line {first})",
                        key_node.start_mark)
                seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def load_yaml_text(text: str) -> Any:
    """`yaml.safe_load` of `text`, a repeated mapping key refused (`UniqueKeyLoader`)."""
    return yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def read_yaml(path: Path, missing: str):
    """(document, node tree) of a YAML file; InputError (with the line) when it cannot be."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(missing, file=path) from None
    except (IsADirectoryError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the file ({exc})", file=path) from None
    try:
        return load_yaml_text(text), yaml.compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputError(f"not valid YAML: {getattr(exc, 'problem', exc)}", file=path,
                         line=None if mark is None else mark.line + 1) from None


def field_path(loc: Sequence) -> str:
    """A pydantic error location as the file's field path: ``units[2].position_m``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("function-after", "tagged-union") or "[" in str(part):
            continue
        else:
            out += ("." if out else "") + str(part)
    return out or "(top)"


def error_message(err: dict) -> str:
    """A pydantic error as a message in the file's terms (what was expected, what was got)."""
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err["type"] == "extra_forbidden":
        return "unknown field (check its spelling against docs/file-formats.md)"
    if err["type"] == "missing":
        return "required field is missing"
    got = err.get("input")
    if err["type"] not in ("missing",) and not isinstance(got, (dict, list)):
        msg += f" (got {got!r})"
    return msg


def line_of(node: Any, loc: Sequence) -> int | None:
    """1-based line of the field at `loc` (its key's line), or of its deepest existing parent."""
    line = None if node is None else node.start_mark.line + 1
    for part in loc:
        if isinstance(node, yaml.MappingNode) and isinstance(part, str):
            pair = next(((k, v) for k, v in node.value if k.value == part), None)
            if pair is None:
                break
            line, node = pair[0].start_mark.line + 1, pair[1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                break
            node = node.value[part]
            line = node.start_mark.line + 1
    return line


def describe(err: dict) -> tuple[str, tuple]:
    """(message, location) of one pydantic error; a short vector names the vector."""
    loc = tuple(err["loc"])
    if err["type"] == "missing" and loc and isinstance(loc[-1], int):
        return (f"expected {loc[-2] if len(loc) > 1 else 'the vector'} to have more elements "
                f"(element {loc[-1]} is missing)", loc[:-1])
    return error_message(err), loc


def _leaves(tp: Any) -> list:
    """The types an annotation may hold: Annotated, Optional and unions unwrapped."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _leaves(typing.get_args(tp)[0])
    if origin is typing.Union or type(tp).__name__ == "UnionType":
        return [leaf for arg in typing.get_args(tp) for leaf in _leaves(arg)]
    return [tp]


def _models(tp: Any) -> list:
    from pydantic import BaseModel

    return [t for t in _leaves(tp) if isinstance(t, type) and issubclass(t, BaseModel)]


def known_fields(model: Any, loc: Sequence) -> list[str]:
    """Field names (aliases where given) of the mapping holding the field at `loc` in
    `model`'s schema; [] where the schema gives no model there."""
    types = _leaves(model)
    for part in tuple(loc)[:-1]:
        nxt: list = []
        for t in types:
            origin, args = typing.get_origin(t), typing.get_args(t)
            if isinstance(part, int):
                if origin in (list, tuple, set, frozenset, Sequence, typing.Sequence) and args:
                    nxt += [leaf for a in args if a is not Ellipsis for leaf in _leaves(a)]
            elif origin is dict and len(args) == 2:
                nxt += _leaves(args[1])
            elif t in _models(t):
                fields = t.model_fields
                name = next((n for n, f in fields.items() if part in (n, f.alias)), None)
                if name is not None:
                    nxt += _leaves(fields[name].annotation)
                elif part == t.__name__ or "[" in str(part) or part in (
                        "function-after", "function-before", "tagged-union"):
                    nxt.append(t)  # a union member's tag: same mapping
        types = nxt
    return [f.alias or n for t in types for m in _models(t) for n, f in m.model_fields.items()]


def suggestion(name: Any, known: Sequence[str]) -> str | None:
    """The known name closest to a misspelt `name` (difflib), or None."""
    close = difflib.get_close_matches(str(name), list(known), n=1, cutoff=0.6)
    return close[0] if close else None


def validation_error(exc: Any, *, file: str | Path | None = None, root: Any = None,
                     prefix: Sequence = (), field_prefix: str = "",
                     describe_error: Callable[[dict], tuple[str, tuple]] = describe,
                     model: Any = None, parameter: str | None = None) -> InputError:
    """The one `InputError` a pydantic ``ValidationError`` becomes: its first error (a
    misspelt field first: it also shows up as a missing one, and the spelling is the cause),
    with the field path under `prefix` and, given the YAML node tree `root`, the line.
    Given the `model` validated, a misspelt field names the closest known field; given the
    `parameter` the document came in (not a file), the error names it."""
    errors = exc.errors()
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    message, loc = describe_error(err)
    if err["type"] == "extra_forbidden" and model is not None and err["loc"]:
        close = suggestion(err["loc"][-1], known_fields(model, err["loc"]))
        if close is not None:
            default = error_message(err)
            message = (f"unknown field: did you mean '{close}'? (check its spelling against "
                       "docs/file-formats.md)" if message == default
                       else f"{message} (did you mean '{close}'?)")
    loc = tuple(prefix) + tuple(loc)
    return InputError(message, file=file, line=None if root is None else line_of(root, loc),
                      field=field_prefix + field_path(loc), parameter=parameter)


def validate(model: type[Model], doc: Any, *, file: str | Path | None = None, root: Any = None,
             prefix: Sequence = (), field_prefix: str = "",
             describe_error: Callable[[dict], tuple[str, tuple]] = describe,
             parameter: str | None = None) -> Model:
    """`model.model_validate(doc)`, a validation error raised as one located `InputError`
    (see `validation_error`)."""
    from pydantic import ValidationError

    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        raise validation_error(exc, file=file, root=root, prefix=prefix,
                               field_prefix=field_prefix, describe_error=describe_error,
                               model=model, parameter=parameter) from None
