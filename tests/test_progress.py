"""Long work talks: timestamped progress lines with a heartbeat when stderr is a log, and the
demo's every step and tuning stage shown (issue "a first run that is fast and talks")."""
from __future__ import annotations

import re
import threading
import time

import pytest

from rotortune.pipeline.progress import LineProgress, recorder, tuning_progress

STAMP = re.compile(r"^\[ *(\d+\.\d) s\] (.*)$")


def test_lines_throttle_repeats_within_a_topic_but_not_new_topics():
    lines, now = [], [0.0]
    p = LineProgress(lines.append, every_s=10.0, clock=lambda: now[0])
    for k in range(1, 40):  # one generation a second for 39 s, one stage
        now[0] = float(k)
        p(6, 10, f"roll.rate: generation {k}, best cost 0.5")
    assert len(lines) == 4  # at 1, 11, 21, 31 s
    now[0] = 39.5
    p(6, 10, "roll.angle: generation 1, best cost 0.1")  # a new stage: at once
    now[0] = 39.6
    p(7, 10, "verifying")  # a new step: at once
    assert [STAMP.match(x).group(1) for x in lines] == ["1.0", "11.0", "21.0", "31.0",
                                                         "39.5", "39.6"]
    assert lines[-1].endswith("[7/10] verifying\n")


def test_the_heartbeat_repeats_a_silent_step():
    lines: list[str] = []
    written = threading.Event()

    def write(line):
        lines.append(line)
        if "still:" in line:
            written.set()

    with LineProgress(write, heartbeat_s=0.05) as p:
        p(7, 10, "calibrating")
        assert written.wait(5.0), "no heartbeat within 5 s"
    assert STAMP.match(lines[-1]).group(2) == "still: [7/10] calibrating"
    n = len(lines)
    time.sleep(0.2)
    assert len(lines) == n  # stopped with the context


def test_no_heartbeat_while_lines_come():
    lines: list[str] = []
    with LineProgress(lines.append, every_s=0.0, heartbeat_s=0.3) as p:
        for k in range(20):
            p(1, 1, f"generation {k}")
            time.sleep(0.02)
    assert not any("still:" in x for x in lines) and len(lines) == 20


def test_tuning_progress_names_stage_generation_and_cost():
    seen, progress = recorder()
    tuning_progress(progress, 8, 10)("merged", 2, 1.40625)
    assert seen == [(8, 10, "merged: generation 2, best cost 1.406")]


@pytest.mark.slow
def test_the_demo_in_a_log_shows_every_step_and_tuning_stage_with_times(demo_run):
    # the CLI's stderr is not a terminal here: the lines a log or CI would show
    stamped = [m for line in demo_run.stderr.splitlines() if (m := STAMP.match(line))]
    times = [float(m.group(1)) for m in stamped]
    assert times == sorted(times) and len(stamped) >= 10
    text = "\n".join(m.group(2) for m in stamped)
    for step in range(1, 11):
        assert f"[{step}/10] " in text, step
    for stage in ("roll.rate", "pitch.angle", "yaw.rate", "vertical.altitude", "merged"):
        assert f"[6/10] {stage}: generation 1, best cost" in text, stage
    assert "[8/10] merged: generation 1" in text  # the re-tune talks too
