"""How a pipeline says what it is doing: a ``progress(step, total, message)`` callback.

The library never prints; the command line passes a callback: a bar on a terminal, or
`LineProgress` (timestamped lines, for logs and CI) when stderr is not one.
"""
from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

#: ``progress(step, total, message)``: step `step` of `total` starts (or reports again)
Progress = Callable[[int, int, str], None]


def quiet(step: int, total: int, message: str) -> None:
    """The callback used when none is given: says nothing."""


def recorder() -> tuple[list, Progress]:
    """A list and a callback that appends each ``(step, total, message)`` to it.

    Examples
    --------
    >>> seen, progress = recorder()
    >>> progress(1, 2, "reading")
    >>> seen
    [(1, 2, 'reading')]
    """
    seen: list = []
    return seen, lambda step, total, message: seen.append((step, total, message))


def tuning_progress(progress: Progress, step: int,
                    total: int) -> Callable[[str, int, float | None], None]:
    """The tuner's ``(stage, generation, best cost)`` callback as step `step` of `total`.

    Examples
    --------
    >>> seen, progress = recorder()
    >>> tuning_progress(progress, 6, 10)("roll rate", 3, 0.01234567)
    >>> tuning_progress(progress, 6, 10)("roll rate", 4, float("inf"))
    >>> tuning_progress(progress, 6, 10)("roll rate", 5, None)
    >>> [m for _, _, m in seen]
    ['roll rate: generation 3, best cost 0.01235', 'roll rate: generation 4, best cost unstable',
     'roll rate: generation 5, best cost unstable']
    """
    def report(stage: str, generation: int, cost: float | None) -> None:
        best = f"{cost:.4g}" if cost is not None and math.isfinite(cost) else "unstable"
        progress(step, total, f"{stage}: generation {generation}, best cost {best}")

    return report


class LineProgress:
    """Progress as lines, each with the time since the start: for a log or CI, where a
    spinner shows nothing.

    A line is written when a step starts (``[step/total]`` before the message; a message with
    total 0 is written as it is), when a step's topic (its message up to the first
    ``:``, e.g. a tuning stage) changes, and otherwise at most every `every_s` seconds. Used as
    a context manager it also keeps a heartbeat: when nothing was written for `heartbeat_s`
    the current message is repeated with ``still:``, so no step is silent for long.

    Parameters
    ----------
    write : callable
        Takes one line of text (with its newline), e.g. ``sys.stderr.write``.
    every_s, heartbeat_s : float
        Throttle of repeated messages within a topic, and the heartbeat's period (seconds).
    clock : callable
        Monotonic seconds (a fake one in tests).

    Examples
    --------
    >>> lines, now = [], [0.0]
    >>> p = LineProgress(lines.append, every_s=10.0, clock=lambda: now[0])
    >>> p(1, 2, "roll: generation 1")
    >>> now[0] = 4.0; p(1, 2, "roll: generation 2")     # same topic, too soon: not written
    >>> now[0] = 5.0; p(1, 2, "pitch: generation 1")    # a new topic
    >>> now[0] = 16.0; p(1, 2, "pitch: generation 5")   # 11 s after the last line
    >>> now[0] = 17.0; p(2, 2, "writing the report")    # a new step
    >>> print("".join(lines), end="")
    [    0.0 s] [1/2] roll: generation 1
    [    5.0 s] [1/2] pitch: generation 1
    [   16.0 s] [1/2] pitch: generation 5
    [   17.0 s] [2/2] writing the report
    """

    def __init__(self, write: Callable[[str], object], every_s: float = 10.0,
                 heartbeat_s: float = 30.0, clock: Callable[[], float] = time.monotonic):
        self._write, self.every_s, self.heartbeat_s, self._clock = (write, every_s,
                                                                    heartbeat_s, clock)
        self._start = self._last = clock()
        self._topic: tuple[int, str] | None = None
        self._current = ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._beat: threading.Thread | None = None

    def _line(self, now: float, text: str) -> None:
        self._write(f"[{now - self._start:7.1f} s] {text}\n")
        self._last = now

    def __call__(self, step: int, total: int, message: str) -> None:
        with self._lock:
            now = self._clock()
            topic = (step, message.partition(":")[0])
            self._current = f"[{step}/{total}] {message}" if total else message
            if topic != self._topic or now - self._last >= self.every_s:
                self._topic = topic
                self._line(now, self._current)

    def _heartbeat(self) -> None:
        while not self._stop.wait(min(self.heartbeat_s, 5.0)):
            with self._lock:
                now = self._clock()
                if self._current and now - self._last >= self.heartbeat_s:
                    self._line(now, f"still: {self._current}")

    def __enter__(self) -> LineProgress:
        self._beat = threading.Thread(target=self._heartbeat, daemon=True,
                                      name="rotortune-progress")
        self._beat.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._beat is not None:
            self._beat.join()


__all__ = ["LineProgress", "Progress", "quiet", "recorder", "tuning_progress"]
