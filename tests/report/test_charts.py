"""The report's time-series charts: drawn in the browser by the live page's own chart code
(charts.js over uPlot) from the runs' trajectory CSVs; the data are the CSVs' numbers, the
series the page's."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from rotortune.airframe.vehicle import load_vehicle
from rotortune.core.errors import InputError
from rotortune.dynamics.compile import SimOptions
from rotortune.pipeline.simulation import simulate_to_folder
from rotortune.report.charts import asset, chart_data, chart_html
from rotortune.report.html import build_report
from rotortune.sim.run import simulate
from rotortune.sim.trajectory import read_trajectory_csv
from rotortune.tuning.output import write_report
from rotortune.tuning.procedure import tune

CHROMIUM = Path("/usr/bin/chromium")
DEG = 180 / np.pi


def test_chart_data_is_the_runs_own_columns():
    tr = simulate("kruk", "roll-step", duration_s=1.0, seed=3)
    cols = tr.columns()
    d = chart_data(cols, ["roll"], idle_duty=0.2)
    (a,) = d["axes"]
    assert (a["axis"], a["unit"]) == ("roll", "rad")
    np.testing.assert_array_equal(a["setpoint"], cols["ref_roll_rad"])
    np.testing.assert_array_equal(a["response"], cols["true_roll_rad"])
    np.testing.assert_array_equal(a["sensed"], cols["meas_roll_rad"])
    assert len(d["duties"]) == 8 and d["duties"][3] == tr.duty[:, 3].tolist()
    assert d["idle_duty"] == 0.2 and d["full_duty"] == 1.0
    # an inner loop's rate; the climb rate is up, the kernel's vertical speed down (NED)
    up = simulate("kruk", "climb-step", duration_s=1.0, options=SimOptions(inner_only=True))
    d = chart_data(up.columns(), ["vertical"], inner_only=True)
    assert (d["axes"][0]["axis"], d["axes"][0]["unit"]) == ("vertical rate", "m/s")
    np.testing.assert_array_equal(d["axes"][0]["response"],
                                  -up.columns()["true_vertical_speed_m_s"])
    with pytest.raises(ValueError, match="not an axis"):
        chart_data(cols, ["heave"])


def test_a_diverged_value_is_a_gap_and_the_data_cannot_close_its_script():
    tr = simulate("kruk", "roll-step", duration_s=0.5)
    cols = dict(tr.columns())
    cols["true_roll_rad"] = cols["true_roll_rad"].copy()
    cols["true_roll_rad"][-1] = np.inf
    d = chart_data(cols, ["roll"])
    assert d["axes"][0]["response"][-1] is None
    d["note"] = "</script><script>alert(1)</script> & <!--"
    html = chart_html(d, "rt-chart-9")
    body = html.split('data-target="rt-chart-9">', 1)[1]
    assert body.count("</script>") == 1 and body.endswith("</script>") and "<!--" not in body
    assert json.loads(body[:-len("</script>")])["note"] == d["note"]


def test_a_broken_trajectory_csv_is_located(tmp_path):
    f = tmp_path / "trajectory.csv"
    f.write_text("time_s,ref_roll_rad\n0,0\n0.0025,fast\n")
    with pytest.raises(InputError, match=r"trajectory.csv:3: expected 2 numbers"):
        read_trajectory_csv(f)
    f.write_text("t,roll\n0,0\n")
    with pytest.raises(InputError, match=r"trajectory.csv:1: not a rotortune trajectory"):
        read_trajectory_csv(f)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A sim run and a tuning report (PX4, the roll loop, budget 0), as the commands write
    them."""
    root = tmp_path_factory.mktemp("runs")
    simulate_to_folder("kruk", "roll-step", out=root / "sim", seed=1)
    kruk = load_vehicle("kruk")
    result = tune(kruk, stages="axis", loops=("roll",), budget=0, structure="px4")
    write_report(result, kruk, root / "tune-report")
    return root


def test_the_report_draws_the_traces_not_their_pngs(runs, tmp_path):
    html = build_report(runs, tmp_path / "report.html").read_text()
    # the stages' and the simulation's figures are charts; the geometry (the sim run's
    # vehicle) and the cost history stay PNG
    assert html.count('<div class="rt-chart" id=') == 3
    assert html.count("<img") == 2 and 'alt="top view of the units"' in html
    assert asset("charts.js") in html and asset("uPlot.iife.min.js") in html
    # no chart (a folder of a verification only): no chart code either
    only = tmp_path / "only"
    (only / "verify").mkdir(parents=True)
    (only / "verify" / "verify.json").write_text("{}")
    assert "rtCharts" not in build_report(only).read_text()


