"""On Dask: the same certificate on a local cluster and on a separately started scheduler as
in this process; the workers set up (numba on one thread)."""
from __future__ import annotations

import json

import pytest

distributed = pytest.importorskip("distributed")

from rotortune.campaign.certificate import certificate  # noqa: E402
from rotortune.campaign.check import Campaign, fly  # noqa: E402
from rotortune.campaign.cluster import (  # noqa: E402
    WORKER_CONFIG,
    WORKER_ENV,
    dask_executor,
    worker_environment,
)


@pytest.fixture(scope="module")
def campaign():
    return Campaign.of("kruk", None, "full-manoeuvre", seed=9, duration_s=2.0)


def text(campaign, r) -> str:
    return json.dumps(certificate(campaign, r), allow_nan=False)


def test_a_separately_started_scheduler_gives_the_same_json(campaign):
    here = text(campaign, fly(campaign, 5))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", env=dict(WORKER_ENV)) as cluster:
        with dask_executor(scheduler=cluster.scheduler_address) as ex:
            assert text(campaign, fly(campaign, 5, executor=ex, chunk_size=2)) == here
            with distributed.Client(cluster.scheduler_address) as client:
                threads = client.run(lambda: __import__("numba").get_num_threads())
    assert sorted(threads.values()) == [1, 1]


@pytest.mark.slow
def test_the_default_local_cluster_of_one_worker_gives_the_same_json(campaign):
    here = text(campaign, fly(campaign, 3))
    with dask_executor(workers=1) as ex:
        assert text(campaign, fly(campaign, 3, executor=ex, chunk_size=1)) == here


def test_no_scheduler_at_the_address_is_an_input_error():
    from rotortune.core.errors import InputError

    with pytest.raises(InputError, match="no Dask scheduler answers"):
        with dask_executor(scheduler="tcp://127.0.0.1:9", timeout_s=1.0):
            pass


def page_faults_of_fresh_arrays(count: int = 50) -> int:
    """Minor page faults of allocating, filling and freeing a 256 kB array `count` times (a
    sample's 10 s trace at 400 Hz is 4,000 x 8 doubles)."""
    import resource

    import numpy as np

    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(count):
        a = np.zeros((4000, 8))
        a[:] = 1.0
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def test_dasks_trim_threshold_maps_every_trace_and_restore_malloc_undoes_it():
    import inspect
    import subprocess
    import sys

    # the measuring function alone, before any rotortune import: what a fresh process's
    # heap does with the threshold, not what the package's imports left on it
    code = (inspect.getsource(page_faults_of_fresh_arrays)
            + "f = page_faults_of_fresh_arrays\n"
            "f(); a = f()\n"
            "from rotortune.campaign.cluster import restore_malloc\n"
            "r = restore_malloc(); f(); print(a, r, f())")
    env = {**__import__("os").environ, "MALLOC_TRIM_THRESHOLD_": "65536"}
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    trimmed, restored, after = int(out[0]), out[1], int(out[2])
    if restored != "True":
        pytest.skip("not glibc: no mallopt to restore the thresholds with")
    import resource

    pages = -(-4000 * 8 * 8 // resource.getpagesize())  # 63 of 4 KiB
    assert trimmed >= 50 * 0.9 * pages  # each array's pages faulted in anew each time
    assert after < 50


def test_a_dask_worker_flies_without_faulting_in_each_trace():
    with dask_executor(workers=1):
        from distributed import default_client

        faults = default_client().run(page_faults_of_fresh_arrays)
    assert list(faults.values())[0] < 50


def test_a_local_clusters_workers_run_with_the_slowed_timers_and_no_profiler():
    # the configuration a nanny ships to its worker overrides the worker's environment:
    # WORKER_CONFIG must reach the workers' event loops, not only their os.environ
    with dask_executor(workers=1):
        from distributed import default_client

        timers = list(default_client().run(
            lambda dask_worker: {k: pc.callback_time for k, pc in
                                 dask_worker.periodic_callbacks.items()}).values())[0]
    assert "profile" not in timers
    assert timers["tick"] >= 1000 and timers["monitor"] >= 5000
    assert timers["memory_monitor"] >= 1000


def test_worker_environment_names_the_config_as_dask_reads_it():
    import dask

    env = {k: v for k, v in worker_environment().items() if k.startswith("DASK_")}
    assert len(env) == len(WORKER_CONFIG)
    collected = dask.config.collect_env(env)
    for key, value in WORKER_CONFIG.items():
        got = collected
        for part in key.split("."):
            got = got[part] if part in got else got[part.replace("-", "_")]
        assert got == value


def test_the_docs_worker_commands_set_every_variable_a_worker_needs():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "campaigns.md").read_text()
    block = doc[doc.index("dask scheduler  "):doc.index("rotortune check kruk --gains gains.yaml"
                                                         " --samples 100000")]
    for key, value in worker_environment().items():
        assert f"{key}={value}" in block, key
