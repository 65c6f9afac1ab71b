"""``rotortune ui`` serves the page on 127.0.0.1 until interrupted, and refuses bad input
with one message before serving."""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

httpx = pytest.importorskip("httpx2", reason="the test extra's httpx2 is absent")
pytest.importorskip("uvicorn", reason="the ui extra (pip install rotortune[ui]) is absent")

ROTORTUNE = [str(Path(sys.executable).parent / "rotortune")]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_ui_serves_the_page_and_its_bundled_uplot(tmp_path):
    port = _free_port()
    proc = subprocess.Popen([*ROTORTUNE, "ui", "kruk", "--structure", "px4", "--no-browser",
                             "--port", str(port), "--out", str(tmp_path / "g.yaml")],
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline, page = time.monotonic() + 60, None
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                page = httpx.get(f"http://127.0.0.1:{port}/", timeout=2)
                break
            except httpx.TransportError:
                time.sleep(0.2)
        assert page is not None and page.status_code == 200, proc.poll()
        assert "/static/uPlot.iife.min.js" in page.text
        js = httpx.get(f"http://127.0.0.1:{port}/static/uPlot.iife.min.js")
        assert js.status_code == 200 and "uPlot" in js.text  # served from the package
    finally:
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=30)
    assert f"http://127.0.0.1:{port}/" in stderr and "Kruk, px4, roll-step" in stderr


def test_ui_refuses_an_unknown_scenario(tmp_path):
    r = subprocess.run([*ROTORTUNE, "ui", "kruk", "--scenario", "nope", "--no-browser"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "nope" in r.stderr and "Traceback" not in r.stderr


def test_the_bundled_uplot_carries_its_licence():
    # the page's charts live with the report's (one implementation)
    static = Path(__file__).resolve().parents[2] / "src" / "rotortune" / "report" / "static"
    assert "MIT License" in (static / "uPlot.LICENSE").read_text()
    assert (static / "uPlot.min.css").stat().st_size > 1000


def test_without_the_ui_extra_the_command_says_what_to_install():
    code = ("import sys; sys.modules['starlette'] = None; sys.argv = ['rotortune', 'ui', "
            "'kruk', '--no-browser']; from rotortune.cli import main; main()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1 and "pip install rotortune[ui]" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
