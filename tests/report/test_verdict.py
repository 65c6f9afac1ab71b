"""The verdict: the file to load, whether each check passed, gains on a limit, cost rises;
and the report sections it leads (each tuning's own gains file, verification tables)."""
from __future__ import annotations

import copy
import json
import re
from html import unescape
from pathlib import Path

import pytest

from rotortune.report.demo_summary import demo_sections
from rotortune.report.log_summary import verification_section
from rotortune.report.summary import Table
from rotortune.report.tuning_summary import tuning_section
from rotortune.report.verdict import tuning_verdict

OK = {"gain_margin_db": 12.0, "phase_margin_deg": 60.0, "delay_margin_s": 0.02,
      "crossover_hz": 5.0, "ok": True}

#: a PX4 tuning that passes everything it can: yaw rate P and MPC_Z_P inside their ranges
PX4_TUNING = {
    "structure": "px4", "robust_set": ["nominal", "mass +", "mass -"],
    "loops": {
        "roll": {"gains": {"MC_ROLL_P": 6.2, "MC_ROLLRATE_P": 0.397, "MC_ROLLRATE_FF": 0.0},
                 "margins": {"inner": OK, "outer": OK}},
        "yaw": {"gains": {"MC_YAW_P": 1.96, "MC_YAWRATE_P": 0.45, "MC_YAWRATE_D": 0.0},
                "margins": {"inner": OK, "outer": OK}},
        "vertical": {"gains": {"MPC_Z_P": 1.2, "MPC_Z_VEL_P_ACC": 7.66},
                     "margins": {"inner": OK, "outer": OK}}},
    "stages": [{"name": "roll.rate", "scenario": "roll-rate-step", "parameters": {"p": 0.4},
                "cost_start": 1.29, "cost": 0.49, "stable_everywhere": True,
                "unstable_on": []},
               {"name": "merged", "scenario": "full-manoeuvre", "parameters": {},
                "cost_start": 1.36, "cost": 1.26, "stable_everywhere": True,
                "unstable_on": []}],
    "notes": [], "wall_s": 10.0}


@pytest.fixture
def px4():
    return copy.deepcopy(PX4_TUNING)


def test_a_gain_exactly_at_its_maximum_is_flagged_and_one_inside_is_not(px4):
    inside = tuning_verdict(px4, gains="gains.yaml")
    assert inside.on_limit == []
    px4["loops"]["yaw"]["gains"]["MC_YAWRATE_P"] = 0.6   # PX4's documented maximum
    px4["loops"]["vertical"]["gains"]["MPC_Z_P"] = 1.5   # likewise
    v = tuning_verdict(px4, gains="gains.yaml")
    assert v.on_limit == ["MC_YAWRATE_P 0.6 (at max 0.6)", "MPC_Z_P 1.5 (at max 1.5)"]
    ranges = next(c for c in v.checks if c.name == "gains within firmware ranges")
    assert ranges.ok is True and "2 on a limit" in ranges.detail  # on it is still in range
    text = " ".join(" ".join(b.items) for b in v.section().blocks if hasattr(b, "items"))
    assert "MC_YAWRATE_P 0.6" in text and "MPC_Z_P 1.5" in text
    # defaults that sit on their minimum (FF 0, yaw D 0) are PX4's choice, not flagged
    assert "FF" not in text and "YAWRATE_D" not in text


def test_a_gain_over_its_range_fails_the_range_check(px4):
    px4["loops"]["roll"]["gains"]["MC_ROLLRATE_P"] = 0.55  # roll rate P: at most 0.5
    v = tuning_verdict(px4)
    assert v.passed is False
    assert "gains within firmware ranges: outside: MC_ROLLRATE_P 0.55 (above max 0.5)" in \
        v.headline().plain()


def test_a_failing_margin_makes_the_verdict_not_passed_with_the_loop_named(px4):
    assert tuning_verdict(px4).passed is None  # all made checks passed, no idle record
    px4["loops"]["yaw"]["margins"]["outer"] = dict(OK, gain_margin_db=4.56,
                                                   phase_margin_deg=38.1, ok=False)
    v = tuning_verdict(px4)
    assert v.passed is False
    head = v.headline().plain()
    assert head.startswith("verdict: NOT PASSED") and "margins: yaw outer (GM 4.6 dB, " \
        "PM 38.1 deg)" in head
    assert "roll" not in head and "vertical" not in head  # only the failing loop
    margins = next(c for c in v.checks if c.name == "margins")
    assert margins.ok is False


