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
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rotortune.core.errors import InputError


def _kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_file_target(target: str | Path) -> None:
    """Refuse a target that exists and is not a regular file (a directory, a device such as
    /dev/null, a FIFO, a socket): renaming over it would replace the node, not write to it.

    Raises
    ------
    InputError
        Naming the file and saying what it is.
    """
    try:
        mode = os.stat(target).st_mode  # follows links: a link to /dev/null is a device
    except FileNotFoundError:
        return
    except OSError:  # e.g. a dangling link loop or no permission: let the write report it
        return
    if not stat.S_ISREG(mode):
        raise InputError(f"is {_kind(mode)}, not a regular file: refusing to write over it",
                         file=target)


def check_folder_target(folder: str | Path) -> None:
    """Refuse an output folder that exists and is not a directory."""
    try:
        mode = os.stat(folder).st_mode
    except OSError:
        return
    if not stat.S_ISDIR(mode):
        what = "a regular file" if stat.S_ISREG(mode) else _kind(mode)
        raise InputError(f"is {what}, not a folder: refusing to write into it", file=folder)


@contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `target`; rename it onto `target` on success.

    On any exception the temporary file is removed and `target` is left untouched. A target
    that exists and is not a regular file is refused (`check_file_target`) before anything
    is written.
    """
    target = Path(target)
    check_file_target(target)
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


@contextmanager
def staged_folder(folder: str | Path) -> Iterator[Path]:
    """Yield a temporary sibling folder of `folder`; when the block succeeds move every file
    in it into `folder` (created if needed, files of the same name replaced), so a set of
    outputs appears together or not at all.

    On any exception (a full disk midway, Ctrl-C) the temporary folder is removed and
    `folder` is left as it was: absent, or the previous complete set untouched. Only the
    moves (renames on one file system, which need no space) happen in `folder`.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     out = Path(tmp) / "set"
    ...     try:
    ...         with staged_folder(out) as part:
    ...             _ = write_text_atomic(part / "a.txt", "a")
    ...             raise OSError(28, "No space left on device")
    ...     except OSError:
    ...         pass
    ...     print(out.exists(), os.listdir(tmp))
    ...     with staged_folder(out) as part:
    ...         _ = write_text_atomic(part / "a.txt", "a")
    ...     print(sorted(os.listdir(out)), os.listdir(tmp))
    False []
    ['a.txt'] ['set']
    """
    folder = Path(folder)
    check_folder_target(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    part = None
    try:
        part = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part",
                                     dir=folder.parent))
        yield part
        files = sorted(p for p in part.rglob("*") if not p.is_dir())
        for p in files:  # refuse before moving anything
            check_file_target(folder / p.relative_to(part))
        folder.mkdir(exist_ok=True)
        for p in files:
            dest = folder / p.relative_to(part)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(p, dest)
    finally:
        if part is not None:
            shutil.rmtree(part, ignore_errors=True)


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
