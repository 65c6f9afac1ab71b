"""The live page's protocol at the ASGI level: a change returns the run a direct `simulate`
of the same gains gives (bit for bit), a value outside the documented range is refused with
a message, reset, save and export write files that load back."""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the ui extra (pip install rotortune[ui]) is absent")
pytest.importorskip("httpx2", reason="starlette's TestClient needs httpx2 (the test extra)")

from starlette.testclient import TestClient  # noqa: E402

from rotortune.control.gains import load_gains  # noqa: E402
from rotortune.firmware.files import read_params  # noqa: E402
from rotortune.sim.run import simulate  # noqa: E402
from rotortune.sim.signals import load_scenario  # noqa: E402
from rotortune.ui.server import create_app, decode_run  # noqa: E402
from rotortune.ui.session import Session  # noqa: E402


@pytest.fixture(scope="module")
def session():
    return Session("kruk", structure="px4", scenario="roll-step", duration_s=2.0)


def _opened(ws):
    init = json.loads(ws.receive_text())
    header, arrays = decode_run(ws.receive_bytes())
    margins = json.loads(ws.receive_text())
    return init, header, arrays, margins


def _next_run(ws, seq=1):
    """The run frame of change `seq` (earlier ones may be merged into it or answered
    first), and the margins that follow it."""
    run = None
    while True:
        msg = ws.receive()
        if msg.get("bytes") is not None:
            run = decode_run(msg["bytes"])
            continue
        text = json.loads(msg["text"])
        assert text["type"] != "error", text
        if run is not None and run[0]["seq"] == seq and text["seq"] == seq:
            return run, text


def _until(ws, kind):
    """The next text message of type `kind` (runs and margins of earlier changes skipped)."""
    while True:
        msg = ws.receive()
        if msg.get("text") is not None and json.loads(msg["text"])["type"] == kind:
            return json.loads(msg["text"])