def test_an_older_tuning_folder_without_traces_keeps_its_figures(runs, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(runs / "tune-report", old / "tune-report")
    doc = json.loads((old / "tune-report" / "tuning.json").read_text())
    del doc["traces"]
    (old / "tune-report" / "tuning.json").write_text(json.dumps(doc))
    html = build_report(old).read_text()
    assert "rt-chart-1" not in html and html.count("<img") == 3  # two stages, cost history
    # a trace that cannot be read says so, with its figure
    doc = json.loads((runs / "tune-report" / "tuning.json").read_text())
    (old / "tune-report" / "tuning.json").write_text(json.dumps(doc))
    (old / "tune-report" / "stage-roll-rate.csv").write_text("time_s,ref_roll_rad\n0,x\n")
    html = build_report(old).read_text()
    assert "stage-roll-rate.csv:2: expected 2 numbers; its figure instead" in html
    assert html.count('<div class="rt-chart" id=') == 1 and html.count("<img") == 2


# ---------------------------------------------------------------------- in the browser
def _browser():
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="playwright is not installed (the test extra has it)")
    if not CHROMIUM.exists():
        pytest.skip("Chromium is not installed at /usr/bin/chromium (make test installs it "
                    "with apt-get when run as root)")
    return sync_api


_SERIES = """(u) => u.series.map((s, i) => ({label: s.label, dash: s.dash || null,
    width: s.width === undefined ? null : s.width,
    stroke: typeof s.stroke === "function" ? s.stroke(u, i) : s.stroke}))"""
_CHARTS = f"""() => rtCharts.drawn.map(d => ({{id: d.id, kind: d.kind, axis: d.axis,
    series: ({_SERIES})(d.chart), ylabel: d.chart.axes[1].label,
    data: d.chart.data.map(a => Array.from(a, v => v === null ? NaN : v))}}))"""
#: share of a canvas' pixels in the simulated trace's orange (#ff7f0e)
_ORANGE = """(c) => { const x = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let n = 0; for (let i = 0; i < x.length; i += 4)
      n += x[i] > 220 && x[i + 1] > 100 && x[i + 1] < 160 && x[i + 2] < 70;
    return n / (c.width * c.height); }"""


@pytest.mark.slow
def test_the_reports_charts_are_drawn_offline_with_the_saved_values(runs, tmp_path):
    sync_api = _browser()
    page_file = build_report(runs, tmp_path / "report.html")
    requests = []
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        pg = b.new_page(viewport={"width": 1300, "height": 1000})
        errors = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.on("request", lambda r: requests.append(r.url))
        pg.goto(page_file.as_uri())
        pg.wait_for_function("window.rtCharts && rtCharts.drawn.length === 9")
        charts = pg.evaluate(_CHARTS)
        canvases = pg.locator(".rt-chart canvas")
        assert canvases.count() == 9
        orange = [canvases.nth(i).evaluate(_ORANGE) for i in range(9)]
        b.close()
    assert not errors and requests == [page_file.as_uri()]  # nothing fetched: offline
    kinds = [(c["id"], c["kind"], c["axis"]) for c in charts]
    ids = sorted({c["id"] for c in charts})
    assert len(ids) == 3 and all(k in kinds for k in [
        (ids[0], "tracking", "roll rate"), (ids[0], "error", "roll rate"),
        (ids[1], "tracking", "roll"), (ids[2], "duty", None)])
    # every tracking and error chart shows its orange response
    assert all(o > 1e-3 for o, c in zip(orange, charts) if c["kind"] != "duty")

    def check(group, csv, true, ref, meas):
        col = read_trajectory_csv(csv)
        t, e, d = (next(c for c in charts if c["id"] == group and c["kind"] == k)
                   for k in ("tracking", "error", "duty"))
        labels = [s["label"] for s in t["series"]]
        assert labels == ["t (s)", "simulated sensor (with noise)", "setpoint", "simulated"]
        for series, name in zip(t["data"], ["time_s", meas, ref, true]):
            np.testing.assert_array_equal(series, col[name])
        np.testing.assert_array_equal(e["data"][1], (col[ref] - col[true]) ** 2)
        for m in range(8):
            np.testing.assert_array_equal(d["data"][1 + m], col[f"duty_{m}"])
        sat = np.where(col["saturated"] > 0, 1.02, np.nan)
        np.testing.assert_array_equal(d["data"][-1], sat)

    # the rate stage draws the roll rate, the simulation the roll angle (degrees on the axis)
    check(ids[0], runs / "tune-report" / "stage-roll-rate.csv", "true_roll_rate_rad_s",
          "ref_roll_rad", "meas_roll_rate_rad_s")
    check(ids[2], runs / "sim" / "trajectory.csv", "true_roll_rad", "ref_roll_rad",
          "meas_roll_rad")
    assert {c["ylabel"] for c in charts if c["id"] == ids[0]} == {"deg/s", "(deg/s)²", "duty"}
    assert {c["ylabel"] for c in charts if c["id"] == ids[2]} == {"deg", "deg²", "duty"}
    idle = min(load_vehicle("kruk").idle_duty)
    duty = next(c for c in charts if c["id"] == ids[2] and c["kind"] == "duty")
    assert set(duty["data"][9]) == {idle} and set(duty["data"][10]) == {1.0}