def test_an_unstable_stage_fails_and_a_missing_check_is_never_a_pass(px4):
    px4["stages"][0].update(stable_everywhere=False, unstable_on=["mass +"])
    v = tuning_verdict(px4)
    assert "stable over the robust set: roll.rate (unstable on mass +)" in v.headline().plain()
    idle = next(c for c in v.checks if c.name == "idle / minimum duty")
    assert idle.ok is None
    rows = {r[0].plain(): r[1] for r in v.section().blocks[2].rows}
    assert rows["idle / minimum duty"].plain() == "not checked"
    assert rows["idle / minimum duty"].spans[0].style == "warn"  # not green, not "passed"
    del px4["loops"]["vertical"]["margins"]  # a loop with gains but no linearisation
    px4["stages"][0].update(stable_everywhere=True)
    margins = next(c for c in tuning_verdict(px4).checks if c.name == "margins")
    assert margins.ok is None and "vertical" in margins.detail


def test_the_idle_check_passes_fails_and_completes_the_verdict(px4):
    """With every check recorded and passed the verdict is a full pass; a motor held at its
    idle fails it, with the tuning's own sentence."""
    px4["idle"] = {"ok": True, "detail": "every motor above its idle on full-manoeuvre"}
    v = tuning_verdict(px4)
    assert v.passed is True
    assert v.headline().plain() == "verdict: every check passed"
    px4["idle"] = {"ok": False, "detail": "motor 2 held at its idle 0.130 4.0 % of the run"}
    v = tuning_verdict(px4)
    assert v.passed is False
    assert "idle / minimum duty: motor 2 held at its idle 0.130 4.0 % of the run" in \
        v.headline().plain()


def test_the_verdict_says_which_file_to_load_or_which_command_makes_it(px4):
    v = tuning_verdict(px4, gains="runs/gains.yaml", exported="/x/runs/gains.params")
    assert v.load.plain() == ("load into the flight controller: /x/runs/gains.params (px4 "
                              "parameter file, exported from gains.yaml)")
    v = tuning_verdict(px4, gains="runs/gains.yaml")
    assert "rotortune export runs/gains.yaml --format px4 (writes gains.params)" in \
        v.load.plain()
    cascade = {"structure": "cascade", "loops": {"roll": {"gains": {"rate": {"p": 4.0}},
                                                          "margins": {"inner": OK,
                                                                      "outer": OK}}},
               "stages": PX4_TUNING["stages"], "robust_set": ["nominal"]}
    v = tuning_verdict(cascade, gains="gains.yaml")
    assert "cascade gains" in v.load.plain() and "--structure px4" in v.load.plain()
    ranges = next(c for c in v.checks if c.name == "gains within firmware ranges")
    assert ranges.ok is None  # no firmware range exists for SI gains: not "passed"


def test_a_stage_whose_cost_rose_is_called_out(px4):
    px4["stages"][1]["cost"] = 2.2  # merged: 1.36 -> 2.2
    v = tuning_verdict(px4)
    assert v.warnings == ["merged: the cost ROSE from 1.36 to 2.2 (+62 %): the tuned gains "
                          "score worse than the ones the stage started from"]
    section = tuning_section(px4)
    table = next(b for b in section.blocks if isinstance(b, Table))
    cells = {r[0].plain(): r[3].plain() for r in table.rows}
    assert cells == {"roll.rate": "1.29 → 0.49", "merged": "1.36 → 2.2 ROSE"}
    warnings = [n for b in section.blocks if getattr(b, "kind", None) == "warning"
                for n in b.items]
    assert any(n.startswith("merged: the cost ROSE") for n in warnings)


def test_the_demo_terminal_summary_carries_the_verdict_and_the_cost_rises(px4, monkeypatch):
    first = copy.deepcopy(px4)
    first["stages"][0]["cost"] = 1.5  # roll.rate rose in the first tuning
    retune = copy.deepcopy(px4)
    retune["stages"] = [dict(px4["stages"][1], cost_start=1.617, cost=2.223)]
    retune["loops"]["yaw"]["gains"]["MC_YAWRATE_P"] = 0.6
    d = {"out": "/tmp/demo", "firmware": "px4", "vehicle": "kruk",
         "fits": {}, "noise": {}, "lag": {"rise_s": 0.06, "fall_s": 0.09},
         "export": {"path": "/tmp/demo/gains.params", "warnings": []},
         "tuning": first, "retuning": retune,
         "full_manoeuvre_ise": {"stock_gains": {"roll": 0.05}, "tuned_gains": {"roll": 0.02}}}
    import rotortune.report.demo_summary as demo_summary
    from rotortune.report.summary import Section

    # the vehicle's own section is tested elsewhere (and needs a built vehicle)
    monkeypatch.setattr(demo_summary, "vehicle_section", lambda s: Section("vehicle"))
    d["summary"] = {}
    sections = demo_sections(d)
    assert [s.title for s in sections][-3:] == ["tuning", "verdict", "outputs"]
    verdict = sections[-2]
    text = "\n".join(b.plain() if hasattr(b, "plain") else " ".join(getattr(b, "items", []))
                     for b in verdict.blocks)
    assert "load into the flight controller: /tmp/demo/gains.params (px4" in text
    assert "MC_YAWRATE_P 0.6 (at max 0.6)" in text
    assert "merged: the cost ROSE from 1.617 to 2.223" in text
    assert "roll.rate (tuning-report/): the cost ROSE from 1.29 to 1.5" in text


