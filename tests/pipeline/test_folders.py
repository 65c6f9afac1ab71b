"""The folder-writing commands as library calls: what each writes, records and reports."""
from __future__ import annotations

import json

import pytest

from rotortune.core.errors import InputError
from rotortune.core.runs import read_manifest
from rotortune.pipeline.bench import fit_files, lag_from_file, noise_from_file
from rotortune.pipeline.parameters import params_summary
from rotortune.pipeline.progress import recorder
from rotortune.pipeline.reference import reference_folder, stand_log_path
from rotortune.pipeline.simulation import simulate_to_folder
from rotortune.pipeline.tuning import tune_to_folder
from rotortune.pipeline.verification import verify_to_folder

BENCH = reference_folder("kruk") / "bench"


def test_fit_files_reports_its_steps_and_writes_model_and_figure(tmp_path):
    seen, progress = recorder()
    s = fit_files(sorted(BENCH.glob("single_*.csv")), tmp_path / "m.json",
                  figure=tmp_path / "m.png", progress=progress)
    assert [step for step, _, _ in seen] == [1, 2] and "single unit" in seen[1][2]
    assert s["model"] == str(tmp_path / "m.json") and s["figure"] == str(tmp_path / "m.png")
    assert (tmp_path / "m.json").is_file() and (tmp_path / "m.png").is_file()
    assert set(s["thrust"]) == {"rmse_n", "r2", "max_err_n", "lovo_rmse_n"}


def test_noise_and_lag_summaries(tmp_path):
    s = noise_from_file(BENCH / "vibration.csv", out=tmp_path / "noise.yaml")
    assert s["out"] == str(tmp_path / "noise.yaml") and (tmp_path / "noise.yaml").is_file()
    assert set(s["sensors"]["noise"]) == {"rate_rad_s", "attitude_rad"}
    with pytest.raises(InputError, match="never overwritten"):
        noise_from_file(BENCH / "vibration.csv", vehicle="kruk")
    lag = lag_from_file(BENCH / "lag.csv")
    assert lag["rise_s"] == pytest.approx(0.06, rel=0.1) and lag["steps"] > 0


def test_simulate_to_folder_records_its_run(tmp_path):
    out = tmp_path / "sim"
    s = simulate_to_folder("kruk", "roll-step", out=out, seed=1, motor_lag=(0.05, 0.08))
    m = read_manifest(out)
    assert m["status"] == "complete" and m["command"] == "sim"
    assert m["arguments"]["motor_lag"] == [0.05, 0.08] and list(m["steps"]) == ["simulate"]
    assert m["summary"] == {k: s[k] for k in ("stable", "status", "steps", "ise",
                                              "saturated_steps", "min_duty", "idle_duty")}
    assert s["stable"] and set(s["files"]) == {"trajectory", "figure"}
    with pytest.raises(InputError, match="constant, sag or linear"):
        simulate_to_folder("kruk", "roll-step", out=tmp_path / "never", voltage="flat")
    assert not (tmp_path / "never").exists()


def test_verify_to_folder_writes_the_comparison(tmp_path):
    log, columns = stand_log_path("kruk")
    result = verify_to_folder("kruk", log, columns=columns, window=(0.0, 3.0), out=tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["comparison.csv", "comparison.png", "run.json", "verify.json"]
    m = read_manifest(tmp_path)
    assert m["arguments"]["window"] == [0.0, 3.0] and m["summary"]["stable"]
    assert json.loads((tmp_path / "verify.json").read_text()) == result.to_dict()


@pytest.mark.slow
def test_tune_to_folder_reports_generations_and_writes_the_report(tmp_path):
    seen, progress = recorder()
    s = tune_to_folder("falcon-v5", out=tmp_path / "g.yaml", stage="axis", loops=("pitch",),
                       budget=1, overrides=["pitch.rate.p=0.3"], progress=progress)
    assert [st["name"] for st in s["stages"]] == ["pitch.rate", "pitch.angle"]
    assert any("generation" in msg for step, _, msg in seen if step == 1)
    assert seen[-1] == (2, 2, "writing the tuning report")
    m = read_manifest(tmp_path / "g-report")
    assert m["status"] == "complete" and list(m["steps"]) == ["gains", "report"]
    assert m["arguments"]["set"] == ["pitch.rate.p=0.3"] and (tmp_path / "g.yaml").is_file()
    with pytest.raises(InputError, match="unknown loop"):
        tune_to_folder("falcon-v5", out=tmp_path / "x.yaml", loops=("heave",))


def test_params_summary_marks_values_outside_their_range(tmp_path):
    f = tmp_path / "a.param"
    f.write_text("ATC_RAT_RLL_P,0.9\nMOT_THST_EXPO,0.6\nSOMETHING_ELSE,1\n")
    s = params_summary(f)
    assert s["firmware"] == "ardupilot" and s["count"] == 3
    assert set(s["params"]) == {"ATC_RAT_RLL_P", "MOT_THST_EXPO"}
    assert s["outside_range"] == ["ATC_RAT_RLL_P"]
    assert "SOMETHING_ELSE" in params_summary(f, every=True)["params"]
