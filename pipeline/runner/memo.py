"""A per-process memo of large, immutable intermediate objects, for long-lived workers.

A sweep worker runs many scenarios that share their upstream stages (the MBS passage,
the calibrated FE model and its modal basis). Without a memo each scenario unpickles
those cache entries again (the default FE value is about 300 MB, one second) and the
sensors stage rebuilds its response provider and healthy passages (tens of seconds).
With the memo enabled (:func:`enable`, done by the sweep's worker tasks), they are
loaded or built once per worker process and reused (cached values through
:func:`pipeline.runner.cache_auth.load_value`, which checks them before unpickling).

Off by default: a single ``snc run`` loads each value once anyway, and a test session
should not keep large models alive between tests. Keys must identify their content
(a cache entry's path and file stamp; the identities of memoised inputs), and callers
must not mutate what they get back: the same object is handed to every later caller.
"""

from __future__ import annotations

import collections
import threading
from typing import Any, Callable, Hashable

__all__ = ["enable", "disable", "capacity", "get_or_make", "clear"]

_lock = threading.RLock()
_items: "collections.OrderedDict[Hashable, Any]" = collections.OrderedDict()
_capacity = 0


def enable(n_items: int) -> None:
    """Keep up to ``n_items`` objects (least recently used dropped first)."""
    global _capacity
    if not isinstance(n_items, int) or n_items < 0:
        raise ValueError(f"memo capacity must be an integer >= 0, got {n_items!r}")
    with _lock:
        _capacity = n_items
        while len(_items) > _capacity:
            _items.popitem(last=False)


def disable() -> None:
    """Turn the memo off and drop what it holds."""
    enable(0)


def capacity() -> int:
    """How many objects the memo keeps (0: off)."""
    return _capacity


def clear() -> None:
    """Drop every memoised object (the capacity stays)."""
    with _lock:
        _items.clear()


def get_or_make(key: Hashable, make: Callable[[], Any]) -> Any:
    """The memoised object for ``key``, made by ``make()`` on a miss (or always when off)."""
    if not _capacity:
        return make()
    with _lock:
        if key in _items:
            _items.move_to_end(key)
            return _items[key]
    value = make()
    with _lock:
        _items[key] = value
        _items.move_to_end(key)
        while len(_items) > _capacity:
            _items.popitem(last=False)
    return value
