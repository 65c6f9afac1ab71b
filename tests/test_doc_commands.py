"""The commands of README.md's "Using it on your own data" and of docs/cli.md run as
written, in order, against the files of a project made by ``rotortune init my-uav --from
kruk`` (issue "The docs are executed"; docs/tutorial.md is tests/test_tutorial.py)."""
from __future__ import annotations

import pytest

from doc_scripts import ROOT, fences, not_run, run_script, script, section

README = ROOT / "README.md"
CLI_PAGE = ROOT / "docs" / "cli.md"


def readme_section() -> str:
    return section(README.read_text(encoding="utf-8"), "## Using it on your own data")


def cli_page() -> str:
    return CLI_PAGE.read_text(encoding="utf-8")


# --------------------------------------------------------------- the scripts keep every block
def test_the_readme_script_keeps_every_block():
    page = readme_section()
    text, n = script(page, "readme block")
    assert n == fences(page) == 2 and not_run(page) == 0
    assert "\nrotortune init my-uav --from kruk && cd my-uav" in text
    for command in ("bench fit", "bench noise", "bench lag", "vehicle show", "sim", "tune",
                    "report"):
        assert f"\nrotortune {command} " in text, command
    assert "import rotortune as rt" in text  # the python block runs in the same shell


def test_the_cli_page_script_keeps_every_block_but_the_marked_ones():
    page = cli_page()
    text, n = script(page, "cli block")
    # the demo (minutes) and a flight log of your own: the only blocks left out
    assert not_run(page) == 2 and n == fences(page) - 2
    assert "rotortune demo" not in text and "flight.ulg" not in text
    for command in ("init", "bench fit", "bench noise", "bench lag", "vehicle show",
                    "log info", "sim", "tune", "verify", "export", "params", "report"):
        assert f"\nrotortune {command} " in text, command


# ------------------------------------------------------------------------- the scripts run
@pytest.mark.slow
def test_readme_commands_run(tmp_path):
    # the section's first command is the init itself: run it from an empty folder
    text, n = script(readme_section(), "readme block")
    r = run_script(text, tmp_path, timeout=900)
    assert r.returncode == 0, f"{r.stderr[-4000:]}\n{r.stdout[-2000:]}"
    assert r.stderr.count("--- readme block") == n
    project = tmp_path / "my-uav"
    for f in ("models/single.json", "models/coaxial.json", "single-fit.png", "table.txt",
              "models/table.json", "noise.yaml", "my-test.yaml", "runs/sim/trajectory.csv",
              "runs/stand/trajectory.csv", "runs/test/trajectory.png", "roll-gains.yaml",
              "roll-gains-report/tuning.json", "hand-gains.yaml", "report.html",
              "models/single-python.json"):
        assert (project / f).is_file(), f


@pytest.mark.slow
def test_cli_page_commands_run(tmp_path):
    init = run_script("rotortune init my-uav --from kruk", tmp_path, timeout=120)
    assert init.returncode == 0, init.stderr
    project = tmp_path / "my-uav"
    text, n = script(cli_page(), "cli block")
    r = run_script(text, project, timeout=900)
    assert r.returncode == 0, f"{r.stderr[-4000:]}\n{r.stdout[-2000:]}"
    assert r.stderr.count("--- cli block") == n
    for f in ("falcon-uav/vehicle.yaml", "blank-uav/vehicle.yaml", "models/single.json",
              "single.png", "models/coaxial.json", "models/table.json", "noise.yaml",
              "vehicle-noise.yaml", "runs/sim/trajectory.csv", "runs/full/trajectory.csv",
              "roll-gains.yaml", "hand-gains.yaml", "px4-gains.yaml", "ardupilot-gains.yaml",
              "runs/px4/trajectory.csv", "runs/verify/verify.json", "vehicle.calibrated.yaml",
              "kruk.params", "kruk.param", "report.html", "runs-report.html"):
        assert (project / f).is_file(), f
    assert "FILL IN" in r.stderr  # the blank template's first value to fill, named


# ------------------------------------------------ what the docs once ran into, as one message
def test_a_roll_step_on_kruks_pitch_stand_is_one_message_naming_what_works(tmp_path):
    r = run_script("rotortune sim kruk --scenario roll-step --plant stand", tmp_path, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    error = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(error) == 1
    assert "stand turns about pitch" in error[0] and "pitch-doublet" in error[0]
