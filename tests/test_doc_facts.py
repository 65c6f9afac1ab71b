"""What the documentation states about the code, checked against the code.

docs/architecture.md's gains-vector size and bundled uPlot version; docs/firmware.md's filters
the kernel runs (against the parameters that change the kernel's gains vector), the firmware
releases and upstream files it names (against `firmware.releases`), and what it says is not
modelled (against the parameter table and the gains vector); python-control a test
dependency only.
"""
from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rotortune.control.layout import N_GAINS
from rotortune.control.structures import firmware_gains
from rotortune.firmware import defaults, spec
from rotortune.firmware.releases import RELEASES, SOURCES

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FIRMWARE_MD = DOCS / "firmware.md"
#: a parameter name as the firmwares write them
PARAM = re.compile(r"^[A-Z][A-Z0-9]*(?:_[A-Z0-9]+)+$")
#: the parameters of filters: low-passes, notches, AC_PID's target, error and D filters
FILTER_PARAM = re.compile(r"CUTOFF|_NF\d_|_DNF_|HNTCH|GYRO_FILTER|_FLT[TED]$")
#: parameter values docs/firmware.md says are not modelled, and the value each runs as
NOT_MODELLED_VALUES = {"IMU_GYRO_DNF_EN": 0, "INS_HNTCH_MODE": 0}
#: the filters switched on, so that every filter parameter can act
FILTERS_ON = {"px4": {"IMU_GYRO_NF0_FRQ": 100.0, "IMU_GYRO_NF1_FRQ": 150.0,
                      "IMU_GYRO_DNF_EN": 1},
              "ardupilot": {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_REF": 0.3}}


def _section(path: Path, heading: str) -> str:
    """The text under `## heading` up to the next heading of that level."""
    text = path.read_text(encoding="utf-8")
    m = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    assert m, f"{path.name} has no section '{heading}'"
    return m.group(1)


def _table(section: str) -> list[list[str]]:
    """The cells of a markdown table's body rows."""
    rows = [ln for ln in section.splitlines() if ln.startswith("|")]
    return [[c.strip() for c in r.strip("|").split("|")] for r in rows[2:]]


def _ticked(text: str) -> list[str]:
    return re.findall(r"`([^`]+)`", text)


def _vector(firmware: str, params: dict) -> np.ndarray:
    return firmware_gains(firmware, {**FILTERS_ON[firmware], **params})


def _acts(firmware: str, name: str) -> bool:
    """Whether some documented value of `name` changes the kernel's gains vector."""
    s = spec(firmware, name)
    now = {**defaults(firmware), **FILTERS_ON[firmware]}[name]
    hi = s.max if s.max is not None else 2.0 * now + 1.0
    lo = s.min if s.min is not None else 0.0
    base = _vector(firmware, {})
    for value in (lo, hi, 0.5 * (lo + hi)):
        value = int(round(value)) if s.type == "int" else value
        if value != now and not np.array_equal(_vector(firmware, {name: value}), base):
            return True
    return False


def simulated_filter_params(firmware: str) -> set[str]:
    """The filter parameters of the table that the kernel's gains vector carries."""
    return {n for n in defaults(firmware) if FILTER_PARAM.search(n) and _acts(firmware, n)}


# ------------------------------------------------------------------ architecture.md
def test_architecture_states_the_gains_vector_size_of_the_code():
    text = (DOCS / "architecture.md").read_text(encoding="utf-8")
    stated = re.findall(r"N_GAINS = (\d+)", text)
    assert stated, "architecture.md no longer states the gains vector's size"
    assert {int(n) for n in stated} == {N_GAINS}
    # the batch kernels' gains are (candidates, N_GAINS): no other number there
    for m in re.finditer(r"gains \((?:candidates|c), (\w+)\)", text):
        assert m.group(1) in ("N_GAINS", str(N_GAINS)), m.group(0)


@pytest.mark.parametrize("doc", sorted(p.name for p in DOCS.glob("*.md")) + ["README.md"])
def test_no_page_gives_the_gains_vector_another_size(doc):
    path = ROOT / doc if doc == "README.md" else DOCS / doc
    for n in re.findall(r"N_GAINS\s*=\s*(\d+)", path.read_text(encoding="utf-8")):
        assert int(n) == N_GAINS, f"{doc}: N_GAINS = {n}, the code's is {N_GAINS}"


def test_the_bundled_uplot_is_the_version_the_pages_name():
    header = (ROOT / "src/rotortune/report/static/uPlot.iife.min.js").read_text()[:200]
    bundled = re.search(r"uPlot \(v([\d.]+)\)", header).group(1)
    for path in (DOCS / "architecture.md", ROOT / "src/rotortune/report/charts.py"):
        named = re.findall(r"uPlot (\d+\.\d+\.\d+)", path.read_text(encoding="utf-8"))
        assert named and set(named) == {bundled}, path.name


# ---------------------------------------------------------------------- firmware.md
def test_the_filter_table_lists_exactly_the_filters_the_kernel_runs():
    rows = _table(_section(FIRMWARE_MD, "The filters the kernel runs"))
    assert rows
    for column, firmware in ((1, "px4"), (2, "ardupilot")):
        listed = {t for r in rows for t in _ticked(r[column]) if PARAM.match(t)}
        derived = simulated_filter_params(firmware)
        assert derived, firmware
        assert listed == derived, (f"{firmware}: listed, not run: {sorted(listed - derived)}; "
                                   f"run, not listed: {sorted(derived - listed)}")


def test_the_releases_and_upstream_files_are_the_codes():
    section = _section(FIRMWARE_MD, "Releases and upstream sources")
    line = next(ln for ln in section.splitlines() if ln.startswith("Releases followed:"))
    assert re.findall(r"\*\*(.+?)\*\*", line) == [RELEASES["px4"], RELEASES["ardupilot"]]
    rows = _table(section)
    assert [r[0] for r in rows] == list(SOURCES["px4"]) == list(SOURCES["ardupilot"])
    for part, px4_files, ap_files in rows:
        assert tuple(_ticked(px4_files)) == SOURCES["px4"][part], part
        assert tuple(_ticked(ap_files)) == SOURCES["ardupilot"][part], part


def test_what_is_said_not_modelled_is_absent_from_the_code():
    section = _section(FIRMWARE_MD, "What is not modelled")
    names = [t for t in _ticked(section) if PARAM.match(t)]
    in_table = {n for n in names if spec("px4", n) or spec("ardupilot", n)}
    absent = set(names) - in_table
    for n in ("MC_AIRMODE", "CA_FAILURE_MODE", "ATC_RAT_RLL_SMAX", "ATC_RAT_RLL_D_FF",
              "INS_HNTCH_OPTS"):
        assert n in absent, f"{n}: not said absent, or in the parameter table now"
    # a filter parameter of the table that the kernel does not run is said not modelled
    for firmware in ("px4", "ardupilot"):
        filters = {n for n in defaults(firmware) if FILTER_PARAM.search(n)}
        unrun = filters - simulated_filter_params(firmware)
        assert unrun <= set(names), f"{firmware}: not run, not said: {sorted(unrun - set(names))}"
    # a parameter of the table is named with the value that is not modelled, which must run
    # as another value does (the gains vector is the same)
    claims = dict(re.findall(r"`([A-Z][A-Z0-9_]+)` (\d+)", section))
    assert set(claims) == set(NOT_MODELLED_VALUES)
    for name, value in claims.items():
        firmware = "px4" if spec("px4", name) else "ardupilot"
        assert np.array_equal(_vector(firmware, {name: int(value)}),
                              _vector(firmware, {name: NOT_MODELLED_VALUES[name]})), name


# ---------------------------------------------------------------------- dependencies
def _imports_control(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            if any(a.name.split(".")[0] == "control" for a in node.names):
                return True
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] == "control":
                return True
    return False


def test_python_control_is_a_test_dependency_only():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    name = re.compile(r"^control\b")
    assert not [d for d in project["dependencies"] if name.match(d)]
    assert [d for d in project["optional-dependencies"]["test"] if name.match(d)]
    users = [p for p in (ROOT / "src" / "rotortune").rglob("*.py") if _imports_control(p)]
    assert not users, f"python-control imported by {users}"
