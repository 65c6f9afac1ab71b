"""How a pipeline says what it is doing: a ``progress(step, total, message)`` callback.

The library never prints; the command line passes a callback that writes to stderr.
"""
from __future__ import annotations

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


__all__ = ["Progress", "quiet", "recorder"]
