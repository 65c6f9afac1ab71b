"""Run manifests: every output folder says what made it, from which inputs, and whether it is
whole.

A command that writes an output folder leaves ``run.json`` there: the command, its arguments,
the rotortune version, every input file with its sha256, the outputs, summary numbers, start
and end time, and a status (``running`` while steps complete, ``complete`` when written last,
``interrupted`` or ``failed`` otherwise). Each write is atomic. On a rerun into the same
folder a step whose inputs and outputs are unchanged can be skipped (`Run.step_done`), and
`stale_inputs` tells whether an output was made from files that have changed since.
"""
from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from rotortune._version import __version__
from rotortune.core.files import write_text_atomic

MANIFEST = "run.json"
SCHEMA = 1


def sha256(path: str | Path) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def read_manifest(folder: str | Path) -> dict | None:
    """The ``run.json`` of `folder`, or None when there is none (or it is not readable)."""
    path = Path(folder) / MANIFEST
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("schema") == SCHEMA else None


def stale_inputs(manifest: dict) -> list[str]:
    """Inputs of a manifest that are missing or whose sha256 differs from the recorded one."""
    stale = []
    for rec in manifest.get("inputs", []):
        p = Path(rec["path"])
        if not p.is_file() or sha256(p) != rec["sha256"]:
            stale.append(rec["path"])
    return stale


def find_runs(root: str | Path) -> list[tuple[Path, dict]]:
    """Every folder under `root` (itself included) holding a readable ``run.json``, sorted."""
    root = Path(root)
    found = []
    for path in sorted(root.rglob(MANIFEST)):
        doc = read_manifest(path.parent)
        if doc is not None:
            found.append((path.parent, doc))
    return found


def vehicle_inputs(vehicle) -> list[Path]:
    """A loaded `Vehicle`'s files: the vehicle file and each distinct unit model file."""
    paths = [Path(vehicle.path)]
    for u in vehicle.units:
        p = Path(vehicle.path).parent / u.spec.model
        if p not in paths:
            paths.append(p)
    return paths


class Run:
    """The manifest of one command writing into `folder`.

    Use as a context manager: leaving with an exception records ``interrupted`` (Ctrl-C) or
    ``failed`` if anything was written, with ``error`` the reason (exception type and
    message, e.g. ``OSError: [Errno 28] No space left on device``), and re-raises;
    `finish` writes the complete manifest.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> with Run(folder, "example", {"n": 1}) as run:
    ...     _ = write_text_atomic(folder / "a.txt", "hello\\n")
    ...     run.step("write", outputs=[folder / "a.txt"])
    ...     _ = run.finish({"answer": 42})
    >>> read_manifest(folder)["status"], read_manifest(folder)["outputs"][0]["path"]
    ('complete', 'a.txt')
    """

    def __init__(self, folder: str | Path, command: str, arguments: dict | None = None,
                 inputs: Iterable[str | Path] = ()):
        self.folder = Path(folder)
        self.previous = read_manifest(self.folder)
        self.doc = {"schema": SCHEMA, "command": command,
                    "arguments": _plain(arguments or {}), "rotortune": __version__,
                    "started_utc": _now(), "ended_utc": None, "status": "running",
                    "inputs": [], "outputs": [], "steps": {}, "summary": None}
        for p in inputs:
            self.add_input(p)

    # ------------------------------------------------------------------ recording
    def add_input(self, path: str | Path) -> None:
        """Record an input file (absolute path and sha256); repeated paths count once."""
        p = str(Path(path).resolve())
        if all(r["path"] != p for r in self.doc["inputs"]):
            self.doc["inputs"].append({"path": p, "sha256": sha256(p)})

    def add_output(self, path: str | Path) -> None:
        """Record an output file, by its path relative to the folder, with its sha256."""
        rec = self._file(path)
        self.doc["outputs"] = [r for r in self.doc["outputs"] if r["path"] != rec["path"]]
        self.doc["outputs"].append(rec)

    def step(self, name: str, inputs: Iterable[str | Path] = (),
             outputs: Iterable[str | Path] = (), summary: dict | None = None) -> None:
        """Record a completed step (its inputs, outputs and summary) and save the manifest,
        so a rerun after an interruption can skip it."""
        inputs, outputs = list(inputs), list(outputs)
        for p in inputs:
            self.add_input(p)
        for p in outputs:
            self.add_output(p)
        self.doc["steps"][name] = {
            "inputs": [{"path": str(Path(p).resolve()), "sha256": sha256(p)} for p in inputs],
            "outputs": [self._file(p) for p in outputs], "summary": _plain(summary),
            "ended_utc": _now()}
        self._save()

    def step_done(self, name: str, inputs: Iterable[str | Path] = ()) -> dict | None:
        """The previous run's record of step `name` if it can be reused: same command, the
        step completed, its inputs are the same files with the same hashes as `inputs` now,
        and its outputs are still there unchanged. None otherwise (run the step)."""
        prev = self.previous
        if prev is None or prev.get("command") != self.doc["command"]:
            return None
        rec = prev.get("steps", {}).get(name)
        if rec is None:
            return None
        now = [{"path": str(Path(p).resolve()), "sha256": sha256(p)} for p in inputs]
        if now != rec["inputs"]:
            return None
        for out in rec["outputs"]:
            p = self.folder / out["path"]
            if not p.is_file() or sha256(p) != out["sha256"]:
                return None
        return rec

    def reuse(self, name: str, record: dict) -> None:
        """Carry a reused step's record (from `step_done`) into this run's manifest."""
        self.doc["steps"][name] = record
        for out in record["outputs"]:
            self.doc["outputs"] = [r for r in self.doc["outputs"] if r["path"] != out["path"]]
            self.doc["outputs"].append(out)

    def finish(self, summary: dict | None = None) -> Path:
        """Write the complete manifest (last, atomically) and return its path."""
        self.doc.update(status="complete", ended_utc=_now(), summary=_plain(summary))
        return self._save()

    # ------------------------------------------------------------------ internals
    def _file(self, path: str | Path) -> dict:
        p = Path(path)
        rel = os.path.relpath(p.resolve(), self.folder.resolve())
        return {"path": Path(rel).as_posix(), "sha256": sha256(p), "bytes": p.stat().st_size}

    def _save(self) -> Path:
        return write_text_atomic(self.folder / MANIFEST,
                                 json.dumps(self.doc, indent=1, allow_nan=False) + "\n")

    def __enter__(self) -> Run:
        return self

    def __exit__(self, kind, exc, tb) -> Literal[False]:
        if kind is not None and self.doc["status"] == "running" and (
                self.doc["steps"] or self.doc["outputs"]):
            status = "interrupted" if issubclass(kind, KeyboardInterrupt) else "failed"
            self.doc.update(status=status, ended_utc=_now(),
                            error=f"{kind.__name__}: {exc}" if str(exc) else kind.__name__)
            try:
                self._save()
            except BaseException:  # a second Ctrl-C while saving: the old manifest stays
                pass
        return False


def _plain(obj):
    """JSON-ready: paths to strings, non-finite floats to None, tuples to lists."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, float):
        return obj if obj == obj and abs(obj) != float("inf") else None
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        return _plain(obj.item())
    if hasattr(obj, "value") and isinstance(obj.value, str):  # enums
        return obj.value
    return obj
