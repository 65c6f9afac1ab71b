"""`run_demo` as a library call: its steps, its result, and the inputs it refuses."""
from __future__ import annotations

import json

import pytest

from rotortune.core.errors import InputError
from rotortune.pipeline.demo import STEPS, DemoResult, run_demo
from rotortune.pipeline.progress import recorder


@pytest.mark.parametrize("vehicle, firmware, parameter", [("nope", "px4", "vehicle"),
                                                          ("kruk", "inav", "firmware")])
def test_run_demo_refuses_unknown_inputs_before_writing(tmp_path, vehicle, firmware,
                                                        parameter):
    seen, progress = recorder()
    with pytest.raises(InputError, match=f"^parameter '{parameter}': ") as info:
        run_demo(vehicle, tmp_path / "out", firmware=firmware, progress=progress)
    assert info.value.parameter == parameter
    assert seen == [] and not (tmp_path / "out").exists()


@pytest.mark.slow
def test_run_demo_reports_every_step_and_returns_what_it_wrote(demo_run):
    steps = [step for step, _, _ in demo_run.progress]
    assert steps == sorted(steps) and set(steps) == set(range(1, STEPS + 1))
    assert {total for _, total, _ in demo_run.progress} == {STEPS}
    assert steps.count(1) == 1  # one unit model on the Falcon V5
    result = demo_run.returned
    assert isinstance(result, DemoResult) and result.folder == demo_run.folder
    assert result.to_dict() == demo_run.result  # what the CLI printed
    assert result.report == demo_run.folder / "report.html" and result.report.is_file()
    written = json.loads((demo_run.folder / "demo.json").read_text())
    assert written == {k: v for k, v in demo_run.result.items() if k != "report"}
    manifest = json.loads((demo_run.folder / "run.json").read_text())
    assert manifest["status"] == "complete" and list(manifest["steps"]) == [
        "fit-coaxial", "noise", "lag", "vehicle", "simulate-stock-gains", "tune", "verify",
        "re-tune", "export", "simulate-tuned-gains"]
