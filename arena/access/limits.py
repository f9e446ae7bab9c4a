"""How many tries of something guarded a window of time allows: per key (a client address, a
seat) and from all keys together.

Made for the operator login and the players' emergency stop: a try takes its slot before any of
its work (`reserve`: a login's body is not read yet, its password not compared), so tries sent at
once are limited as tries sent one after another. A slot is given back when the try turned out to
count for nothing (a malformed body, the right password: `release`). The table of keys is bounded:
when it is full the key that tried least recently is forgotten, never the whole table.
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Slot:
    """One reserved try: whose and when."""

    key: str
    at: float


class WindowLimit:
    """At most `per_key` tries of one key and `overall` of all keys within `window_s`."""

    def __init__(
        self,
        per_key: int,
        overall: int,
        window_s: float,
        max_tracked: int = 4096,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.per_key = per_key
        self.overall = overall
        self.window_s = window_s
        self.max_tracked = max_tracked
        self._clock = clock
        self._by_key: OrderedDict[str, deque[float]] = OrderedDict()  # least recent first
        self._all: deque[float] = deque()

    def reserve(self, key: str) -> Slot | float:
        """A slot for one try of `key`, or the seconds until one is free."""
        now = self._clock()
        self._forget_before(now - self.window_s, key)
        times = self._by_key.get(key)
        waits = [0.0]
        if times is not None and len(times) >= self.per_key:
            waits.append(times[0] + self.window_s - now)
        if len(self._all) >= self.overall:
            waits.append(self._all[0] + self.window_s - now)
        wait = max(waits)
        if wait > 0:
            return wait
        if times is None:
            times = self._by_key[key] = deque()
            while len(self._by_key) > self.max_tracked:
                self._by_key.popitem(last=False)
        self._by_key.move_to_end(key)
        times.append(now)
        self._all.append(now)
        return Slot(key, now)

    def release(self, slot: Slot) -> None:
        """Give back a slot whose try counted for nothing."""
        times = self._by_key.get(slot.key)
        if times is not None and slot.at in times:
            times.remove(slot.at)
        if slot.at in self._all:
            self._all.remove(slot.at)

    def tracked(self) -> int:
        """Keys with tries on record."""
        return len(self._by_key)

    def _forget_before(self, cutoff: float, key: str) -> None:
        """Drop tries older than `cutoff` from the overall record and `key`'s."""
        while self._all and self._all[0] <= cutoff:
            self._all.popleft()
        times = self._by_key.get(key)
        if times is None:
            return
        while times and times[0] <= cutoff:
            times.popleft()
        if not times:
            del self._by_key[key]
