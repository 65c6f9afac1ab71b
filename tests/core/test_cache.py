"""rotortune.core.cache: bounded, least-recently-used, identity-checked and thread-safe."""
from __future__ import annotations

import threading

import pytest

from rotortune.core.cache import IdentityCache


def test_the_least_recently_used_entry_leaves_first():
    cache = IdentityCache(maxsize=3)
    owners = [object() for _ in range(4)]
    for i, o in enumerate(owners[:3]):
        cache.store(o, "k", i)
    assert cache.lookup(owners[0], "k") == 0  # now the most recent
    cache.store(owners[3], "k", 3)
    assert cache.lookup(owners[1], "k") is None  # the oldest went, not the whole cache
    assert [cache.lookup(o, "k") for o in (owners[0], owners[2], owners[3])] == [0, 2, 3]
    assert len(cache) == 3


def test_a_hit_is_the_very_object_and_its_key():
    cache = IdentityCache(maxsize=4)
    a = [1.0]
    cache.store(a, ("x", 1), "value")
    assert cache.lookup(a, ("x", 1)) == "value"
    assert cache.lookup([1.0], ("x", 1)) is None  # equal, not the same object
    assert cache.lookup(a, ("x", 2)) is None
    made = []
    assert cache.get(a, "new", lambda: made.append(1) or "built") == "built"
    assert cache.get(a, "new", lambda: made.append(1) or "again") == "built" and made == [1]
    with pytest.raises(ValueError, match="maxsize"):
        IdentityCache(0)


def test_threads_share_it_without_losing_the_bound():
    cache = IdentityCache(maxsize=16)
    owners = [object() for _ in range(64)]
    errors = []

    def work(seed):
        try:
            for i in range(2000):
                o = owners[(seed * 7 + i) % len(owners)]
                value = cache.get(o, "k", lambda o=o: id(o))
                assert value == id(o)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(s,)) for s in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(cache) <= 16