@pytest.mark.slow
def test_the_page_and_the_report_share_one_chart_code(tmp_path):
    sync_api = _browser()
    pytest.importorskip("uvicorn", reason="the ui extra (pip install rotortune[ui]) is absent")
    from rotortune.ui.server import BackgroundServer
    from rotortune.ui.session import Session

    session = Session("kruk", structure="px4", scenario="roll-step", duration_s=None)
    # the report of the same run: the page's starting gains simulated by rotortune sim
    gains = session.save(tmp_path / "start.yaml")
    simulate_to_folder("kruk", "roll-step", gains, out=tmp_path / "runs" / "sim", seed=0)
    report = build_report(tmp_path / "runs", tmp_path / "report.html")
    inlined = re.findall(r"<script>(.*?)</script>", report.read_text(), re.S)
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        with BackgroundServer(session, gains_out=tmp_path / "g.yaml") as url:
            pg = b.new_page(viewport={"width": 1400, "height": 1000})
            pg.goto(url)
            pg.wait_for_function("window.rt && rt.lastSeq === 0 && rt.charts.duty")
            served = pg.evaluate("fetch('/static/charts.js').then(r => r.text())")
            page = {k: pg.evaluate(f"({_SERIES})(rt.charts.{k})") for k in
                    ("response", "error", "duty")}
            page_axes = pg.evaluate("['response', 'error'].map(k => rt.charts[k].axes[1].label)")
            page_response = pg.evaluate("Array.from(rt.charts.response.data[2])")
        rp = b.new_page(viewport={"width": 1400, "height": 1000})
        rp.goto(report.as_uri())
        rp.wait_for_function("window.rtCharts && rtCharts.drawn.length === 3")
        drawn = {c["kind"]: c for c in rp.evaluate(_CHARTS)}
        b.close()
    # one file: what the page serves is what the report inlines
    assert served == asset("charts.js") and served in inlined
    # the same run in both (the report's from its CSV, 9 significant digits)
    np.testing.assert_allclose(drawn["tracking"]["data"][3], page_response, rtol=1e-8,
                               atol=1e-12)
    # the same series: labels, colours, dashes and widths (the page adds its ghost trace,
    # the report the sensed signal)
    for kind, key in (("tracking", "response"), ("error", "error"), ("duty", "duty")):
        mine = {s["label"]: s for s in drawn[kind]["series"]}
        theirs = {s["label"]: s for s in page[key]}
        common = set(mine) & set(theirs)
        assert common >= ({"setpoint", "simulated"} if kind == "tracking" else {"simulated"}
                          if kind == "error" else {"motor 1", "motor 8", "idle", "saturated"})
        for label in common:
            assert mine[label] == theirs[label], (kind, label)
    assert theirs.keys() == mine.keys()  # the duties: the very same series
    assert page["response"][1]["stroke"] == "#000000" and page["response"][1]["dash"] == [6, 4]
    assert page["response"][2]["stroke"] == "#ff7f0e"  # core.plotting's simulated orange
    assert page_axes == [drawn["tracking"]["ylabel"], drawn["error"]["ylabel"]] == \
        ["deg", "deg²"]
