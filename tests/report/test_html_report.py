"""The HTML report of a folder without a demo: a project, a tuning and a verification."""
from __future__ import annotations

import json

from rotortune.pipeline.project import init_project
from rotortune.report.html import build_report, collect


def test_report_of_a_project_folder_uses_the_shared_summaries(tmp_path, tuning_summary,
                                                              verify_summary):
    root = init_project(tmp_path / "uav", "falcon-v5")
    (root / "runs" / "tune-report").mkdir(parents=True)
    (root / "runs" / "tune-report" / "tuning.json").write_text(json.dumps(tuning_summary))
    (root / "runs" / "verify").mkdir()
    (root / "runs" / "verify" / "verify.json").write_text(json.dumps(verify_summary))
    c = collect(root)
    assert c.vehicle is not None and len(c.tunings) == 1 and len(c.verifications) == 1
    html = build_report(root).read_text()
    for text in ("Falcon V5", "thrust / weight", "effectiveness matrix", "top view",
                 "gain margin [dB]", "roll.rate", "roll 0.01235 → unstable",
                 "real against simulated", "delay [ms]", "friction_scale", "on a bound"):
        assert text in html, text
    assert 'id="result"' not in html  # no demo.json: no demo outcome
    assert "every number" not in html  # the verification is tables, not a dump
