"""The examples in every module's docstrings run and print what they say."""
from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "rotortune"


def _modules() -> list[str]:
    names = []
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if parts[-1] == "__main__":
            continue
        names.append(".".join(parts))
    return names


#: modules without examples, and why: the command line shows its examples in ``--help``
#: (tests/test_cli.py runs them); the version is one string
WITHOUT_EXAMPLES = {"rotortune.cli", "rotortune._version"}


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
    description_only = hasattr(module, "__path__") and "__all__" not in vars(module)
    if name not in WITHOUT_EXAMPLES and not description_only:
        assert result.attempted > 0, f"{name} has no example in its docstrings"
