"""A thread-safe least-recently-used map bounded by the summed cost of its entries (bytes
for the simulated camera's renders, one per entry for the procedural scenes)."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Generic, TypeVar

V = TypeVar("V")


class CostBoundedLru(Generic[V]):
    """Entries are dropped least recently used first while their costs sum over
    `capacity`; an entry costing more than the capacity is not kept."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._items: OrderedDict[Hashable, tuple[V, int]] = OrderedDict()
        self._cost = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, key: Hashable) -> V | None:
        with self._lock:
            item = self._items.get(key)
            if item is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return item[0]

    def _keep(self, key: Hashable, value: V, cost: int) -> None:
        with self._lock:
            if cost > self.capacity:
                return
            old = self._items.pop(key, None)
            if old is not None:
                self._cost -= old[1]
            self._items[key] = (value, cost)
            self._cost += cost
            while self._cost > self.capacity:
                _, (_, dropped) = self._items.popitem(last=False)
                self._cost -= dropped

    def items(self) -> list[tuple[Hashable, V]]:
        with self._lock:
            return [(k, v) for k, (v, _) in self._items.items()]

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
            self._cost = 0
