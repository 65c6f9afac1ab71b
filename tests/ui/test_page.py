"""The live page in a real headless browser (Playwright driving the system Chromium): it
loads, moving a slider changes the drawn response and the margins, an unstable gain shows
as unstable, the server's refusal of an out-of-range value is shown on the page, save and
export write files that load back."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("uvicorn", reason="the ui extra (pip install rotortune[ui]) is absent")
sync_api = pytest.importorskip("playwright.sync_api",
                               reason="playwright is not installed (the test extra has it)")

from rotortune.control.gains import load_gains  # noqa: E402
from rotortune.firmware.files import read_params  # noqa: E402
from rotortune.sim.run import simulate  # noqa: E402
from rotortune.ui.server import BackgroundServer  # noqa: E402
from rotortune.ui.session import Session  # noqa: E402

CHROMIUM = Path("/usr/bin/chromium")
pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Chromium is not installed at /usr/bin/chromium (make test "
    "installs it with apt-get when run as root)")]


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser, tmp_path):
    session = Session("kruk", structure="px4", scenario="roll-step", duration_s=2.0)
    with BackgroundServer(session, gains_out=tmp_path / "kruk-gains.yaml",
                          params_out=tmp_path / "kruk.params") as url:
        pg = browser.new_page(viewport={"width": 1400, "height": 1000})
        pg.goto(url)
        pg.wait_for_function("window.rt && rt.lastSeq === 0 && rt.marginsSeq === 0")
        pg.session = session
        yield pg
        pg.close()


def _settled(page, seq: int) -> None:
    page.wait_for_function(f"rt.lastSeq >= {seq} && rt.marginsSeq >= {seq}", timeout=20000)


def _drawn(page) -> tuple[list, str]:
    """The response series the chart holds and the chart's pixels."""
    data = page.evaluate("Array.from(rt.charts.response.data[2], v => v === null ? NaN : v)")
    pixels = page.evaluate("document.querySelector('#chart-response canvas').toDataURL()")
    return data, pixels


def test_page_loads_with_the_firmware_names_and_the_start_run(page):
    assert page.locator("#ctl-MC_ROLLRATE_P").get_attribute("max") == "0.5"
    assert page.locator("#num-MPC_Z_VEL_P_ACC").count() == 1
    assert page.locator("#verdict").get_attribute("data-status") == "stable"
    data, _ = _drawn(page)
    expected = simulate(page.session.vehicle, "roll-step", page.session.start_controller,
                        duration_s=2.0).response("roll")[1]
    np.testing.assert_array_equal(np.array(data), expected)
    assert page.locator("#margins tr[data-loop=roll][data-part=inner] td").count() == 7


def test_moving_a_slider_changes_the_response_and_the_margins(page):
    data0, pixels0 = _drawn(page)
    margins0 = page.locator("#margins tr[data-loop=roll][data-part=inner]").inner_text()
    box = page.locator("#ctl-MC_ROLLRATE_P").bounding_box()
    page.mouse.click(box["x"] + 0.8 * box["width"], box["y"] + box["height"] / 2)
    _settled(page, 1)
    value = float(page.locator("#num-MC_ROLLRATE_P").input_value())
    assert value == pytest.approx(0.01 + 0.8 * 0.49, abs=0.03)  # where the click moved it
    data1, pixels1 = _drawn(page)
    assert page.session.values["MC_ROLLRATE_P"] == value
    expected = simulate(page.session.vehicle, "roll-step", page.session.controller(),
                        duration_s=2.0).response("roll")[1]
    np.testing.assert_array_equal(np.array(data1), expected)
    assert not np.array_equal(data0, data1) and pixels0 != pixels1
    margins1 = page.locator("#margins tr[data-loop=roll][data-part=inner]").inner_text()
    assert margins1 != margins0


def _type(page, name: str, value: str) -> None:
    box = page.locator(f"#num-{name}")
    box.fill(value)
    box.press("Enter")


def test_an_unstable_gain_shows_as_unstable(page):
    _type(page, "MC_ROLL_P", "12")
    _type(page, "MC_ROLLRATE_P", "0.01")
    _settled(page, 2)
    verdict = page.locator("#verdict")
    assert verdict.get_attribute("data-status") == "unstable"
    assert "UNSTABLE: diverged at" in verdict.inner_text()
    assert verdict.get_attribute("class") == "bad"
    assert "FAIL" in page.locator("#margins tr[data-loop=roll][data-part=outer]").inner_text()
    # and it recovers: back to a flying gain
    _type(page, "MC_ROLLRATE_P", "0.15")
    _settled(page, 3)
    assert page.locator("#verdict").get_attribute("data-status") != "unstable"


def test_the_servers_refusal_shows_on_the_page(page):
    _type(page, "MC_ROLLRATE_P", "0.9")
    page.wait_for_function("rt.errors > 0")
    msg = page.locator("#message")
    assert "outside its documented range 0.01 .. 0.5" in msg.inner_text()
    assert msg.get_attribute("class") == "error"
    start = page.session.control("MC_ROLLRATE_P").start
    assert float(page.locator("#num-MC_ROLLRATE_P").input_value()) == start  # put back
    assert page.session.values["MC_ROLLRATE_P"] == start


def test_save_and_export_write_files_that_load_back(page, tmp_path):
    _type(page, "MC_YAWRATE_P", "0.25")
    _settled(page, 1)
    page.click("#save")
    page.wait_for_function("document.getElementById('message').textContent.includes('gains "
                           "file written')")
    assert load_gains(tmp_path / "kruk-gains.yaml").params["MC_YAWRATE_P"] == 0.25
    page.click("#export")
    page.wait_for_function("document.getElementById('message').textContent.includes('para"
                           "meter file written')")
    firmware, params = read_params(tmp_path / "kruk.params")
    assert firmware == "px4" and params["MC_YAWRATE_P"] == pytest.approx(0.25, abs=1e-6)


def test_autotune_a_loop_from_the_page(page):
    before = float(page.locator("#num-MC_PITCHRATE_P").input_value())
    page.locator("#budget").fill("1")
    page.click("#tune-pitch")
    assert page.locator("#cancel").is_enabled()
    page.wait_for_function("rt.progress && rt.progress.stage === 'pitch.rate'", timeout=60000)
    page.wait_for_function("rt.tuned && !rt.tuning", timeout=120000)
    assert "pitch auto-tuned in" in page.locator("#progress").inner_text()
    after = float(page.locator("#num-MC_PITCHRATE_P").input_value())
    assert after != before
    assert after == pytest.approx(page.session.values["MC_PITCHRATE_P"], rel=1e-5)
    assert not page.locator("#cancel").is_enabled()


def test_choosing_another_scenario_redraws_it(page):
    page.select_option("#scenario", "pitch-doublet")
    page.wait_for_function("rt.scenario && rt.lastSeq >= 1", timeout=20000)
    assert "pitch-doublet (pitch plant)" in page.locator("#title").inner_text()
    data, _ = _drawn(page)
    expected = simulate(page.session.vehicle, "pitch-doublet", page.session.controller(),
                        duration_s=2.0).response("pitch")[1]
    np.testing.assert_array_equal(np.array(data), expected)
