"""A backend session's few most recent models, found again by their structure.

A robot session moves between models that differ in more than their root:
each mission binds a person and an object, and a DDC state with a value the
grounded domains lack is compiled again. A backend that kept only its last
model enumerated (and solved) again every time a mission came back; with the
few most recent kept, a returning model costs one lookup. Keys are compared
by identity first, then by equality (a structure is a tuple of IR values).
"""

from __future__ import annotations

from collections.abc import Callable

# How many models a backend session keeps: a flat model of the case-study
# mission is ~5,000 states (a few MiB with its tables); the seed paper's robot
# meets about a dozen mission bindings, most of them again and again.
RECENT_MODELS = 8


class Recent:
    """An LRU list of (key, value) pairs, most recent first."""

    def __init__(self, size: int = RECENT_MODELS):
        self.size = size
        self._items: list[tuple[object, object]] = []

    def __len__(self) -> int:
        return len(self._items)

    def find(self, key, accept: Callable[[object], bool] | None = None):
        """The value of the most recent entry whose key equals ``key`` (and that ``accept`` takes), or None."""
        for i, (k, v) in enumerate(self._items):
            if (k is key or k == key) and (accept is None or accept(v)):
                if i:
                    self._items.insert(0, self._items.pop(i))
                return v
        return None

    def put(self, key, value) -> None:
        """``value`` as the most recent entry of ``key`` (replacing an equal key's); the oldest goes past size."""
        if self._items and self._items[0][1] is value and (self._items[0][0] is key or self._items[0][0] == key):
            return  # already the most recent (a session's every decision on one model)
        self._items = [(k, v) for k, v in self._items if not (k is key or k == key)]
        self._items.insert(0, (key, value))
        del self._items[self.size:]

    def clear(self) -> None:
        self._items.clear()
