"""Dask distributed as a campaign's executor: a local cluster of one-thread worker processes,
or an existing scheduler, with every worker set up once.

`dask_executor` yields a `concurrent.futures.Executor` (the Dask client's) that
`rotortune.campaign.check.fly` takes like any other. Each worker gets `WorkerSetup`: numba's
thread count pinned to one (a worker is one thread of a process; a parallel kernel inside it
must not start a thread per core as well), and the compiled kernels loaded (or compiled)
once by a short run, before the first chunk, and glibc's allocator given back the thresholds
it grows to in one process (`restore_malloc`). Workers import the rotortune installed where
they run: on a cluster, the same version as the client (the sample values are the kernel's
and its compiled code's).

A cluster of your own: ``dask scheduler`` on one machine, then on each worker machine
``NUMBA_NUM_THREADS=1 dask worker tcp://HOST:8786 --nworkers N --nthreads 1``, and
``rotortune check ... --scheduler tcp://HOST:8786``; on SLURM or PBS, dask-jobqueue's
``SLURMCluster`` / ``PBSCluster`` start the workers as batch jobs (docs/campaigns.md).

Examples
--------
>>> default_workers() >= 1, WORKER_ENV["NUMBA_NUM_THREADS"]
(True, '1')
"""
from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager

from distributed.diagnostics.plugin import WorkerPlugin

from rotortune.core.errors import InputError

#: what a worker process's environment gets: one thread each (numba, BLAS, OpenMP)
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}

#: the Dask configuration a local cluster's workers run with: the statistical profiler off
#: (it samples the running task's stack every 10 ms), the event-loop tick, the system
#: monitor and the memory monitor slowed from 20 / 500 / 100 ms. Each of their wake-ups
#: takes the GIL from the chunk's samples (the compiled kernel holds it), ~170 a second
#: together. A nanny ships its own process's configuration to its worker, so these are set
#: where the cluster starts (`dask_executor`); a ``dask worker`` started by hand takes them
#: from the environment of its shell (`worker_environment`, docs/campaigns.md).
WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                 "distributed.admin.tick.interval": "1s",
                 "distributed.admin.system-monitor.interval": "5s",
                 "distributed.worker.memory.monitor-interval": "1s"}


def worker_environment() -> dict[str, str]:
    """`WORKER_ENV` and `WORKER_CONFIG` as the environment variables a ``dask worker``
    started by hand reads (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``, ...).

    >>> worker_environment()["DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL"]
    '1s'
    """
    env = dict(WORKER_ENV)
    for key, value in WORKER_CONFIG.items():
        env["DASK_" + "__".join(k.upper().replace("-", "_") for k in key.split("."))] = \
            str(value)
    return env


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


#: glibc's largest dynamic mmap threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX), and the
#: trim threshold glibc keeps beside it (twice): where one process's thresholds end up
MMAP_THRESHOLD = 32 << 20
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD


def restore_malloc() -> bool:
    """Undo Dask's ``MALLOC_TRIM_THRESHOLD_`` in this process (glibc only); True if it did.

    A Dask nanny starts its worker with ``MALLOC_TRIM_THRESHOLD_=65536`` (its
    ``distributed.nanny.pre-spawn-environ``), to hand freed memory back to the OS. Setting
    that variable also fixes glibc's mmap threshold at 128 KiB: every array of a sample's
    run above it (the 10 s trace of 4,000 steps, the noise draws) is then mapped, zeroed by
    page faults and unmapped again, about 270 page faults a sample and 10-14 % more CPU
    than the same samples in one process (measured on Kruk's full manoeuvre). A campaign
    worker holds a few hundred MB at most, so it gets the thresholds one process grows to.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return False
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):  # not glibc (musl, macOS): nothing to undo
        return False
    m_trim_threshold, m_mmap_threshold = -1, -3  # malloc.h
    return bool(mallopt(m_mmap_threshold, MMAP_THRESHOLD)
                and mallopt(m_trim_threshold, TRIM_THRESHOLD))


def warm_up() -> str:
    """Load (or compile) the kernels a check runs, with numba on one thread: a short run of
    a bundled vehicle (what a worker does once, before its first chunk), after
    `restore_malloc`."""
    os.environ.update(WORKER_ENV)
    restored = restore_malloc()
    import numba

    numba.set_num_threads(1)
    # not at the top: campaign.check loads numba, which reads NUMBA_NUM_THREADS on its first
    # import, and a worker imports this module (for the plugin) before WORKER_ENV is set above
    from rotortune.campaign.check import Campaign, fly

    fly(Campaign.of("kruk", None, "roll-step", duration_s=0.05, margins=True), 1)
    return f"numba threads {numba.get_num_threads()}, malloc restored {restored}"


class WorkerSetup(WorkerPlugin):
    """A Dask worker plugin: `warm_up` on every worker, those that join later included."""

    name = "rotortune-setup"

    def setup(self, worker) -> None:
        warm_up()


@contextmanager
def dask_executor(scheduler: str | None = None, workers: int | None = None, *,
                  timeout_s: float = 20.0) -> Iterator[Executor]:
    """A Dask client's `concurrent.futures.Executor`, its workers set up (`WorkerSetup`).

    Parameters
    ----------
    scheduler : str, optional
        The address of a running scheduler (``tcp://HOST:PORT``); default: start a
        `distributed.LocalCluster` here and close it after.
    workers : int, optional
        Worker processes of the local cluster, one thread each [default: one per core].
    timeout_s : float
        How long to wait for the scheduler to answer.

    Leaving the block (Ctrl-C included) cancels what is still queued and closes the client
    (and a local cluster).
    """
    import dask
    import distributed

    cluster = None
    if scheduler is None:
        n = int(workers or default_workers())
        if n < 1:
            raise ValueError("workers must be at least 1")
        with dask.config.set(WORKER_CONFIG):
            cluster = distributed.LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                env=dict(WORKER_ENV), silence_logs=logging.ERROR)
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"no Dask scheduler answers at {scheduler}: {exc}",
                             parameter="scheduler") from None
    executor = None
    try:
        client.register_plugin(WorkerSetup())
        executor = client.get_executor()
        yield executor
    finally:
        if executor is not None:
            executor.shutdown(wait=False)
        client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["WORKER_CONFIG", "WORKER_ENV", "WorkerSetup", "dask_executor", "default_workers",
           "restore_malloc", "warm_up", "worker_environment"]
