"""The live tuning page's server: Starlette, one WebSocket, binary frames of float64 arrays.

The browser sends JSON text messages (``set``, ``reset``, ``save``, ``export``,
``autotune`` of one loop with its progress sent back, ``cancel``); the server
answers each run with one binary frame (`encode_run`) and, when no newer change is waiting,
the loops' margins as a JSON text message, once the gains rest for
`MARGINS_DEBOUNCE_S` (the newest gains' only). Changes that arrive while a run is in progress
are merged (the newest value of each gain wins) and run once: no queue of stale requests.

Examples
--------
>>> s = Session("kruk", structure="px4", duration_s=1.0)
>>> header, arrays = decode_run(encode_run(s, s.set("MC_ROLLRATE_P", 0.2), seq=7))
>>> header["seq"], header["verdict"]["status"], len(arrays["time"])
(7, 'stable', 400)
>>> bool((arrays["response"] == s.run().response("roll")[1]).all())
True
"""
from __future__ import annotations

import asyncio
import json
import struct
import threading
from pathlib import Path

import numpy as np
from starlette.applications import Starlette
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from rotortune.core.errors import InputError
from rotortune.report.charts import ASSETS as CHART_ASSETS
from rotortune.report.charts import CSS_COLOURS
from rotortune.sim.trajectory import Trajectory
from rotortune.tuning.margins import REQUIRED_GM_DB, REQUIRED_PM_DEG
from rotortune.ui.session import Session, TuneCancelled

#: the page (index.html, app.js, ui.css); its charts are the report's (`CHART_ASSETS`)
STATIC = Path(__file__).with_name("static")
#: the margins are computed once the gains have rested this long (s)
MARGINS_DEBOUNCE_S = 0.1


