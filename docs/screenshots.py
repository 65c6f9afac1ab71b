"""Regenerate docs/ui.png: the page of ``rotortune ui kruk --structure px4`` (served from this
process, `rotortune.ui.server.BackgroundServer`), the roll step after MC_ROLLRATE_P
0.15 -> 0.25, as docs/cli.md and docs/tutorial.md show it.

Run from the project root with the ui and test extras installed and Chromium at
/usr/bin/chromium: ``.venv/bin/python docs/screenshots.py``.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from rotortune.ui.server import BackgroundServer
from rotortune.ui.session import Session

CHROMIUM = Path("/usr/bin/chromium")
OUT = Path(__file__).resolve().parent / "ui.png"


def main() -> None:
    session = Session("kruk", structure="px4", scenario="roll-step", duration_s=5.0)
    with tempfile.TemporaryDirectory() as tmp, \
            BackgroundServer(session, gains_out=Path(tmp) / "gains.yaml") as url, \
            sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        page = browser.new_page(viewport={"width": 1300, "height": 1187})
        page.goto(url)
        page.wait_for_function("window.rt && rt.lastSeq === 0 && rt.marginsSeq === 0",
                               timeout=60000)
        page.fill("#num-MC_ROLLRATE_P", "0.25")
        page.dispatch_event("#num-MC_ROLLRATE_P", "change")
        page.wait_for_function("rt.lastSeq >= 1 && rt.marginsSeq >= 1", timeout=60000)
        page.screenshot(path=str(OUT), full_page=True)
        browser.close()
    print(OUT)


if __name__ == "__main__":
    main()
