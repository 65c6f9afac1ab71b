"""Fixtures shared by the whole suite: one demo run, made once per session.

The demo is the longest thing the suite runs, so the CLI, report and pipeline tests read the
same one; a test that changes the folder works on a ``shutil.copytree`` copy.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner


@dataclass
class DemoRun:
    """One ``rotortune demo --vehicle falcon-v5 --budget 1 --json`` run through the CLI.

    Attributes
    ----------
    folder : Path
        Its output folder (read it, do not change it).
    result : dict
        The JSON it printed.
    stderr : str
        Its progress lines.
    progress : list of (step, total, message)
        Every call `run_demo` made to the progress callback the CLI gave it.
    returned : DemoResult
        What `run_demo` returned to the CLI.
    """

    folder: Path
    result: dict
    stderr: str
    progress: list
    returned: object


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> DemoRun:
    """The session's demo run (see `DemoRun`); the CLI's call of `run_demo` is watched, so
    the pipeline's progress reports are checked on this same run."""
    import rotortune.cli as cli
    from rotortune.cli import app

    folder = tmp_path_factory.mktemp("demo") / "falcon-demo"
    calls, returned = [], []
    run_demo = cli.run_demo

    def watched(*args, progress=None, **kwargs):
        def record(step, total, message):
            calls.append((step, total, message))
            progress(step, total, message)

        returned.append(run_demo(*args, progress=record, **kwargs))
        return returned[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli, "run_demo", watched)  # the name the CLI calls
        r = CliRunner().invoke(app, ["demo", "--vehicle", "falcon-v5", "--budget", "1",
                                     "--out", str(folder), "--json"])
    assert r.exit_code == 0, r.output
    return DemoRun(folder, json.loads(r.stdout), r.stderr, calls, returned[0])
