"""Exponential retry delays shared by every reconnecting part (cameras, database)."""

from __future__ import annotations


class Backoff:
    """Delays that start at `initial`, double after each failure up to `maximum`, reset on success."""

    def __init__(self, initial: float = 0.5, maximum: float = 30.0) -> None:
        """Create a backoff; raise ValueError unless 0 < initial <= maximum."""
        if not 0 < initial <= maximum:
            raise ValueError(f"need 0 < initial <= maximum, got {initial}, {maximum}")
        self.initial = initial
        self.maximum = maximum
        self._next = initial

    def next_delay(self) -> float:
        """The delay before the next attempt (and double the one after, up to the cap)."""
        delay = self._next
        self._next = min(self.maximum, delay * 2.0)
        return delay

    def reset(self) -> None:
        """Back to the initial delay after a success."""
        self._next = self.initial
