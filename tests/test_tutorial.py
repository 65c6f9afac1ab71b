"""docs/tutorial.md runs as written: every block, top to bottom, in one shell in a new folder."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"
NOT_RUN = "<!-- not run by the test"


def script(text: str) -> tuple[str, int]:
    """The tutorial as one bash script (python blocks through the same interpreter), and
    the number of blocks in it."""
    parts, n = ["set -euo pipefail"], 0
    for m in re.finditer(r"(<!--[^\n]*-->\n)?```(sh|python)\n(.*?)```", text, re.S):
        if m.group(1) and m.group(1).startswith(NOT_RUN):
            continue
        n += 1
        parts.append(f"echo '--- tutorial block {n}' >&2")
        if m.group(2) == "sh":
            parts.append(m.group(3))
        else:
            parts.append(f"python - <<'PYTHON'\n{m.group(3)}PYTHON")
    return "\n".join(parts) + "\n", n


def test_the_script_keeps_every_block_but_the_install():
    text, n = script(TUTORIAL.read_text(encoding="utf-8"))
    assert n == TUTORIAL.read_text(encoding="utf-8").count("```") // 2 - 1
    assert "git clone" not in text and "rotortune init my-uav" in text


@pytest.mark.slow
def test_tutorial_runs(tmp_path):
    text, n = script(TUTORIAL.read_text(encoding="utf-8"))
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg")
    r = subprocess.run(["bash", "-c", text], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=1500)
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
