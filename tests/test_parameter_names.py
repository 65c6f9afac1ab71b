"""Library errors name the Python parameter at fault, the command line its flag (issue "One
vocabulary"): a caller of `rotortune.simulate` is told about ``axis``, never ``--axis``.

The library raises ``InputError(..., parameter="axis")``; `rotortune.cli.FLAGS` turns the
parameter into the command's flag in one place, where the CLI prints the error.
"""
from __future__ import annotations

import ast
from pathlib import Path

import click
import pytest
import typer
from typer.testing import CliRunner

import rotortune as rt
from rotortune.cli import FLAGS, app
from rotortune.tuning.output import apply_overrides

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "rotortune"
#: keywords (and parameter defaults) through which a location reaches an InputError
LOCATING = {"field", "field_prefix", "parameter", "prefix", "source"}


def _library() -> list[tuple[Path, ast.AST]]:
    return [(p, ast.parse(p.read_text(encoding="utf-8"), str(p)))
            for p in sorted(PACKAGE.rglob("*.py")) if p != PACKAGE / "cli.py"]


def _strings(node: ast.AST) -> list[str]:
    """Every string literal in `node`, f-strings' literal parts included."""
    return [n.value for n in ast.walk(node) if isinstance(n, ast.Constant)
            and isinstance(n.value, str)]


def _locating_values(tree: ast.AST):
    """(line, value expression) of each locating keyword argument and parameter default."""
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg in LOCATING:
            yield node.value.lineno, node.value
        elif isinstance(node, ast.arguments):
            args = node.posonlyargs + node.args
            pairs = list(zip(args[len(args) - len(node.defaults):], node.defaults)) + [
                (a, d) for a, d in zip(node.kwonlyargs, node.kw_defaults) if d is not None]
            for arg, default in pairs:
                if arg.arg in LOCATING:
                    yield default.lineno, default


def test_no_library_error_is_located_at_a_flag():
    found = [f"{p.relative_to(PACKAGE)}:{line}: {s!r}" for p, tree in _library()
             for line, value in _locating_values(tree)
             for s in _strings(value) if s.lstrip().startswith("--")]
    assert not found, "a CLI flag as an error's location outside cli.py (name the Python " \
                      "parameter: parameter='axis'):\n" + "\n".join(found)


def _options(command: click.Command) -> set[str]:
    opts = {o for p in command.params for o in p.opts if o.startswith("--")}
    for sub in getattr(command, "commands", {}).values():
        opts |= _options(sub)
    return opts


def test_every_parameter_an_error_names_has_a_flag_of_the_cli():
    named = {(s, f"{p.relative_to(PACKAGE)}:{node.value.lineno}") for p, tree in _library()
             for node in ast.walk(tree)
             if isinstance(node, ast.keyword) and node.arg == "parameter"
             for s in _strings(node.value)}
    assert named, "the scan found no parameter= at all"
    assert not {where: s for s, where in named if s not in FLAGS}, \
        "parameters without a flag in rotortune.cli.FLAGS"
    assert set(FLAGS.values()) <= _options(typer.main.get_command(app))


def test_a_library_call_names_the_parameter_and_the_cli_the_flag():
    with pytest.raises(rt.InputError) as info:
        rt.simulate("kruk", "pitch-doublet", plant="stand", axis="roll")
    exc = info.value
    assert (exc.parameter, exc.field) == ("axis", None)
    assert str(exc) == "parameter 'axis': the stand turns about pitch, not roll: leave it out " \
                       "or give pitch"
    assert "--" not in str(exc)
    r = CliRunner().invoke(app, ["sim", "kruk", "--scenario", "pitch-doublet", "--plant",
                                 "stand", "--axis", "roll"])
    assert r.exit_code == 1
    assert r.stderr.splitlines()[-1] == "error: field '--axis': the stand turns about pitch, " \
                                         "not roll: leave it out or give pitch"


def test_a_field_inside_a_parameter_follows_the_flag(tmp_path):
    # `rotortune tune --set roll.rate.p=x`: the library names `overrides` and the gain in it
    stock = rt.load_vehicle("kruk").spec.controller
    with pytest.raises(rt.InputError) as info:
        apply_overrides(stock, ["roll.rate.p=x"])
    assert str(info.value) == "parameter 'overrides', field 'roll.rate.p': 'x' is not a number"
    r = CliRunner().invoke(app, ["tune", "kruk", "--set", "roll.rate.p=x", "--out",
                                 str(tmp_path / "gains.yaml")])
    assert r.exit_code == 1
    assert r.stderr.splitlines()[-1] == "error: field '--set roll.rate.p': 'x' is not a number"


def test_a_document_field_is_not_taken_for_a_parameter(tmp_path):
    # a file's field may share a parameter's name ('plant' of a sample file): it stays a field
    sample = tmp_path / "sample.json"
    sample.write_text('{"plant": {"mass_kg": "heavy"}}', encoding="utf-8")
    r = CliRunner().invoke(app, ["sim", "kruk", "--scenario", "roll-step", "--sample",
                                 str(sample), "--out", str(tmp_path / "run")])
    assert r.exit_code == 1
    assert "field 'plant'" in r.stderr and "--plant" not in r.stderr