def test_the_verification_section_is_tables_with_units(verify_summary):
    cal = verify_summary["calibration"]
    cal.update(values={"viscous_nms_rad": 0.319, "coulomb_nm": 0.0, "inertia_scale": 1.19,
                       "rise_s": 1.0, "rate_rad_s": 0.06},
               nominal={"viscous_nms_rad": 0.05, "coulomb_nm": 0.05, "inertia_scale": 1.0,
                        "rise_s": 0.06, "rate_rad_s": 0.043},
               bounds={"viscous_nms_rad": [0.0, 7.7], "coulomb_nm": [0.0, 7.7],
                       "inertia_scale": [0.2, 5.0], "rise_s": [0.001, 1.0]},
               on_bound=["coulomb_nm", "rise_s"], cost_before=105592.0, cost_after=4240.0)
    section = verification_section(verify_summary)
    tables = [b for b in section.blocks if isinstance(b, Table)]
    comparison, params, rmse = tables
    assert [c.name for c in comparison.columns] == [
        "axis", "RMSE", "correlation", "delay [ms]", "overshoot real / sim [% of step]",
        "ISE sim / real (whole / settled)"]
    assert [c.plain() for c in comparison.rows[0]][:4] == ["pitch", "0.705 deg", "0.988", "20"]
    rows = {r[0].plain(): [c.plain() for c in r[1:]] for r in params.rows}
    # a file written before the calibration gave deviations: '-' in their column
    assert rows["viscous_nms_rad"] == ["N·m·s/rad", "0.05", "0.319", "-", "[0, 7.7]", "no"]
    assert rows["coulomb_nm"] == ["N·m", "0.05", "0", "-", "[0, 7.7]", "ON ITS BOUND"]
    assert rows["rise_s"] == ["s", "0.06", "1", "-", "[0.001, 1]", "ON ITS BOUND"]
    assert rows["inertia_scale"][:2] == ["× nominal", "1"]
    assert rows["rate_rad_s"] == ["rad/s", "0.043", "0.06", "-", "measured (not fitted)", "-"]
    ratio = {r[0].plain(): r[3].plain() for r in rmse.rows}
    assert ratio == {"pitch": f"{(0.31 / 0.9) ** 2:.3g}", "fit (weighted, all axes)": "0.0402"}
    warnings = [n for b in section.blocks if getattr(b, "kind", None) == "warning"
                for n in b.items]
    assert warnings == ["coulomb_nm, rise_s ended on a bound of its search range: the "
                        "recording does not pin it down, or it lies outside the range"]


def _write_tuning(folder: Path, doc: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "tuning.json").write_text(json.dumps(doc))


def _demo_like(root: Path, first: dict, second: dict) -> Path:
    """A folder as the demo leaves it: two tunings and their gains files recorded by one
    manifest, the second exported."""
    from rotortune.core.runs import Run
    from rotortune.firmware.files import write_params

    root.mkdir()
    _write_tuning(root / "tuning-report", first)
    _write_tuning(root / "tuning-report-calibrated", second)
    (root / "gains-nominal.yaml").write_text("controller: {structure: px4}\n# nominal\n")
    (root / "gains.yaml").write_text("controller: {structure: px4}\n# calibrated\n")
    import hashlib

    sha = hashlib.sha256((root / "gains.yaml").read_bytes()).hexdigest()
    write_params(root / "gains.params", "px4", {"MC_YAWRATE_P": 0.6},
                 [f"gains {root / 'gains.yaml'} sha256 {sha}"])
    with Run(root, "demo", {}) as run:
        run.step("tune", outputs=[root / "gains-nominal.yaml",
                                  root / "tuning-report" / "tuning.json"])
        run.step("re-tune", outputs=[root / "gains.yaml",
                                     root / "tuning-report-calibrated" / "tuning.json"])
        run.step("export", inputs=[root / "gains.yaml"], outputs=[root / "gains.params"])
        run.finish()
    return root


def _text(html: str) -> str:
    return unescape(re.sub(r"<[^>]+>", "", html))


