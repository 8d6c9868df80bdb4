"""A small least-recently-used cache of built objects (solver problems)."""
from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable

__all__ = ["LRUCache"]


class LRUCache:
    """Keep the ``size`` most recently used objects, built on first use.

    Building a CasADi or cvxpy problem costs far more than a solve, so
    problems are kept per structure and only their parameters change.

    Examples
    --------
    >>> cache = LRUCache(2)
    >>> cache.get(("n", 10), lambda: [0] * 10)[:2]
    [0, 0]
    """

    def __init__(self, size: int):
        self.size = int(size)
        self._items: OrderedDict = OrderedDict()

    def get(self, key: Hashable, build: Callable[[], object]):
        """The object under ``key``, built by ``build()`` if absent (evicting the least recently used)."""
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        obj = build()
        self._items[key] = obj
        if len(self._items) > self.size:
            self._items.popitem(last=False)
        return obj

    def __len__(self) -> int:
        return len(self._items)
