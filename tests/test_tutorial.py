"""docs/tutorial.md runs as written: every block, top to bottom, in one shell in a new folder."""
from __future__ import annotations

import pytest

from doc_scripts import ROOT, fences, not_run, run_script, script

TUTORIAL = ROOT / "docs" / "tutorial.md"


def test_the_script_keeps_every_block_but_the_install():
    page = TUTORIAL.read_text(encoding="utf-8")
    text, n = script(page, "tutorial block")
    assert n == fences(page) - 1 and not_run(page) == 1
    assert "git clone" not in text and "rotortune init my-uav" in text


@pytest.mark.slow
def test_tutorial_runs(tmp_path):
    text, n = script(TUTORIAL.read_text(encoding="utf-8"), "tutorial block")
    r = run_script(text, tmp_path, timeout=1500)
    assert r.returncode == 0, f"{r.stderr[-4000:]}\n{r.stdout[-2000:]}"
    assert r.stderr.count("--- tutorial block") == n
    project = tmp_path / "my-uav"
    for f in ("models/single.json", "models/coaxial.json", "single-fit.png", "noise.yaml",
              "runs/full/trajectory.csv", "gains.yaml", "kruk.params",
              "runs/verify/verify.json", "vehicle.calibrated.yaml", "gains-calibrated.yaml",
              "report.html"):
        assert (project / f).is_file(), f
    assert "refused, as it should be" in r.stdout
    assert "mass_kg" in r.stderr  # the broken file's error names the field
