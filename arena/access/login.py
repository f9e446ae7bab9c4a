"""How many password guesses the operator login takes: per client address and from all together.

A guess takes its slot before its body is read or its password compared (`reserve`), so guesses
sent at once are limited as guesses sent one after another: the ones over the limit are refused
unread, whatever password they carry. A slot is given back when the request turned out to be no
guess (a malformed body) or the password was right; a wrong password keeps it for the window.
The table of addresses is bounded: when it is full the address that guessed least recently is
forgotten, never the whole table.
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Slot:
    """One reserved guess: who made it and when."""

    address: str
    at: float


class LoginLimit:
    """At most `per_address` guesses from one address and `overall` from all in `window_s`."""

    def __init__(
        self,
        per_address: int = 5,
        overall: int = 20,
        window_s: float = 60.0,
        max_tracked: int = 4096,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.per_address = per_address
        self.overall = overall
        self.window_s = window_s
        self.max_tracked = max_tracked
        self._clock = clock
        self._by_address: OrderedDict[str, deque[float]] = OrderedDict()  # oldest guesser first
        self._all: deque[float] = deque()

    def reserve(self, address: str) -> Slot | float:
        """A slot for one guess from `address`, or the seconds until one is free."""
        now = self._clock()
        self._forget_before(now - self.window_s, address)
        times = self._by_address.get(address)
        waits = [0.0]
        if times is not None and len(times) >= self.per_address:
            waits.append(times[0] + self.window_s - now)
        if len(self._all) >= self.overall:
            waits.append(self._all[0] + self.window_s - now)
        wait = max(waits)
        if wait > 0:
            return wait
        if times is None:
            times = self._by_address[address] = deque()
            while len(self._by_address) > self.max_tracked:
                self._by_address.popitem(last=False)
        self._by_address.move_to_end(address)
        times.append(now)
        self._all.append(now)
        return Slot(address, now)

    def release(self, slot: Slot) -> None:
        """Give back a slot that was no wrong guess (nothing compared, or the right password)."""
        times = self._by_address.get(slot.address)
        if times is not None and slot.at in times:
            times.remove(slot.at)
        if slot.at in self._all:
            self._all.remove(slot.at)

    def tracked(self) -> int:
        """Addresses with guesses on record."""
        return len(self._by_address)

    def _forget_before(self, cutoff: float, address: str) -> None:
        """Drop guesses older than `cutoff` from the overall record and `address`'s."""
        while self._all and self._all[0] <= cutoff:
            self._all.popleft()
        times = self._by_address.get(address)
        if times is None:
            return
        while times and times[0] <= cutoff:
            times.popleft()
        if not times:
            del self._by_address[address]
