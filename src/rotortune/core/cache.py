"""A bounded, locked cache of what is built from an object: kernel arrays of a vehicle, the
hover point of a compiled vehicle.

The owner is held by the entry, so its ``id`` cannot be reused by another object while the
entry lives, and a hit is checked to be the very object (``is``). The UI server's thread,
Dask's worker threads and the caller share one cache: every read and write is under a lock,
and the least recently used entry goes first when it is full (not the whole cache at once).

Examples
--------
>>> cache = IdentityCache(maxsize=2)
>>> a, b, c = object(), object(), object()
>>> cache.store(a, "k", 1); cache.store(b, "k", 2)
>>> cache.lookup(a, "k"), cache.lookup(b, "other")  # a is used: b is now the oldest
(1, None)
>>> cache.store(c, "k", 3)  # full: b's entry goes
>>> cache.lookup(b, "k"), cache.lookup(a, "k"), cache.lookup(c, "k"), len(cache)
(None, 1, 3, 2)
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any


class IdentityCache:
    """Values built from an owner object (and a key), at most `maxsize` of them."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be at least 1, got {maxsize}")
        self.maxsize = maxsize
        self._entries: OrderedDict[tuple[int, Hashable], tuple[Any, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    def lookup(self, owner: Any, key: Hashable = ()) -> Any:
        """The value stored for `owner` (this very object) and `key`, or None."""
        k = (id(owner), key)
        with self._lock:
            hit = self._entries.get(k)
            if hit is None or hit[0] is not owner:
                return None
            self._entries.move_to_end(k)
            return hit[1]

    def store(self, owner: Any, key: Hashable, value: Any) -> None:
        """Keep `value` for `owner` and `key`, the least recently used entry leaving when
        the cache is full."""
        k = (id(owner), key)
        with self._lock:
            self._entries[k] = (owner, value)
            self._entries.move_to_end(k)
            while len(self._entries) > self.maxsize:
                self._entries.popitem(last=False)

    def get(self, owner: Any, key: Hashable, make: Callable[[], Any]) -> Any:
        """The value for `owner` and `key`, made by `make()` (outside the lock: two threads
        may both make it, and one keeps it) when it is not stored."""
        value = self.lookup(owner, key)
        if value is None:
            value = make()
            self.store(owner, key, value)
        return value

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()


__all__ = ["IdentityCache"]
