"""Docs pages as bash scripts: their sh and python blocks, top to bottom, in one shell.

Shared by the tests that run the tutorial, the README's commands and the command-line page.
A block whose fence follows a line ``<!-- not run by the test: REASON -->`` is left out.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOT_RUN = "<!-- not run by the test"
_BLOCK = re.compile(r"(<!--[^\n]*-->\n)?```(sh|python)\n(.*?)```", re.S)


def section(text: str, heading: str) -> str:
    """The part of a Markdown page under `heading` (a whole ``## ...`` line), up to the next
    heading of the same or a higher level."""
    level = len(heading) - len(heading.lstrip("#"))
    start = text.index(f"\n{heading}\n") + 1
    m = re.compile(rf"^#{{1,{level}}} ", re.M).search(text, start + len(heading))
    return text[start:m.start() if m else len(text)]


def fences(text: str) -> int:
    """How many fenced blocks `text` has, of any language."""
    return text.count("```") // 2


def not_run(text: str) -> int:
    """How many blocks of `text` are marked as not run by the test."""
    return len(re.findall(rf"^{re.escape(NOT_RUN)}[^\n]*-->\n```", text, re.M))


def script(text: str, label: str = "block") -> tuple[str, int]:
    """The page's sh and python blocks as one bash script (python blocks through the
    ``python`` on PATH, fed by a heredoc), and the number of blocks in it; each block first
    writes ``--- LABEL N`` to stderr, so a failure says which block it was in."""
    parts, n = ["set -euo pipefail"], 0
    for m in _BLOCK.finditer(text):
        if m.group(1) and m.group(1).startswith(NOT_RUN):
            continue
        n += 1
        parts.append(f"echo '--- {label} {n}' >&2")
        if m.group(2) == "sh":
            parts.append(m.group(3))
        else:
            parts.append(f"python - <<'PYTHON'\n{m.group(3)}PYTHON")
    return "\n".join(parts) + "\n", n


def run_script(text: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """Run a script of `script` with bash in `cwd`, this interpreter's ``rotortune`` and
    ``python`` first on PATH and a non-interactive figure backend."""
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg")
    return subprocess.run(["bash", "-c", text], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)
