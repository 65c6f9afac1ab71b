"""The code blocks of docs/api.md run, top to bottom, in a fresh folder."""
from __future__ import annotations

import re
from pathlib import Path

import matplotlib.pyplot as plt

API = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def test_api_page_examples_run(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", API.read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 8
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, code in enumerate(blocks):
        exec(compile(code, f"{API.name} block {k + 1}", "exec"), namespace)
    plt.close("all")
    printed = capsys.readouterr().out
    assert "FILL IN" in printed and "complete []" in printed
    for p in ("models/single.json", "figures/geometry.png", "runs/tune/gains.yaml",
              "runs/tune/report/tuning.json", "report.html", "my-uav/vehicle.yaml"):
        assert (tmp_path / p).is_file(), p
