"""Every failure path of the command line ends cleanly: one message and an exit code, no
traceback (issue "Every failure path clean")."""
from __future__ import annotations

import errno
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

import rotortune.cli as cli
from rotortune._version import __version__
from rotortune.cli import app
from rotortune.core.runs import read_manifest
from rotortune.report.tuning_summary import tuning_section

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


# ------------------------------------------------------- 1. unstable gains are no traceback
UNSTABLE = {
    "wall_s": 1.0, "robust_set": ["nominal", "heavy"],
    "stages": [{"name": "roll.rate", "scenario": "roll-rate doublet",
                "parameters": {"p": 1e12, "i": 2.0, "d": None}, "cost_start": None,
                "cost": None, "ise_start": {"roll": None}, "ise": {"roll": None},
                "stable_everywhere": False, "unstable_on": ["nominal", "heavy"]}],
    "loops": {"roll": {"margins": {"inner": {"gain_margin_db": None, "ok": False},
                                   "outer": {}}}},
}


def test_unstable_stage_renders_as_unstable_not_a_type_error():
    sec = tuning_section(UNSTABLE, robust="cautious")
    row = [c.plain() for c in sec.blocks[1].rows[0]]
    assert row[2] == "p=1e+12, i=2, d=-"
    assert row[3] == "unstable → unstable" and row[4] == "roll unstable → unstable"
    warnings = [n for b in sec.blocks if getattr(b, "kind", None) == "warning" for n in b.items]
    assert any("starting gains are unstable on roll.rate" in w for w in warnings)
    assert any("result is UNSTABLE on roll.rate" in w for w in warnings)


def test_unstable_stage_prints_in_the_terminal():
    from io import StringIO

    from rich.console import Console

    from rotortune.report.terminal import print_section

    buf = StringIO()
    print_section(Console(file=buf, width=200), tuning_section(UNSTABLE))
    assert "unstable → unstable" in buf.getvalue()


def test_progress_of_an_unstable_search_is_no_type_error(monkeypatch, tmp_path):
    from rotortune.pipeline import tuning

    messages = []

    def fake_tune(*a, progress, **k):
        progress("roll.rate", 0, None)  # an unstable best cost is None
        raise RuntimeError("stop here")

    monkeypatch.setattr(tuning, "tune", fake_tune)  # the procedure the pipeline calls
    with pytest.raises(RuntimeError, match="stop here"):
        tuning.tune_to_folder("kruk", out=tmp_path / "g.yaml",
                              progress=lambda step, total, m: messages.append(m))
    assert "roll.rate: generation 0, best cost unstable" in messages
    assert not (tmp_path / "g.yaml").exists()


@pytest.mark.slow
def test_tune_with_unstable_starting_gains_exits_0_and_says_so(tmp_path):
    out = tmp_path / "g.yaml"
    r = invoke("tune", "kruk", "--set", "roll.rate.p=1e6", "--stage", "axis", "--axis", "roll",
               "--budget", "0", "--out", out)
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output and "unstable" in r.stdout
    assert read_manifest(tmp_path / "g-report")["status"] == "complete" and out.exists()


# ------------------------------------------------- 2. bad option values are usage errors, 2
@pytest.mark.parametrize("args", [
    ["sim", "kruk", "--scenario", "roll-step", "--voltage", "wobbly"],
    ["sim", "kruk", "--scenario", "roll-step", "--axis", "rol"],
    ["tune", "kruk", "--structure", "betaflight"],
    ["tune", "kruk", "--axis", "rol"],
    ["tune", "kruk", "--robust", "x"],
    ["tune", "kruk", "--stage", "x"],
    ["export", "g.yaml", "--format", "betaflight"],
    ["verify", "kruk", "--log", "x.csv", "--plant", "orbit"],
    ["verify", "kruk", "--log", "x.csv", "--axis", "rol"],
])
def test_bad_option_value_is_a_usage_error(args, tmp_path):
    r = invoke(*args, "--out", tmp_path / "o") if args[0] != "export" else invoke(*args)
    assert r.exit_code == 2, r.output
    assert "Invalid value" in r.output and args[-2] in r.output
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- 3. Ctrl-C
def test_ctrl_c_in_main_is_one_line_and_130(monkeypatch, capsys):
    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "app", interrupted)
    with pytest.raises(SystemExit) as e:
        cli.main()
    assert e.value.code == 130
    assert capsys.readouterr().err == "interrupted\n"


def test_ctrl_c_while_the_imports_load_is_no_traceback():
    # Ctrl-C arrives while rich is being imported by rotortune.cli
    code = ("import sys\n"
            "class Hook:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'rich.console':\n"
            "            raise KeyboardInterrupt\n"
            "sys.meta_path.insert(0, Hook())\n"
            "from rotortune.cli import main\n"
            "main()\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 130, p.stderr
    assert p.stderr == "interrupted\n"


# ----------------------------------------------------------------------- 4. write errors
def _runs(tmp_path):
    """A folder ``rotortune report`` accepts: one PX4 parameter file."""
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "x.params").write_text("1\t1\tMC_ROLLRATE_P\t0.15\t9\n")


def test_out_under_a_regular_file_is_one_message(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    r = invoke("init", tmp_path / "file.txt" / "proj")
    assert r.exit_code == 1, r.output
    assert isinstance(r.exception, SystemExit) and "Traceback" not in r.output
    assert "file.txt" in r.stderr and "folder is expected" in r.stderr
    assert len(r.stderr.strip().splitlines()) <= 2


def test_out_naming_a_directory_is_one_message(tmp_path):
    _runs(tmp_path)
    (tmp_path / "taken").mkdir()
    r = invoke("report", tmp_path / "runs", "--out", tmp_path / "taken")
    assert r.exit_code == 1, r.output
    assert isinstance(r.exception, SystemExit)
    assert "taken" in r.stderr and "error:" in r.stderr


@pytest.mark.parametrize("code, words", [
    (errno.ENOSPC, "no space left"), (errno.EACCES, "permission denied"),
    (errno.EISDIR, "is a directory"), (errno.ENOTDIR, "folder is expected"),
    (errno.EEXIST, "already exists")])
def test_every_write_error_names_the_path(monkeypatch, tmp_path, code, words):
    def failing(path, text, *a, **k):
        raise OSError(code, "boom", str(path))

    monkeypatch.setattr(cli, "write_text_atomic", failing)  # the report command's writer
    _runs(tmp_path)
    r = invoke("report", tmp_path / "runs", "--out", tmp_path / "r.html")
    assert r.exit_code == 1, r.output
    assert str(tmp_path / "r.html") in r.stderr.replace("\n", "") and words in r.stderr


def test_read_only_folder(tmp_path):
    import os

    _runs(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        r = invoke("report", tmp_path / "runs", "--out", ro / "r.html")
    finally:
        ro.chmod(0o700)
    if os.geteuid() == 0:  # root writes anyway
        assert r.exit_code == 0, r.output
    else:
        assert r.exit_code == 1 and "permission denied" in r.stderr


# ------------------------------------------------------------------------- 5. --version
def test_version():
    r = invoke("--version")
    assert r.exit_code == 0 and r.stdout.strip() == f"rotortune {__version__}"


def test_commands_still_work_with_the_version_option():
    r = invoke("vehicle", "show", "kruk", "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)


# --------------------------------------------------------------- 6. SPDX license string
def test_license_is_an_spdx_string():
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert doc["project"]["license"] == "MIT"
    assert any(r.replace(" ", "").startswith("setuptools>=") and
               int(r.replace(" ", "").split(">=")[1].split(".")[0].split(",")[0]) >= 77
               for r in doc["build-system"]["requires"])