def test_change_matches_a_direct_simulate_bit_for_bit(session, tmp_path):
    app = create_app(session, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        init, header, arrays, margins = _opened(ws)
        names = [c["name"] for c in init["controls"]]
        assert "MC_ROLLRATE_P" in names and "MPC_Z_VEL_P_ACC" in names
        rp = next(c for c in init["controls"] if c["name"] == "MC_ROLLRATE_P")
        assert (rp["minimum"], rp["maximum"]) == (0.01, 0.5)  # PX4's documented range
        start_pm = margins["loops"]["roll"]["inner"]["phase_margin_deg"]
        ws.send_text(json.dumps({"type": "set", "name": "MC_ROLLRATE_P", "value": 0.3,
                                 "seq": 1}))
        (header, arrays), margins = _next_run(ws)
        assert header["seq"] == 1 and margins["seq"] == 1
        assert header["values"]["MC_ROLLRATE_P"] == 0.3
        ctl = session.controller()
        assert ctl.params["MC_ROLLRATE_P"] == 0.3
        direct = simulate(session.vehicle, "roll-step", ctl, duration_s=2.0)
        ref, y = direct.response("roll")
        assert np.array_equal(arrays["time"], direct.time)
        assert np.array_equal(arrays["setpoint"], ref)
        assert np.array_equal(arrays["response"], y)
        assert np.array_equal(arrays["sq_error"], (ref - y) ** 2)
        for m in range(direct.duty.shape[1]):
            assert np.array_equal(arrays[f"duty{m}"], direct.duty[:, m])
        # the ghost is the starting gains' run, unchanged by the change
        ghost = simulate(session.vehicle, "roll-step", session.start_controller,
                         duration_s=2.0).response("roll")[1]
        assert np.array_equal(arrays["ghost_response"], ghost)
        assert not np.array_equal(arrays["response"], ghost)
        # twice the rate P: the inner loop's phase margin moves
        assert margins["loops"]["roll"]["inner"]["phase_margin_deg"] != pytest.approx(start_pm)


def test_out_of_range_refused_with_a_message(session, tmp_path):
    app = create_app(session, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        _opened(ws)
        before = dict(session.values)
        ws.send_text(json.dumps({"type": "set", "name": "MC_ROLLRATE_P", "value": 0.9,
                                 "seq": 1}))
        err = json.loads(ws.receive_text())
        assert err["type"] == "error" and err["name"] == "MC_ROLLRATE_P"
        assert "0.01 .. 0.5" in err["message"] and "0.9" in err["message"]
        assert err["value"] == before["MC_ROLLRATE_P"]
        ws.send_text(json.dumps({"type": "set", "name": "MC_NOPE_P", "value": 1, "seq": 2}))
        assert "not a gain" in json.loads(ws.receive_text())["message"]
        assert session.values == before


def test_unstable_gain_reported_not_a_crash(tmp_path):
    s = Session("kruk", structure="px4", scenario="roll-step", duration_s=2.0)
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        _opened(ws)
        ws.send_text(json.dumps({"type": "set", "name": "MC_ROLL_P", "value": 12.0,
                                 "seq": 1}))
        ws.send_text(json.dumps({"type": "set", "name": "MC_ROLLRATE_P", "value": 0.01,
                                 "seq": 2}))
        (header, arrays), margins = _next_run(ws, seq=2)
        direct = simulate(s.vehicle, "roll-step", s.controller(), duration_s=2.0)
        assert header["stable"] == direct.stable
        assert header["verdict"]["status"] == direct.verdict.status
        assert header["stable"] is False and header["verdict"]["status"] == "diverged"
        assert header["diverged_at_s"] == pytest.approx(direct.time[-1])
        assert len(arrays["response"]) == direct.steps < 2.0 * 400  # the run stopped there
        assert header["ise"] is None  # infinite: a diverged run costs infinity
        assert margins["loops"]["roll"]["outer"]["ok"] is False


def test_reset_save_and_export_write_files_that_load_back(tmp_path):
    s = Session("kruk", structure="px4", scenario="roll-step", duration_s=1.0)
    gains, params = tmp_path / "kruk-gains.yaml", tmp_path / "kruk.params"
    app = create_app(s, gains_out=gains, params_out=params)
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        _opened(ws)
        ws.send_text(json.dumps({"type": "set", "name": "MC_PITCHRATE_I", "value": 0.31,
                                 "seq": 1}))
        _next_run(ws)
        ws.send_text(json.dumps({"type": "save"}))
        saved = json.loads(ws.receive_text())
        assert saved == {"type": "saved", "path": str(gains)}
        assert load_gains(gains).params["MC_PITCHRATE_I"] == 0.31
        ws.send_text(json.dumps({"type": "export"}))
        exported = json.loads(ws.receive_text())
        assert exported["type"] == "exported" and exported["path"] == str(params)
        firmware, values = read_params(params)
        assert firmware == "px4" and values["MC_PITCHRATE_I"] == pytest.approx(0.31, abs=1e-6)
        ws.send_text(json.dumps({"type": "reset", "seq": 2}))
        (header, _), _ = _next_run(ws, seq=2)
        assert header["values"]["MC_PITCHRATE_I"] == s.control("MC_PITCHRATE_I").start


def test_cascade_names_and_no_export(tmp_path):
    s = Session("kruk", structure="cascade", scenario="climb-step", duration_s=1.0)
    assert s.plant == "vertical" and s.axis == "vertical"
    assert "vertical.velocity.p" in s.values and "roll.angle.p" in s.values
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        init, *_ = _opened(ws)
        assert init["can_export"] is False
        ws.send_text(json.dumps({"type": "export"}))
        assert "no firmware parameter file" in json.loads(ws.receive_text())["message"]


@pytest.mark.slow
def test_autotune_one_loop_with_progress_then_cancel(tmp_path):
    s = Session("kruk", structure="px4", scenario="roll-step", duration_s=2.0)
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    start = dict(s.values)
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        _opened(ws)
        ws.send_text(json.dumps({"type": "autotune", "loop": "roll", "budget": 1}))
        ws.send_text(json.dumps({"type": "set", "name": "MC_ROLLRATE_P", "value": 0.2,
                                 "seq": 1}))
        progress, refused = [], None
        while True:
            msg = json.loads(ws.receive_text())
            if msg["type"] == "error":
                refused = msg["message"]
            elif msg["type"] == "progress":
                progress.append((msg["stage"], msg["generation"]))
            elif msg["type"] == "tuned":
                break
        assert "auto-tune is running" in refused  # no change while it runs
        assert ("roll.rate", 1) in progress and ("roll.angle", 1) in progress
        assert msg["cancelled"] is False and msg["values"]["MC_ROLLRATE_P"] != 0.2
        assert {k: v for k, v in s.values.items() if "ROLL" not in k} == \
            {k: v for k, v in start.items() if "ROLL" not in k}  # other loops untouched
        assert s.values["MC_ROLL_P"] != start["MC_ROLL_P"]
        (header, arrays), _ = _next_run(ws, seq=1)  # the tuned gains' run follows
        assert header["values"] == s.values
        direct = simulate(s.vehicle, "roll-step", s.controller(), duration_s=2.0)
        assert np.array_equal(arrays["response"], direct.response("roll")[1])
        # a second one, cancelled at once: the gains stay
        tuned = dict(s.values)
        ws.send_text(json.dumps({"type": "autotune", "loop": "pitch", "budget": 5}))
        ws.send_text(json.dumps({"type": "cancel"}))
        while (msg := json.loads(ws.receive_text()))["type"] != "tuned":
            pass
        assert msg["cancelled"] is True and s.values == tuned


def test_compared_gains_drawn_as_a_second_ghost(tmp_path):
    other = Session("kruk", structure="px4", duration_s=1.0)
    other.set("MC_ROLLRATE_P", 0.3)
    other.save(tmp_path / "other.yaml")
    s = Session("kruk", structure="px4", duration_s=1.0, compare=tmp_path / "other.yaml")
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        init, header, arrays, _ = _opened(ws)
        assert init["compare"] == str(tmp_path / "other.yaml")
        direct = simulate(s.vehicle, "roll-step", tmp_path / "other.yaml", duration_s=1.0)
        assert np.array_equal(arrays["compare_response"], direct.response("roll")[1])
        assert not np.array_equal(arrays["compare_response"], arrays["ghost_response"])


def test_another_scenario_and_plant(tmp_path):
    s = Session("kruk", structure="px4", duration_s=1.0)
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        _opened(ws)
        ws.send_text(json.dumps({"type": "scenario", "name": "climb-step", "seq": 1}))
        changed = json.loads(ws.receive_text())
        assert changed == {"type": "scenario", "scenario": "climb-step", "plant": "vertical",
                           "axis": "vertical"}
        (header, arrays), _ = _next_run(ws, seq=1)
        direct = simulate(s.vehicle, "climb-step", s.controller(), duration_s=1.0)
        assert header["axis"] == "vertical"
        assert np.array_equal(arrays["response"], direct.response("vertical")[1])
        ws.send_text(json.dumps({"type": "scenario", "name": "pitch-doublet", "plant": "stand",
                                 "seq": 2}))  # Kruk's stand turns about pitch
        assert _until(ws, "scenario")["plant"] == "stand-pitch"
        (header, arrays), _ = _next_run(ws, seq=2)
        direct = simulate(s.vehicle, "pitch-doublet", s.controller(), plant="stand",
                          duration_s=1.0)
        assert np.array_equal(arrays["response"], direct.response("pitch")[1])
        ws.send_text(json.dumps({"type": "scenario", "name": "roll-step",
                                 "plant": "stand", "seq": 3}))
        err = _until(ws, "error")
        assert "stand turns about pitch" in err["message"]
        assert s.plant == "stand-pitch"


def _scenario_file(path, name, amplitude_deg):
    path.write_text(f"name: {name}\nduration_s: 4.0\nplant: axis\naxis: pitch\nsignals:\n"
                    f"  pitch: {{type: doublet, t0_s: 0.5, amplitude_deg: {amplitude_deg}, "
                    "width_s: 0.5}\n")
    return path


def test_a_scenario_file_is_listed_and_chosen_again(tmp_path):
    mine = _scenario_file(tmp_path / "mine.yaml", "my-pitch", 5)
    # a file named as a builtin is listed by its path, the builtin stays the builtin's
    clash = _scenario_file(tmp_path / "clash.yaml", "roll-step", 3)
    s = Session("kruk", structure="px4", scenario=mine, duration_s=1.0)
    app = create_app(s, gains_out=tmp_path / "g.yaml")
    with TestClient(app) as client, client.websocket_connect("/ws") as ws:
        init, header, arrays, _ = _opened(ws)
        assert init["scenario"] == "my-pitch" and "my-pitch" in init["scenarios"]
        assert set(init["scenarios"]) >= {"roll-step", "pitch-doublet", "full-manoeuvre"}
        own = simulate(s.vehicle, mine, s.controller(), duration_s=1.0).response("pitch")[1]
        assert np.array_equal(arrays["response"], own)
        ws.send_text(json.dumps({"type": "scenario", "name": "roll-step", "seq": 1}))
        assert _until(ws, "scenario")["scenario"] == "roll-step"
        (header, arrays), _ = _next_run(ws, seq=1)
        assert header["axis"] == "roll"
        ws.send_text(json.dumps({"type": "scenario", "name": "my-pitch", "seq": 2}))
        assert _until(ws, "scenario")["scenario"] == "my-pitch"  # and back
        (header, arrays), _ = _next_run(ws, seq=2)
        assert header["axis"] == "pitch" and np.array_equal(arrays["response"], own)
    s.set_scenario(clash)
    assert s.scenario_key == str(clash) and s.scenarios().count("roll-step") == 1
    assert s.scenarios()[-2:] == ["my-pitch", str(clash)]
    s.set_scenario("roll-step")  # the builtin, not the file of that name
    assert s.scenario.signals != load_scenario(clash).signals
    s.set_scenario(str(clash))
    assert s.scenario.signals == load_scenario(clash).signals
