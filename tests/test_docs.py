"""The examples in the public docstrings run and print what they say."""
from __future__ import annotations

import doctest

import pytest

import rotortune
import rotortune.bench.table
import rotortune.runs
import rotortune.sim

@pytest.mark.parametrize("module", [rotortune, rotortune.bench.table, rotortune.sim,
                                    rotortune.runs])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