def _tracking(tr: Trajectory, axis: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ref, y = tr.response(axis)
    return ref, y, (ref - y) ** 2


def encode_run(session: Session, tr: Trajectory, seq: int) -> bytes:
    """One run as a binary frame: a little-endian uint32 header length, the JSON header
    (padded with spaces so the arrays start on an 8-byte boundary), then the float64 arrays
    the header's ``arrays`` lists as ``[name, length]``, in that order."""
    ref, y, err = _tracking(tr, session.axis)
    g_ref, g_y, g_err = _tracking(session.start_run, session.axis)
    arrays = [("time", tr.time), ("setpoint", ref), ("response", y), ("sq_error", err),
              ("ghost_time", session.start_run.time), ("ghost_response", g_y),
              ("ghost_sq_error", g_err), ("saturated", tr.saturated.astype(float))]
    if session.compare_run is not None:
        _, c_y, c_err = _tracking(session.compare_run, session.axis)
        arrays += [("compare_time", session.compare_run.time), ("compare_response", c_y),
                   ("compare_sq_error", c_err)]
    arrays += [(f"duty{m}", tr.duty[:, m]) for m in range(tr.duty.shape[1])]
    verdict = tr.verdict.to_dict()
    ise = tr.ise(session.axis)
    header = {
        "type": "run", "seq": seq, "stable": tr.stable, "verdict": verdict,
        "diverged_at_s": None if tr.stable else float(tr.time[-1]) if tr.steps else 0.0,
        "ise": ise if np.isfinite(ise) else None, "axis": session.axis, "plant": session.plant,
        "saturated_fraction": float(np.mean(tr.saturated)) if tr.steps else 0.0,
        "values": session.values,
        "arrays": [[name, len(a)] for name, a in arrays]}
    raw = json.dumps(header, allow_nan=False).encode()
    raw += b" " * ((-(4 + len(raw))) % 8)
    body = b"".join(np.ascontiguousarray(a, dtype="<f8").tobytes() for _, a in arrays)
    return struct.pack("<I", len(raw)) + raw + body


def decode_run(frame: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of an `encode_run` frame (the page's parser, in Python)."""
    (n,) = struct.unpack_from("<I", frame)
    header = json.loads(frame[4:4 + n])
    out, at = {}, 4 + n
    for name, length in header["arrays"]:
        out[name] = np.frombuffer(frame, dtype="<f8", count=length, offset=at)
        at += 8 * length
    return header, out


def _margins_message(margins: dict, seq: int) -> str:
    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, float) and not np.isfinite(x):
            return None if np.isnan(x) else ("inf" if x > 0 else "-inf")
        return x
    return json.dumps({"type": "margins", "seq": seq, "loops": clean(margins)})


class _Connection:
    """One page: the changes waiting (newest value per gain) and the worker that runs them."""

    def __init__(self, ws: WebSocket, session: Session, files: dict) -> None:
        self.ws, self.session, self.files = ws, session, files
        self.pending: dict[str, float] = {}
        self.seq = 0
        self.reset = False
        self.wake = asyncio.Event()
        self.tasks: list[asyncio.Task] = []
        self.margins_wake = asyncio.Event()
        self.margins_wanted: tuple[int, np.ndarray] | None = None
        self.tuning: threading.Event | None = None  # set: cancel the auto-tune running

    async def send_error(self, message: str, name: str | None = None) -> None:
        value = self.session.values.get(name) if name else None
        await self.ws.send_text(json.dumps({"type": "error", "name": name,
                                            "message": message, "value": value}))

    async def receive(self) -> None:
        while True:
            msg = json.loads(await self.ws.receive_text())
            kind = msg.get("type")
            if kind in ("set", "reset", "autotune") and self.tuning is not None:
                await self.send_error("an auto-tune is running: wait for it or cancel it",
                                      msg.get("name"))
            elif kind == "cancel":
                if self.tuning is not None:
                    self.tuning.set()
            elif kind == "autotune":
                self.tuning = threading.Event()
                self.tasks.append(asyncio.create_task(
                    self.autotune(str(msg.get("loop")), msg.get("budget", 3), self.tuning)))
            elif kind == "set":
                name, value = msg.get("name"), msg.get("value")
                try:
                    self.session.check(name, value)
                except InputError as exc:
                    await self.send_error(str(exc), name)
                    continue
                self.pending[name] = float(value)
                self.seq = int(msg.get("seq", self.seq + 1))
                self.wake.set()
            elif kind == "reset":
                self.pending.clear()
                self.reset = True
                self.seq = int(msg.get("seq", self.seq + 1))
                self.wake.set()
            elif kind == "scenario":
                await self.change_scenario(msg)
            elif kind in ("save", "export"):
                await self.write(kind)
            else:
                await self.send_error(f"unknown message type {kind!r}")

    async def change_scenario(self, msg: dict) -> None:
        """Another scenario or plant: its arrays prepared (and the ghosts run) once."""
        s = self.session
        old = (s.scenario, s.plant)
        plant = msg.get("plant") or None
        try:
            s.set_scenario(msg.get("name") or s.scenario_key, plant, s.duration_s)
        except InputError as exc:
            await self.send_error(str(exc))
            return
        if (s.scenario, s.plant) != old:
            await self.ws.send_text(json.dumps({"type": "scenario",
                                                "scenario": s.scenario_key,
                                                "plant": s.plant, "axis": s.axis}))
        self.seq = int(msg.get("seq", self.seq + 1))
        self.wake.set()

    async def write(self, kind: str) -> None:
        try:
            if kind == "save":
                path = await asyncio.to_thread(self.session.save, self.files["gains"])
                await self.ws.send_text(json.dumps({"type": "saved", "path": str(path)}))
            else:
                result = await asyncio.to_thread(self.session.export, self.files["gains"],
                                                 self.files["params"])
                await self.ws.send_text(json.dumps({"type": "exported",
                                                    "path": str(result.path),
                                                    "gains": str(self.files["gains"])}))
        except (InputError, OSError) as exc:
            await self.send_error(str(exc))

    async def autotune(self, loop: str, budget, cancel: threading.Event) -> None:
        """Tune one loop in a thread, its progress sent as it goes; then run the result."""
        here = asyncio.get_running_loop()

        def progress(stage: str, generation: int, cost: float) -> None:
            if cancel.is_set():
                raise TuneCancelled
            text = json.dumps({"type": "progress", "loop": loop, "stage": stage,
                               "generation": generation, "budget": budget,
                               "cost": cost if np.isfinite(cost) else None})
            asyncio.run_coroutine_threadsafe(self.ws.send_text(text), here)

        try:
            if not isinstance(budget, int) or not 1 <= budget <= 50:
                raise InputError(f"{budget!r} is not a whole number of generations from 1 "
                                 "to 50", field="budget")
            result = await asyncio.to_thread(self.session.autotune, loop, budget=budget,
                                             progress=progress)
        except TuneCancelled:
            await self.ws.send_text(json.dumps({"type": "tuned", "loop": loop,
                                                "cancelled": True}))
        except InputError as exc:
            await self.send_error(str(exc))
            await self.ws.send_text(json.dumps({"type": "tuned", "loop": loop,
                                                "cancelled": True}))
        else:
            values = {c.name: self.session.values[c.name] for c in self.session.controls
                      if c.loop == loop}
            await self.ws.send_text(json.dumps({
                "type": "tuned", "loop": loop, "cancelled": False, "values": values,
                "seconds": result.seconds, "notes": list(result.notes)}))
            self.seq += 1
            self.wake.set()
        finally:
            self.tuning = None

    def frame(self, seq: int) -> bytes:
        return encode_run(self.session, self.session.run(), seq)

    async def work(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            if self.reset:
                self.reset = False
                self.session.reset()
            changes, self.pending = self.pending, {}
            for name, value in changes.items():
                self.session.check(name, value)
                self.session.values[name] = value
                c = self.session.control(name)
                self.session.gains[c.index] = c.scale * value
            seq = self.seq
            # in the event loop itself (one kernel run, a few ms): a thread's hand-offs cost
            # more than they save; changes arriving meanwhile wait in the socket and merge
            await self.ws.send_bytes(self.frame(seq))
            self.margins_wanted = (seq, self.session.gains.copy())
            self.margins_wake.set()

    async def margins_work(self) -> None:
        while True:
            await self.margins_wake.wait()
            self.margins_wake.clear()
            if self.margins_wanted is None:
                continue
            # the margins (about 50 ms: every loop over the robust set) wait until the
            # gains rest for MARGINS_DEBOUNCE_S, so they never hold up the runs of a slider
            # being dragged; only the newest gains' are computed and sent
            seq, gains = self.margins_wanted
            await asyncio.sleep(MARGINS_DEBOUNCE_S)
            if self.margins_wanted[0] != seq:
                self.margins_wake.set()
                continue
            margins = await asyncio.to_thread(self.session.margins, gains)
            if self.margins_wanted[0] == seq:
                await self.ws.send_text(_margins_message(margins, seq))
            else:
                self.margins_wake.set()  # newer gains came meanwhile: theirs instead


def init_message(session: Session, files: dict) -> dict:
    """What the page needs to draw its controls: the gains with their ranges by loop."""
    return {"type": "init", "vehicle": session.vehicle.name, "structure": session.structure,
            "scenario": session.scenario_key, "plant": session.plant, "axis": session.axis,
            "controls": [c.to_dict() for c in session.controls],
            "idle_duty": session.idle_duty, "full_duty": 1.0, "colours": CSS_COLOURS,
            "files": {k: str(v) for k, v in files.items()},
            "can_export": session.structure != "cascade", "compare": session.compare_name,
            "scenarios": session.scenarios(), "stand": session.vehicle.spec.stand is not None,
            "required": {"gain_margin_db": REQUIRED_GM_DB, "phase_margin_deg": REQUIRED_PM_DEG}}


def create_app(session: Session, *, gains_out: str | Path = "gains.yaml",
               params_out: str | Path | None = None) -> Starlette:
    """The ASGI app of one session: the page at ``/``, its files at ``/static``, the
    WebSocket at ``/ws``. Save writes `gains_out`; export writes it and `params_out`
    (default: beside it, ``.params`` for PX4, ``.param`` for ArduPilot)."""
    gains_out = Path(gains_out)
    if params_out is None:
        params_out = gains_out.with_suffix(".params" if session.structure == "px4" else ".param")
    files = {"gains": gains_out, "params": Path(params_out)}
    lock = asyncio.Lock()

    async def page(request):
        return FileResponse(STATIC / "index.html")

    async def socket(ws: WebSocket) -> None:
        await ws.accept()
        async with lock:  # one page drives the session at a time
            conn = _Connection(ws, session, files)
            await ws.send_text(json.dumps(init_message(session, files)))
            await ws.send_bytes(encode_run(session, session.run(), 0))
            await ws.send_text(_margins_message(await asyncio.to_thread(session.margins), 0))
            conn.tasks += [asyncio.create_task(conn.work()),
                           asyncio.create_task(conn.margins_work())]
            try:
                await conn.receive()
            except WebSocketDisconnect:
                pass
            finally:
                if conn.tuning is not None:
                    conn.tuning.set()  # the page is gone: stop its auto-tune
                for w in conn.tasks:
                    w.cancel()

    async def no_icon(request):
        return Response(status_code=204)

    return Starlette(routes=[Route("/", page), Route("/favicon.ico", no_icon),
                             WebSocketRoute("/ws", socket),
                             # the page's own files, then the chart code it shares with
                             # the report (charts.js, uPlot)
                             Mount("/static", StaticFiles(directory=STATIC, packages=[
                                 ("rotortune.report", CHART_ASSETS.name)]), name="static")])


def serve(session: Session, *, port: int = 8765, host: str = "127.0.0.1",
          open_browser: bool = True, **files) -> None:
    """Serve the page until interrupted (uvicorn), opening it in the default browser."""
    import webbrowser

    import uvicorn

    url = f"http://{host}:{port}/"
    if open_browser:
        threading.Timer(1.0, webbrowser.open, (url,)).start()
    uvicorn.run(create_app(session, **files), host=host, port=port, log_level="warning",
                ws_ping_interval=None, ws_per_message_deflate=False)


class BackgroundServer:
    """The page served from a thread of this process (tests, benchmarks, a notebook):
    ``with BackgroundServer(session) as url: ...``; port 0 picks a free one."""

    def __init__(self, session: Session, *, port: int = 0, **files) -> None:
        import socket

        import uvicorn

        self._sock = socket.socket()
        self._sock.bind(("127.0.0.1", port))
        self.url = f"http://127.0.0.1:{self._sock.getsockname()[1]}/"
        config = uvicorn.Config(create_app(session, **files), log_level="warning",
                                ws_ping_interval=None, ws_per_message_deflate=False)
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    def __enter__(self) -> str:
        import time

        thread = self._thread = threading.Thread(target=self._server.run,
                                                 kwargs={"sockets": [self._sock]}, daemon=True)
        thread.start()
        deadline = time.monotonic() + 30
        while not self._server.started:
            if time.monotonic() > deadline or not thread.is_alive():
                raise RuntimeError("the ui server did not start")
            time.sleep(0.02)
        return self.url

    def __exit__(self, *exc) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)
        self._sock.close()
