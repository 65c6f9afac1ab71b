"""Summaries: one description, the same numbers on the terminal and in the HTML report."""
from __future__ import annotations

import io
import re
from collections import Counter
from html import unescape
from html.parser import HTMLParser

import pytest
from rich.console import Console

from rotortune.report.bench_summary import fit_section, noise_section
from rotortune.report.demo_summary import demo_sections
from rotortune.report.html_blocks import section_html
from rotortune.report.log_summary import verification_section
from rotortune.report.sim_summary import simulation_section
from rotortune.report.summary import Column, Line, Notes, Section, Table, mark
from rotortune.report.terminal import print_section
from rotortune.report.tuning_summary import tuning_section
from rotortune.report.vehicle_summary import vehicle_section


def terminal(section: Section) -> str:
    console = Console(width=400, record=True, file=io.StringIO(), color_system=None)
    print_section(console, section)
    return console.export_text()


class _Text(HTMLParser):
    def __init__(self):
        super().__init__()
        self.parts = []

    def handle_data(self, data):
        self.parts.append(data)


def html_text(section: Section) -> str:
    p = _Text()
    p.feed(section_html(section))
    return " ".join(unescape(x) for x in p.parts)


NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def assert_same(section: Section) -> None:
    """Every line and cell shows in both renderings, and both hold the same numbers,
    formatted the same, as often."""
    term, html = terminal(section), html_text(section)
    for b in section.blocks:
        cells = [b] if isinstance(b, Line) else [c for r in b.rows for c in r] \
            if isinstance(b, Table) else []
        for c in cells:
            assert c.plain() in term, c
            for s in c.spans:
                assert s.text in html, s
    assert Counter(NUMBER.findall(term)) == Counter(NUMBER.findall(html))


def test_vehicle_summary_is_the_same_on_terminal_and_html():
    from rotortune.airframe.effectiveness import summarize
    from rotortune.airframe.vehicle import load_vehicle

    section = vehicle_section(summarize(load_vehicle("kruk")).to_dict())
    assert_same(section)
    term = terminal(section)
    assert "thrust / weight" in term and "effectiveness matrix" in term
    assert "arm from CoM [m]" in term and "[kg·m²]" in term  # brackets are not rich markup


def test_fit_summary_is_the_same_on_terminal_and_html(tmp_path):
    from rotortune.pipeline.bench import fit_files
    from rotortune.pipeline.reference import reference_folder

    bench = reference_folder("kruk") / "bench"
    s = fit_files(sorted(bench.glob("single_*.csv")), tmp_path / "single.json")
    section = fit_section(s)
    assert_same(section)
    assert f"{s['thrust']['r2']:.5f}" in terminal(section)
    assert "<details><summary>import notes and assumptions" in section_html(section)


def test_tuning_summary_marks_what_failed(tuning_summary):
    section = tuning_section(tuning_summary, vehicle="Kruk", robust="cautious")
    assert_same(section)
    term = terminal(section)
    assert "roll inner" in term and "inf" in term  # a null margin is an infinite one
    assert "roll 0.01235 → unstable" in term and "no: inertia x1.3" in term
    assert "on every loop: NO" in term and "note: the yaw loop kept its gains [1 of 2]" in term
    html = section_html(section)
    assert '<span class="bad">NO</span>' in html and '<span class="ok">yes</span>' in html


def test_verdict_is_the_same_on_terminal_and_html(tuning_summary):
    from rotortune.report.verdict import verdict_section

    tuning_summary["loops"]["roll"]["gains"] = {"MC_ROLLRATE_P": 0.5, "MC_ROLL_P": 6.0}
    section = verdict_section(tuning_summary, gains="gains.yaml")
    assert_same(section)
    term = terminal(section)
    assert "verdict: NOT PASSED" in term and "roll outer (GM 4.6 dB, PM 38.1 deg)" in term
    assert "MC_ROLLRATE_P 0.5 (at max 0.5)" in term and "not checked" in term
    assert '<span class="warn">not checked</span>' in section_html(section)


def test_simulation_verification_and_noise_summaries(verify_summary):
    sim = {"vehicle": "Kruk", "scenario": "roll-step", "plant": "roll", "stable": False,
           "steps": 812, "saturated_steps": 3, "ise": {"roll": 0.0123456, "vertical": None},
           "notes": ["stopped at 1.62 s"]}
    for section in (simulation_section(sim), verification_section(verify_summary),
                    noise_section({"file": "vibration.csv",
                                   "sensors": {"noise": {"rate_rad_s": 0.0429}},
                                   "std": {"gyro_x_rad_s": 0.02657},
                                   "by_throttle": [{"signal": {"esc_us": 1300.0}, "samples": 924,
                                                    "std": {"gyro_x_rad_s": 0.01725}}]})):
        assert_same(section)
    assert "UNSTABLE: diverged" in terminal(simulation_section(sim))
    assert "0.01235 rad²·s" in terminal(simulation_section(sim))
    assert "friction_scale" in terminal(verification_section(verify_summary))


def test_html_escapes_and_folds():
    section = Section("<unit>", [Line("a ", mark(False, no="<bad>")),
                                 Table(["x", Column("y", True)], [["<td>", "1"]], title="t&t"),
                                 Notes(["<li>"], title="notes", folded=True),
                                 Notes(["& co"], kind="warning")])
    html = section_html(section)
    assert "<unit>" not in html and "<bad>" not in html and "t&t" not in html
    assert "<td>&lt;td&gt;</td>" in html and "<li>&lt;li&gt;</li>" in html
    assert "&lt;unit&gt;" in html and "&lt;bad&gt;" in html and "t&amp;t" in html
    assert '<p class="note">warning: &amp; co</p>' in html
    assert "<td class=num>1</td>" in html


@pytest.mark.slow
def test_demo_result_reads_the_same_everywhere(demo_run):
    sections = demo_sections(demo_run.result)
    assert [s.title for s in sections][-5:] == ["verification on the stand (synthetic log of a "
                                                "\"true\" vehicle)", "tuning", "verdict",
                                                "one motor out (tuned gains)", "outputs"]
    for section in sections:
        assert_same(section)
    ise = demo_run.result["full_manoeuvre_ise"]
    term = terminal(sections[-4])
    assert f"{ise['tuned_gains']['roll']:.4g} rad²·s" in term
    verdict = terminal(sections[-3])
    assert f"load into the flight controller: {demo_run.folder / 'gains.params'}" in \
        " ".join(verdict.split())
    idle = demo_run.result["retuning"]["idle"]  # the re-tune checked it: passed or failed
    assert "idle / minimum duty" in verdict and "not checked" not in verdict
    # every check the re-tune failed (margins, stability, idle) is FAILED there, and only those
    from rotortune.report.verdict import tuning_verdict

    failed = [c for c in tuning_verdict(demo_run.result["retuning"]).checks if c.ok is False]
    assert ("FAILED" in verdict) is bool(failed)
    assert all(c.name in verdict for c in failed)
    assert any(c.name.startswith("idle") for c in failed) is (not idle["ok"])
    assert " ".join(idle["detail"].split()[:6]) in " ".join(verdict.split())
    html = (demo_run.folder / "report.html").read_text()
    assert f"{ise['tuned_gains']['roll']:.4g} rad²·s" in html  # the report's result section
    assert html.index('<section id="verdict">') < html.index('<section id="result">')
