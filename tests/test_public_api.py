"""The package root: a complete, documented catalogue, imported lazily."""
from __future__ import annotations

import subprocess
import sys

import pytest

import rotortune as rt


@pytest.mark.parametrize("name", sorted(set(rt.__all__) - {"__version__"}))
def test_every_public_name_resolves_and_is_documented(name):
    obj = getattr(rt, name)
    assert (obj.__doc__ or "").strip(), f"rt.{name} has no docstring"
    assert name in dir(rt)


def test_the_method_is_one_call_each():
    for name in ("load_bench", "fit_unit", "load_vehicle", "summarize", "simulate",
                 "simulate_batch", "tune", "verify", "calibrate", "export", "build_report",
                 "run_demo", "load_gains", "Controller"):
        assert name in rt.__all__, name
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        rt.simulat  # noqa: B018  (a typo is an AttributeError, not a silent None)


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c",
                          code + "\nimport sys\nprint(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


HEAVY = ("control", "matplotlib", "scipy.signal", "numba")


def test_import_rotortune_loads_nothing_heavy():
    loaded = _modules_after("import rotortune")
    assert not [m for m in loaded if m.startswith(HEAVY)]


def test_a_simulation_loads_neither_python_control_nor_matplotlib():
    loaded = _modules_after("import rotortune as rt\n"
                            "rt.simulate('kruk', 'roll-step', duration_s=0.05)")
    assert not [m for m in loaded if m.startswith(("control", "matplotlib", "scipy.signal"))]
    assert "numba" in loaded  # the kernel did run
