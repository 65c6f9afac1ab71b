"""Atomic file output: a file is either written whole or not at all.

Outputs go to a temporary file in the target folder and are renamed over the target only
once complete, so an interrupted or failing command leaves no half-written file behind.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> with tempfile.TemporaryDirectory() as tmp:
...     target = write_text_atomic(Path(tmp) / "out" / "gains.txt", "P 0.15\\n")
...     try:
...         with atomic_path(target) as part:
...             _ = part.write_text("half a file")
...             raise RuntimeError("interrupted")
...     except RuntimeError:
...         pass
...     print(repr(target.read_text()), sorted(p.name for p in target.parent.iterdir()))
'P 0.15\\n' ['gains.txt']
"""
from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it onto `target` on success.

    On any exception the temporary file is removed and `target` is left untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = None
    try:  # from the temporary file's creation on: a Ctrl-C at any point removes it
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
        tmp_path = Path(tmp)
        os.close(fd)
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp_path, target)
    except BaseException:
        if tmp_path is not None:
            tmp_path.unlink(missing_ok=True)
        raise


def write_text_atomic(target: str | Path, text: str) -> Path:
    """Write `text` (UTF-8) to `target` atomically and return the target path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def umask() -> int:
    """The process's file-creation mask (read without changing it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask
