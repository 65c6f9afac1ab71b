"""Browser-measured latency of the live tuning page: a change of MC_ROLLRATE_P to its redrawn
charts (Kruk, PX4 structure, roll-step on the roll axis plant, 5 s at the vehicle's 400 Hz).

The page stamps each change as it sends it and again in the animation frame after the run's
charts took the new data; the difference is the latency (the WebSocket both ways, the kernel
run, encoding, parsing and uPlot's drawing, and the wait for the next painted frame). The
server is ``rotortune ui`` in its own process, as a user runs it. Each change is sent when
the previous one is drawn (a slider being dragged: the margins, computed once the gains
rest for 0.1 s, mostly do not run between; when they do, they are in the numbers). Needs
Chromium at /usr/bin/chromium and playwright; nothing is reported otherwise.
"""
from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHROMIUM = Path("/usr/bin/chromium")


def ui_latency(changes: int = 100) -> dict:
    """``ui_update_ms_p50`` / ``_p95`` (and the max) over `changes` changes."""
    try:
        import uvicorn  # noqa: F401  (the ui extra)
        from playwright.sync_api import sync_playwright
    except ImportError:
        return {}
    if not CHROMIUM.exists():
        return {}
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    rotortune = str(Path(sys.executable).parent / "rotortune")
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen([rotortune, "ui", "kruk", "--structure", "px4", "--scenario",
                                   "roll-step", "--duration", "5", "--no-browser", "--port",
                                   str(port), "--out", f"{tmp}/gains.yaml"],
                                  stderr=subprocess.DEVNULL)
        try:
            return _measure(f"http://127.0.0.1:{port}/", changes, sync_playwright)
        finally:
            server.terminate()
            server.wait(timeout=30)


def _measure(url: str, changes: int, sync_playwright) -> dict:
    values = np.linspace(0.08, 0.3, changes)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        deadline = time.monotonic() + 60
        while True:
            try:
                page.goto(url)
                break
            except Exception:  # the server is still starting
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        page.wait_for_function("window.rt && rt.lastSeq === 0 && rt.marginsSeq === 0",
                               timeout=60000)
        for k, v in enumerate(values, start=1):  # the first ones warm up; all counted
            page.evaluate(f"""() => {{ const s = document.getElementById('ctl-MC_ROLLRATE_P');
                s.value = {v}; s.dispatchEvent(new Event('input')); }}""")
            page.wait_for_function(f"rt.lastSeq >= {k}")
        lat = np.array(page.evaluate("rt.latencies"))
        parts = np.array(page.evaluate("rt.parts"))
        browser.close()
    return {"ui_update_ms_p50": float(np.percentile(lat, 50)),
            "ui_update_ms_p95": float(np.percentile(lat, 95)),
            "ui_update_ms_max": float(lat.max()), "ui_update_steps": 5 * 400,
            # the median of each part: to the page (socket + run), charts given the data,
            # to the next painted frame
            "ui_update_ms_p50_to_page": float(np.median(parts[:, 0])),
            "ui_update_ms_p50_set_data": float(np.median(parts[:, 1])),
            "ui_update_ms_p50_to_paint": float(np.median(parts[:, 2]))}


if __name__ == "__main__":
    for k, v in ui_latency().items():
        print(f"{k:40s} {v:14.2f}")
