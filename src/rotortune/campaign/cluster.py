"""Dask distributed as a campaign's executor: a local cluster of one-thread worker processes,
or an existing scheduler, with every worker set up once.

`dask_executor` yields a `concurrent.futures.Executor` (the Dask client's) that
`rotortune.campaign.check.fly` takes like any other. Each worker gets `WorkerSetup`: numba's
thread count pinned to one (a worker is one thread of a process; a parallel kernel inside it
must not start a thread per core as well), and the compiled kernels loaded (or compiled)
once by a short run, before the first chunk. Workers import the rotortune installed where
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

#: what a worker process's environment gets: one thread each (numba, BLAS, OpenMP), and
#: Dask's statistical profiler off (it samples the running task's stack every 10 ms), its
#: event-loop tick and system monitor slowed from 20 / 500 ms to 1 / 5 s (each wake-up takes
#: the GIL from the chunk's compiled kernel, which holds it)
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1", "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False",
              "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s",
              "DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL": "5s"}


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def warm_up() -> str:
    """Load (or compile) the kernels a check runs, with numba on one thread: a short run of
    a bundled vehicle (what a worker does once, before its first chunk)."""
    os.environ.update(WORKER_ENV)
    import numba

    numba.set_num_threads(1)
    from rotortune.campaign.check import Campaign, fly

    fly(Campaign.of("kruk", None, "roll-step", duration_s=0.05, margins=True), 1)
    return f"numba threads {numba.get_num_threads()}"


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
    import distributed

    cluster = None
    if scheduler is None:
        n = int(workers or default_workers())
        if n < 1:
            raise ValueError("workers must be at least 1")
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
            env=dict(WORKER_ENV), silence_logs=logging.ERROR)
        client = distributed.Client(cluster)
    else:
        try:
            client = distributed.Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as exc:
            from rotortune.core.errors import InputError

            raise InputError(f"no Dask scheduler answers at {scheduler}: {exc}",
                             field="--scheduler") from None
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


__all__ = ["WORKER_ENV", "WorkerSetup", "dask_executor", "default_workers", "warm_up"]
