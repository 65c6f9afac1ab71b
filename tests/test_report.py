"""rotortune report: one self-contained HTML file, rendered in headless Chromium."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from rotortune.cli import app
from rotortune.core.errors import InputError
from rotortune.report.html import build_report, collect

runner = CliRunner()
CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def runs(demo_run, tmp_path_factory):
    """A copy of the session's demo folder (it verifies and exports too), plus a
    verification folder whose text needs escaping."""
    root = tmp_path_factory.mktemp("runs")
    shutil.copytree(demo_run.folder, root, dirs_exist_ok=True)
    ver = root / "verify-by-hand"
    ver.mkdir()
    (ver / "verify.json").write_text(json.dumps(
        {"log": "logs/stand.csv", "rmse": {"pitch_deg": 1.25}, "note": "<b>&escaped</b>"}))
    shutil.copyfile(root / "figures" / "full-manoeuvre-tuned-gains.png", ver / "pitch.png")
    return root


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs, self.imgs = [], 0

    def handle_starttag(self, tag, attrs):
        self.imgs += tag == "img"
        self.refs += [v for k, v in attrs if k in ("src", "href") and v is not None]


@pytest.mark.slow
def test_report_sections_and_self_contained(runs, tmp_path):
    out = tmp_path / "report.html"
    r = runner.invoke(app, ["report", str(runs), "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout)["sections"]
    assert s["vehicle"] and s["fits"] == 1 and s["tunings"] == 2 and s["runs"] == 1
    assert s["verifications"] == 2 and s["params"] == 1 and s["simulations"] == 2
    assert s["filters"] == 1  # the demo's filters.json: the proposal and what it costs
    html = out.read_text()
    tags = _Tags()
    tags.feed(html)
    assert all(ref.startswith(("data:image/png;base64,", "#")) for ref in tags.refs)
    assert tags.imgs >= 1 + 1 + 2 + 1  # geometry, fit, cost histories, verify
    # the time series are charts drawn from the runs' CSVs: every stage of both tunings
    # (the stand's too, where one ran), the two full manoeuvres
    docs = [json.loads((runs / f / "tuning.json").read_text())
            for f in ("tuning-report", "tuning-report-calibrated")]
    stages = sum(len(d["stages"]) + bool(d.get("stand")) for d in docs)
    assert html.count('<div class="rt-chart" id=') == stages + 2 >= 2 + 2
    assert 'data:image/png' not in html.split('id="simulation"')[1].split("</section>")[0]
    assert "MC_ROLLRATE_P" in html and "&lt;b&gt;&amp;escaped&lt;/b&gt;" in html
    assert "<b>&escaped" not in html
    for text in ("Falcon V5", "thrust / weight", "gain margin [dB]", "pitch.rate", "top view",
                 "Gyro filters", "IMU_GYRO_NF0_FRQ", "PM cost, low-pass [deg]"):
        assert text in html, text


@pytest.mark.slow
def test_report_of_nothing_and_of_a_stale_run(runs, tmp_path):
    with pytest.raises(InputError, match="no rotortune outputs"):
        collect(tmp_path)
    with pytest.raises(InputError, match="not a folder"):
        collect(tmp_path / "missing")
    copy = tmp_path / "copy"
    shutil.copytree(runs, copy)
    doc = json.loads((copy / "run.json").read_text())
    doc["inputs"][0]["sha256"] = "0" * 64  # as if the vehicle file changed since
    (copy / "run.json").write_text(json.dumps(doc))
    assert any("changed or gone" in n for n in collect(copy).notes)
    assert build_report(copy) == copy / "report.html"


_CHECK = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var d = document.createElement("div");
  d.id = "rt-check";
  d.textContent = "images=" + imgs.length + " broken=" + bad.length + " charts=" +
    document.querySelectorAll(".rt-chart").length + " canvases=" +
    document.querySelectorAll(".rt-chart canvas").length;
  document.body.appendChild(d);
});
</script></body>"""


def _chromium(*args, profile: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}",
         "--virtual-time-budget=10000", *args],
        capture_output=True, text=True, timeout=120)


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="Chromium is not installed at "
                    "/usr/bin/chromium (make test installs it with apt-get when run as root)")
def test_report_figures_show_in_chromium(runs, tmp_path):
    from matplotlib.image import imread

    html = build_report(runs, tmp_path / "report.html").read_text()
    checked = tmp_path / "checked.html"
    checked.write_text(html.replace("</body>", _CHECK, 1))
    dom = _chromium("--dump-dom", checked.as_uri(), profile=tmp_path / "profile")
    m = re.search(r'<div id="rt-check">images=(\d+) broken=(\d+) charts=(\d+) '
                  r'canvases=(\d+)</div>', dom.stdout)
    assert m, dom.stderr[-2000:]
    assert int(m.group(1)) >= 5 and int(m.group(2)) == 0
    # each chart drawn: per axis its tracking and error canvases, and the duties
    charts, canvases = int(m.group(3)), int(m.group(4))
    assert charts >= 12 and canvases >= 3 * charts
    shot = tmp_path / "shot.png"
    _chromium(f"--screenshot={shot}", "--window-size=1200,2400", checked.as_uri(),
              profile=tmp_path / "profile")
    pixels = imread(shot)[..., :3]
    assert pixels.shape[0] >= 2000 and pixels.shape[1] >= 1100
    ink = (pixels.mean(axis=2) < 0.9).mean()  # share of pixels that are not (near) white
    assert 0.01 < ink < 0.9 and np.std(pixels) > 0.05