def test_each_tuning_section_names_its_own_gains_file_and_the_verdict_leads(tmp_path, px4):
    from rotortune.report.html import build_report, collect

    second = copy.deepcopy(px4)
    second["loops"]["yaw"]["gains"]["MC_YAWRATE_P"] = 0.6
    root = _demo_like(tmp_path / "demo", px4, second)
    c = collect(root)
    gains = {f.name: g.name for f, _, g in c.tunings}
    assert gains == {"tuning-report": "gains-nominal.yaml",
                     "tuning-report-calibrated": "gains.yaml"}
    assert c.flown()[0].name == "tuning-report-calibrated"
    html = build_report(root).read_text()
    sections = re.findall(r'<section id="([a-z]+)">', html)
    assert sections[0] == "verdict"
    top = _text(html[:html.index('<section id="runs">')])
    assert f"load into the flight controller: {(root / 'gains.params').resolve()} (px4" in top
    assert "MC_YAWRATE_P 0.6 (at max 0.6)" in top
    assert "not checked" in top and "every check passed" not in top
    nominal = html[html.index("Tuning in <code>tuning-report</code>"):
                   html.index("Tuning in <code>tuning-report-calibrated</code>")]
    assert "gains file <code>gains-nominal.yaml</code>" in nominal
    assert "# nominal" in nominal and "# calibrated" not in nominal
    assert f"rotortune export {root.resolve() / 'gains-nominal.yaml'} --format px4" in \
        _text(nominal)
    assert "This tuning's own verdict" in _text(nominal)


def test_the_html_verification_is_tables_not_a_dump(tmp_path, verify_summary):
    from rotortune.report.html import build_report

    (tmp_path / "verify").mkdir()
    (tmp_path / "verify" / "verify.json").write_text(json.dumps(verify_summary))
    html = build_report(tmp_path).read_text()
    part = html[html.index('<section id="verification">'):]
    part = part[:part.index("</section>")]
    assert "delay [ms]" in part and "squared-error ratio after / before" in part
    assert "every number" not in part and "<th>field</th>" not in part  # no nested dump
    # nothing tuned here: nothing to load, said so
    assert "nothing to load: no tuning here" in _text(html[:html.index('id="runs"')])


def test_cli_tune_prints_the_verdict(monkeypatch, tmp_path, px4):
    from typer.testing import CliRunner

    import rotortune.cli as cli
    from rotortune.cli import app

    px4 = dict(px4, out=str(tmp_path / "gains.yaml"), report=str(tmp_path / "gains-report"))
    px4["loops"]["vertical"]["gains"]["MPC_Z_P"] = 1.5
    monkeypatch.setattr(cli, "tune_to_folder", lambda *a, **k: px4)
    r = CliRunner().invoke(app, ["tune", "kruk", "--budget", "0", "--out",
                                 str(tmp_path / "gains.yaml")])
    assert r.exit_code == 0, r.output
    out = " ".join(r.stdout.split())
    assert "verdict: every check made passed; not checked: idle / minimum duty" in out
    assert f"rotortune export {tmp_path / 'gains.yaml'} --format px4" in out
    assert "MPC_Z_P 1.5 (at max 1.5)" in out
    assert out.index("verdict:") < out.index("cost start → tuned")  # the verdict leads


def test_the_demo_summary_counts_failures_survived_not_upright_and_level(px4, monkeypatch):
    """A failure.json whose cases stay upright and level but sink (issue 26's 16.7 m): the
    demo's summary counts them upright and level, and survived in none."""
    import rotortune.report.demo_summary as demo_summary
    from rotortune.report.summary import Section
    from rotortune.sim.failure import failure_counts

    sinking = {"upright": True, "level_at_end": True, "status": "not tracking",
               "height_lost_m": 16.7, "survives": False}
    report = {"cases": [{"simulation": {"full": sinking, "empty": sinking}}] * 2,
              "survival": {"max_height_lost_m": 3.0, "max_descent_m_s": 0.5}}
    d = {"out": "/tmp/demo", "firmware": "px4", "vehicle": "kruk", "fits": {}, "noise": {},
         "lag": {"rise_s": 0.06, "fall_s": 0.09}, "summary": {},
         "export": {"path": "/tmp/demo/gains.params", "warnings": []},
         "tuning": px4, "retuning": copy.deepcopy(px4),
         "full_manoeuvre_ise": {"stock_gains": {"roll": 0.05}, "tuned_gains": {"roll": 0.02}},
         "failure": failure_counts(report)}
    monkeypatch.setattr(demo_summary, "vehicle_section", lambda s: Section("vehicle"))
    (failure,) = [s for s in demo_sections(d) if s.title == "one motor out (tuned gains)"]
    text = failure.blocks[0].plain()
    assert "survives at both battery levels in 0 of 2 (upright, level again, less than 3 m " \
           "lost, descending slower than 0.5 m/s at the end, the run stable)" in text
    assert "upright in 2, level again in 2" in text
    assert json.loads(json.dumps(d["failure"]))["survives"] == 0  # demo.json's count
