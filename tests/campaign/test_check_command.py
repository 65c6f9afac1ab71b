"""rotortune check end to end: the folder, the certificate's keys, replay of the worst
sample with rotortune sim --sample, the report section, nothing written when interrupted."""
from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from rotortune.cli import app
from rotortune.core.runs import read_manifest
from rotortune.pipeline.check import check_to_folder
from rotortune.report.collect import collect
from rotortune.report.html import render

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def checked(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "check"
    r = invoke("check", "kruk", "--samples", 5, "--seed", 3, "--workers", 0, "--out", out,
               "--json")
    assert r.exit_code == 0, r.output
    assert "samples: 4/5 done" in r.stderr and "all 5 samples done" in r.stderr  # lines
    return out, json.loads(r.stdout)


def test_the_certificate_and_its_folder(checked):
    out, cert = checked
    for key in ("samples", "stable_fraction", "stable_fraction_lower_95", "worst"):
        assert key in cert
    assert cert["samples"] == 5 and cert["seed"] == 3 and len(cert["worst"]) == 5
    assert json.loads((out / "check.json").read_text()) == cert
    names = {p.name for p in out.iterdir()}
    assert {"check.json", "samples.csv", "histograms.png", "run.json"} <= names
    assert {w["sample_file"] for w in cert["worst"]} <= names
    rows = (out / "samples.csv").read_text().splitlines()
    assert len(rows) == 6 and rows[0].startswith("index,status,ise_roll_rad2s")
    m = read_manifest(out)
    assert m["status"] == "complete" and m["summary"]["samples"] == 5


def test_the_worst_sample_replays_with_sim(checked, tmp_path):
    out, cert = checked
    w = cert["worst"][0]
    r = invoke("sim", "kruk", "--scenario", "full-manoeuvre", "--sample",
               out / w["sample_file"], "--out", tmp_path / "replay", "--json")
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)
    assert s["plant"] == "full" and s["status"] == w["status"]
    assert s["ise"] == w["ise"]


def test_a_sample_of_another_vehicle_is_refused(checked, tmp_path):
    out, cert = checked
    r = invoke("sim", "falcon-v5", "--scenario", "full-manoeuvre", "--sample",
               out / cert["worst"][0]["sample_file"], "--out", tmp_path / "x")
    assert r.exit_code == 1 and "drawn for Kruk" in r.output


def test_the_report_shows_the_check(checked):
    out, cert = checked
    c = collect(out.parent)
    assert c.sections()["checks"] == 1
    html = render(c)
    assert "Monte Carlo check" in html and f"{cert['stable']} of 5" in html
    assert html.count("data:image/png;base64") >= 1


def test_an_interrupted_check_writes_nothing(tmp_path):
    def stop(done, total, message):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        check_to_folder("kruk", samples=8, workers=0, out=tmp_path / "c", progress=stop,
                        margins=False)
    assert not (tmp_path / "c").exists()
    assert list(tmp_path.iterdir()) == []


def test_bad_counts_are_refused(tmp_path):
    assert invoke("check", "kruk", "--samples", 0, "--out", tmp_path / "c").exit_code == 2
    assert invoke("check", "kruk", "--workers", -1, "--out", tmp_path / "c").exit_code == 2
    assert not (tmp_path / "c").exists()
