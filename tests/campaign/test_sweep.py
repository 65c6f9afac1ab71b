"""rotortune sweep: variants written from the base vehicle, tuned and checked, ranked, and
resumed after an interruption from the steps the manifest recorded."""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

import rotortune.pipeline.sweep as sweep_pipeline  # the tuner it calls is faked
from rotortune.airframe.vehicle import load_vehicle
from rotortune.campaign.sweep import load_sweep, rank, variant_document
from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.core.runs import read_manifest
from rotortune.pipeline.sweep import sweep_to_folder

SWEEP = """name: small
vehicle: kruk
tune: {budget: 0}
check: {samples: 3, seed: 1, scenario: roll-step, margins: false}
variants:
  - name: base
  - {name: heavy, mass_kg: 8.6, battery: {voltage_empty_v: 21.6}}
"""


class FakeTuner:
    """tune_to_folder's stand-in: the vehicle file's own gains, counted (the real tuning is
    a minute a variant; the slow test below runs it)."""

    def __init__(self, stop_at: int | None = None):
        self.calls, self.stop_at = [], stop_at

    def __call__(self, vehicle, *, out, report, **kw):
        self.calls.append(str(vehicle))
        if self.stop_at is not None and len(self.calls) == self.stop_at:
            raise KeyboardInterrupt
        v = load_vehicle(vehicle)
        out.write_text(yaml.safe_dump({"controller": v.spec.controller.model_dump(
            exclude_none=True)}), encoding="utf-8")
        return {"loops": {"roll": {"gains": {"p": 1.0}, "margins": {"inner": {
            "gain_margin_db": 10.0, "phase_margin_deg": 50.0, "ok": True}}}}, "wall_s": 0.0}


@pytest.fixture
def sweep_file(tmp_path):
    f = tmp_path / "sweep.yaml"
    f.write_text(SWEEP, encoding="utf-8")
    return f


def test_a_variant_is_the_base_vehicle_with_its_edits(sweep_file):
    sweep = load_sweep(sweep_file)
    doc = variant_document(sweep, sweep.variants[1])
    base = yaml.safe_load(sweep.vehicle_path.read_text())
    assert doc["mass_kg"] == 8.6 and doc["battery"]["voltage_empty_v"] == 21.6
    assert doc["battery"]["cells"] == base["battery"]["cells"]
    assert doc["units"][1]["position_m"] == base["units"][1]["position_m"]
    assert all(u["model"].startswith("/") for u in doc["units"])


def test_unknown_units_and_fields_are_located(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("name: s\nvehicle: kruk\nvariants:\n  - name: a\n    units: {nose: {}}\n")
    with pytest.raises(InputError, match="no unit 'nose'"):
        load_sweep(f)
    f.write_text("name: s\nvehicle: kruk\nvariants:\n  - name: a\n    mass: 3\n")
    with pytest.raises(InputError) as exc:
        load_sweep(f)
    assert exc.value.line == 5 and "mass" in str(exc.value)


def test_sweep_ranks_and_resumes(sweep_file, tmp_path, monkeypatch):
    out = tmp_path / "out"
    fake = FakeTuner()
    monkeypatch.setattr(sweep_pipeline, "tune_to_folder", fake)
    s = sweep_to_folder(sweep_file, out=out, workers=0)
    assert [r["rank"] for r in s["ranking"]] == [1, 2] and len(fake.calls) == 2
    assert {r["variant"] for r in s["ranking"]} == {"base", "heavy"}
    heavy = next(r for r in s["ranking"] if r["variant"] == "heavy")
    base = next(r for r in s["ranking"] if r["variant"] == "base")
    assert heavy["hover_duty_max"] > base["hover_duty_max"]   # more weight, more duty
    assert heavy["thrust_to_weight_full"] == pytest.approx(
        base["thrust_to_weight_full"] * 7.9 / 8.6, rel=1e-9)
    assert json.loads((out / "sweep.json").read_text())["ranking"] == s["ranking"]
    assert read_manifest(out)["status"] == "complete"
    # a rerun reuses every step
    again = sweep_to_folder(sweep_file, out=out, workers=0)
    assert len(fake.calls) == 2 and len(again["reused"]) == 4
    assert again["ranking"] == s["ranking"]
    # an edited variant alone is tuned and checked again
    sweep_file.write_text(SWEEP.replace("8.6", "8.4"), encoding="utf-8")
    edited = sweep_to_folder(sweep_file, out=out, workers=0)
    assert len(fake.calls) == 3 and fake.calls[-1].endswith("heavy/vehicle.yaml")
    assert edited["reused"] == ["base: tune", "base: check"]


def test_an_interrupted_sweep_goes_on_from_its_last_step(sweep_file, tmp_path, monkeypatch):
    out = tmp_path / "out"
    monkeypatch.setattr(sweep_pipeline, "tune_to_folder", FakeTuner(stop_at=2))
    with pytest.raises(KeyboardInterrupt):
        sweep_to_folder(sweep_file, out=out, workers=0)
    m = read_manifest(out)
    assert m["status"] == "interrupted" and set(m["steps"]) == {"base: tune", "base: check"}
    fake = FakeTuner()
    monkeypatch.setattr(sweep_pipeline, "tune_to_folder", fake)
    s = sweep_to_folder(sweep_file, out=out, workers=0)
    assert s["reused"] == ["base: tune", "base: check"] and len(fake.calls) == 1


def test_ranking_rule():
    rows = [{"variant": v, "stable_fraction_lower_95": lb, "margins_met_fraction": mm,
             "tracking_ise_median": {"roll": ise}}
            for v, lb, mm, ise in (("a", 0.9, 1.0, 0.1), ("b", 0.95, 0.2, 0.5),
                                   ("c", 0.95, 0.2, 0.2), ("d", 0.95, 0.9, 0.9))]
    ranked = rank(rows)
    assert [r["variant"] for r in ranked] == ["d", "c", "b", "a"]
    assert [r["tracking_score"] for r in ranked] == pytest.approx([9.0, 2.0, 5.0, 1.0])


@pytest.mark.slow
def test_three_propellers_for_kruk_are_ranked(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    from propellers import write_sweep

    f = write_sweep(tmp_path, budget=1, samples=24)
    r = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "out"),
                                 "--workers", "0", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    rows = {x["variant"]: x for x in s["ranking"]}
    assert sorted(rows) == ["prop-14in", "prop-15in", "prop-16in"]
    assert sorted(x["rank"] for x in rows.values()) == [1, 2, 3]
    # bigger propellers: more thrust for the same motor, so less duty at hover
    assert rows["prop-14in"]["hover_duty_max"] > rows["prop-15in"]["hover_duty_max"] > \
        rows["prop-16in"]["hover_duty_max"]
    assert rows["prop-14in"]["thrust_to_weight_full"] < rows["prop-16in"][
        "thrust_to_weight_full"]
    for x in rows.values():
        assert (tmp_path / "out" / x["variant"] / "gains.yaml").is_file()
        assert x["gains"]["roll"]["rate"]["p"] > 0


def test_the_command_prints_the_ranking_and_what_it_reused(sweep_file, tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_pipeline, "tune_to_folder", FakeTuner())
    args = ["sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--workers", "0"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "Ranked" in r.stdout and "base" in r.stdout and "heavy" in r.stdout
    assert "reused" not in r.stdout
    r = CliRunner().invoke(app, args)
    assert "reused from the previous run: base: tune, base: check, heavy: tune" in r.stdout
    bad = CliRunner().invoke(app, ["sweep", str(tmp_path / "none.yaml")])
    assert bad.exit_code == 1 and "sweep file not found" in bad.output
