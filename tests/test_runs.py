"""Run manifests: what made an output, stale inputs, reuse of completed steps, and Ctrl-C."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from rotortune.core.files import write_text_atomic
from rotortune.core.runs import MANIFEST, Run, find_runs, read_manifest, sha256, stale_inputs


def _make(tmp_path, text="a,b\n1,2\n"):
    src = tmp_path / "in.csv"
    src.write_text(text)
    out = tmp_path / "out"
    with Run(out, "example", {"n": 3, "path": src}, [src]) as run:
        write_text_atomic(out / "x.txt", "x\n")
        run.step("one", [src], [out / "x.txt"], {"value": 1.5, "bad": float("nan")})
        run.finish({"total": 2})
    return src, out


def test_manifest_records_inputs_outputs_and_status(tmp_path):
    src, out = _make(tmp_path)
    m = read_manifest(out)
    assert m["status"] == "complete" and m["command"] == "example"
    assert m["arguments"] == {"n": 3, "path": str(src)}
    assert m["inputs"] == [{"path": str(src.resolve()), "sha256": sha256(src)}]
    assert [o["path"] for o in m["outputs"]] == ["x.txt"] and m["outputs"][0]["bytes"] == 2
    assert m["steps"]["one"]["summary"] == {"value": 1.5, "bad": None}
    assert m["summary"] == {"total": 2} and m["ended_utc"] >= m["started_utc"]
    assert find_runs(tmp_path) == [(out, m)]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "x.txt"]  # no temporaries


def test_stale_input_and_step_reuse(tmp_path):
    src, out = _make(tmp_path)
    assert stale_inputs(read_manifest(out)) == []
    again = Run(out, "example", {}, [src])
    assert again.step_done("one", [src])["summary"]["value"] == 1.5
    assert again.step_done("two", [src]) is None
    assert Run(out, "other", {}).step_done("one", [src]) is None  # another command
    (out / "x.txt").write_text("changed\n")  # an output edited since
    assert Run(out, "example", {}).step_done("one", [src]) is None
    src.write_text("a,b\n1,3\n")
    assert stale_inputs(read_manifest(out)) == [str(src.resolve())]
    assert Run(out, "example", {}).step_done("one", [src]) is None


def test_failure_is_recorded_and_nothing_is_written_before_the_first_step(tmp_path):
    with pytest.raises(ValueError):
        with Run(tmp_path / "never", "example"):
            raise ValueError("bad input")
    assert not (tmp_path / "never").exists()
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with Run(out, "example") as run:
            write_text_atomic(out / "x.txt", "x\n")
            run.step("one", outputs=[out / "x.txt"])
            raise KeyboardInterrupt
    assert read_manifest(out)["status"] == "interrupted"


def _whole(path):
    """A file rotortune writes is whole: JSON parses, PNG has its end chunk."""
    if path.suffix == ".json":
        json.loads(path.read_text())
    elif path.suffix == ".png":
        assert path.read_bytes().endswith(b"IEND\xaeB`\x82"), path


# `python -m rotortune.cli` with Ctrl-C delivered as at a terminal: a suite started in the
# background by a non-interactive shell (`make test &`) inherits SIGINT ignored, and Python then
# leaves it ignored in the child (rightly: so does the CLI for such a user)
_AS_AT_A_TERMINAL = ("import runpy, signal, sys; "
                     "signal.signal(signal.SIGINT, signal.default_int_handler); "
                     "sys.argv[0] = 'rotortune'; "
                     "runpy.run_module('rotortune.cli', run_name='__main__', alter_sys=True)")


@pytest.mark.slow
def test_ctrl_c_leaves_no_half_written_output_and_a_rerun_completes(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-c", _AS_AT_A_TERMINAL, "demo", "--vehicle", "falcon-v5",
           "--budget", "0", "--out", str(out), "--json"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        m = read_manifest(out)
        if m is not None and m["steps"]:  # the first step is done: interrupt the next ones
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the demo finished before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr.decode()
    assert b"no output was left half-written" in stderr and b"Traceback" not in stderr
    files = [p for p in out.rglob("*") if p.is_file()]
    assert not [p for p in files if p.name.endswith(".part") or p.name.startswith(".")]
    for p in files:
        _whole(p)
    m = read_manifest(out)
    assert m["status"] == "interrupted" and not (out / "demo.json").exists()
    done = subprocess.run(cmd, capture_output=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr.decode()
    assert b"unchanged since the last run" in done.stderr  # the fit was reused
    m = read_manifest(out)
    assert m["status"] == "complete" and "tune" in m["steps"]
    assert json.loads(done.stdout)["full_manoeuvre_ise"]["stable"] == [True, True]
    for rec in m["outputs"]:
        assert sha256(out / rec["path"]) == rec["sha256"], rec["path"]
