"""Every failure path clean: non-regular targets refused, output sets whole or absent, a
failed write recorded with its reason, and a defaulted model path said."""
from __future__ import annotations

import errno
import os
import stat

import pytest

from rotortune.core.errors import InputError
from rotortune.core.files import atomic_path, staged_folder, write_text_atomic
from rotortune.core.runs import Run, read_manifest, sha256
from rotortune.pipeline.bench import fit_files
from rotortune.pipeline.reference import reference_folder, stand_log_path
from rotortune.pipeline.simulation import simulate_to_folder
from rotortune.pipeline.verification import verify_to_folder
from rotortune.sim.trajectory import Trajectory

BENCH = reference_folder("kruk") / "bench"
SIM = {"plant": "axis", "axis": "roll", "noise": False}


def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def _leftovers(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


# ---------------------------------------------------------------- cause 1: non-regular targets
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_atomic_write_refuses_a_fifo_and_leaves_it_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO") as info:
        write_text_atomic(fifo, "P 0.15\n")
    assert str(fifo) in str(info.value)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe"]  # no .part left


def test_atomic_write_refuses_a_directory_before_writing(tmp_path):
    target = tmp_path / "gains.yaml"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    with pytest.raises(InputError, match="is a directory") as info, atomic_path(target):
        pytest.fail("the block must not run for a directory target")
    assert str(target) in str(info.value)
    assert target.is_dir() and (target / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gains.yaml"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_an_output_folder_that_is_a_fifo_or_file_is_refused(tmp_path):
    fifo, plain = tmp_path / "pipe", tmp_path / "plain"
    os.mkfifo(fifo)
    plain.write_text("x")
    for target, what in ((fifo, "FIFO"), (plain, "regular file")):
        with pytest.raises(InputError, match=what):
            simulate_to_folder("kruk", "roll-step", out=target, **SIM)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and plain.read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", "plain"]


# ---------------------------------------------------------------- cause 2: whole sets or none
def test_staged_folder_moves_in_only_a_whole_set(tmp_path):
    out = tmp_path / "set"
    with pytest.raises(OSError), staged_folder(out) as part:
        write_text_atomic(part / "a.txt", "a")
        _enospc()
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with staged_folder(out) as part:
        write_text_atomic(part / "a.txt", "new")
    assert (out / "a.txt").read_text() == "new" and _leftovers(tmp_path) == []


def test_sim_full_disk_at_the_figure_leaves_no_folder(tmp_path, monkeypatch):
    out = tmp_path / "sim"
    monkeypatch.setattr(Trajectory, "plot", _enospc)
    with pytest.raises(OSError, match="No space left"):
        simulate_to_folder("kruk", "roll-step", out=out, **SIM)
    assert not out.exists()  # no trajectory.csv without its figure
    assert list(tmp_path.iterdir()) == []


def test_sim_rerun_full_disk_leaves_the_previous_set_untouched(tmp_path, monkeypatch):
    out = tmp_path / "sim"
    simulate_to_folder("kruk", "roll-step", out=out, **SIM)
    before = {p.name: sha256(p) for p in out.iterdir()}
    monkeypatch.setattr(Trajectory, "plot", _enospc)
    with pytest.raises(OSError, match="No space left"):
        simulate_to_folder("kruk", "roll-step", out=out, seed=3, **SIM)
    assert {p.name: sha256(p) for p in out.iterdir()} == before
    assert read_manifest(out)["status"] == "complete" and _leftovers(tmp_path) == []


def test_verify_full_disk_at_the_figure_leaves_no_comparison(tmp_path, monkeypatch):
    from rotortune.verify.compare import Comparison

    log, columns = stand_log_path("kruk")
    out = tmp_path / "verify"
    monkeypatch.setattr(Comparison, "plot", _enospc)
    with pytest.raises(OSError, match="No space left"):
        verify_to_folder("kruk", log, columns=columns, window=(0.0, 3.0), out=out)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_tuning_report_full_disk_midway_records_failed_and_no_figures(tmp_path, monkeypatch):
    from rotortune.pipeline.tuning import tune_to_folder

    plot, calls = Trajectory.plot, []

    def second_fails(self, path=None, axes=None):
        calls.append(path)
        if len(calls) == 2:
            _enospc()
        return plot(self, path, axes)

    monkeypatch.setattr(Trajectory, "plot", second_fails)
    with pytest.raises(OSError, match="No space left"):
        tune_to_folder("kruk", out=tmp_path / "g.yaml", stage="axis", loops=("pitch",),
                       budget=0)
    assert len(calls) == 2  # the first stage figure was drawn, the second failed
    folder = tmp_path / "g-report"
    assert sorted(p.name for p in folder.iterdir()) == ["run.json"]  # no partial report
    m = read_manifest(folder)
    assert m["status"] == "failed" and list(m["steps"]) == ["gains"]
    assert m["error"].startswith("OSError: ") and "No space left on device" in m["error"]
    assert _leftovers(tmp_path) == []


def test_a_failed_run_records_the_exception_type_and_message(tmp_path):
    with pytest.raises(OSError), Run(tmp_path, "example") as run:
        write_text_atomic(tmp_path / "a.txt", "a")
        run.step("write", outputs=[tmp_path / "a.txt"])
        _enospc()
    m = read_manifest(tmp_path)
    assert m["status"] == "failed"
    assert m["error"] == "OSError: [Errno 28] No space left on device"


# ---------------------------------------------------------------- cause 3: defaulted model path
def test_bench_fit_without_out_says_where_the_model_went(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    files = sorted(BENCH.glob("single_*.csv"))
    s = fit_files(files)
    target = tmp_path / f"{files[0].stem}.model.json"
    assert os.path.isabs(s["model"]) and s["model"] == str(target) and target.is_file()
    assert f"model written to {target} (no --out given)" in s["assumptions"]
    s = fit_files(files, "given.json")  # a relative --out: made absolute, no note
    assert s["model"] == str(tmp_path / "given.json") and (tmp_path / "given.json").is_file()
    assert not any("no --out given" in a for a in s["assumptions"])
