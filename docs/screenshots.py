"""Regenerate docs/ui.png: ``rotortune ui kruk --structure px4`` in its own process, the roll
step after MC_ROLLRATE_P 0.15 -> 0.25, as docs/cli.md and docs/tutorial.md show it.

Run from the project root with the ui and test extras installed and Chromium at
/usr/bin/chromium: ``.venv/bin/python docs/screenshots.py``.
"""
from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

CHROMIUM = Path("/usr/bin/chromium")
OUT = Path(__file__).resolve().parent / "ui.png"


def main() -> None:
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    rotortune = str(Path(sys.executable).parent / "rotortune")
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen([rotortune, "ui", "kruk", "--structure", "px4", "--no-browser",
                                   "--port", str(port), "--out", f"{tmp}/gains.yaml"],
                                  stderr=subprocess.DEVNULL)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
                page = browser.new_page(viewport={"width": 1300, "height": 1187})
                deadline = time.monotonic() + 60
                while True:
                    try:
                        page.goto(f"http://127.0.0.1:{port}/")
                        break
                    except Exception:
                        if time.monotonic() > deadline:
                            raise
                        time.sleep(0.5)
                page.wait_for_function("window.rt && rt.lastSeq === 0 && rt.marginsSeq === 0",
                                       timeout=60000)
                page.fill("#num-MC_ROLLRATE_P", "0.25")
                page.dispatch_event("#num-MC_ROLLRATE_P", "change")
                page.wait_for_function("rt.lastSeq >= 1 && rt.marginsSeq >= 1", timeout=60000)
                page.screenshot(path=str(OUT), full_page=True)
                browser.close()
        finally:
            server.terminate()
            server.wait(timeout=30)
    print(OUT)


if __name__ == "__main__":
    main()
