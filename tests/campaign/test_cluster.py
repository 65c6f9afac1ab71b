"""On Dask: the same certificate on a local cluster and on a separately started scheduler as
in this process; the workers set up (numba on one thread)."""
from __future__ import annotations

import json

import pytest

distributed = pytest.importorskip("distributed")

from rotortune.campaign.certificate import certificate  # noqa: E402
from rotortune.campaign.check import Campaign, fly  # noqa: E402
from rotortune.campaign.cluster import WORKER_ENV, dask_executor  # noqa: E402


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
