"""The one rate limit of the server: a token bucket, pure (the caller passes the time)."""

from __future__ import annotations


class TokenBucket:
    """`rate_hz` takes a second sustained, up to `burst` back to back; full when made."""

    __slots__ = ("_at", "_tokens", "burst", "rate_hz")

    def __init__(self, rate_hz: float, burst: float, now: float) -> None:
        if not (rate_hz > 0 and burst >= 1):
            raise ValueError(f"need rate_hz > 0 and burst >= 1, not {rate_hz}, {burst}")
        self.rate_hz = rate_hz
        self.burst = float(burst)
        self._tokens = float(burst)
        self._at = now

    def take(self, now: float) -> float:
        """Take one token and return 0, or return the seconds until one is there (none taken)."""
        self._tokens = min(self.burst, self._tokens + max(0.0, now - self._at) * self.rate_hz)
        self._at = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return 0.0
        return (1.0 - self._tokens) / self.rate_hz
