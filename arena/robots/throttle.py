"""Drive commands paced per robot: at most `drive_hz` a second reach its link, the latest wins."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

MIN_TTL_S = 0.05


class DriveThrottle:
    """Sends a robot's drive messages at once, or holds the newest until the next slot.

    A browser may send thousands of drive events a second; the robot only ever needs the
    latest one, and a TCP link queueing all of them would run minutes behind.
    """

    def __init__(
        self,
        hz: float,
        send: Callable[[dict[str, Any]], bool],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Pace `send` (which writes one message to the robot's link) to `hz` per second."""
        self._period = 1.0 / hz
        self._send = send
        self._clock = clock
        self._last_sent = -float("inf")
        self._pending: tuple[dict[str, Any], float] | None = None
        self._timer: asyncio.TimerHandle | None = None
        self.coalesced = 0  # messages replaced by a newer one before they were sent

    @property
    def pending(self) -> bool:
        """Whether a message waits for its slot."""
        return self._pending is not None

    def submit(self, message: dict[str, Any], until: float) -> bool:
        """Send `message` (valid until server time `until`) now or at the next free slot.

        Returns what `send` returned, or True when the message waits for its slot.
        """
        now = self._clock()
        if self._timer is None and now - self._last_sent >= self._period:
            self._last_sent = now
            return self._send(message)
        if self._pending is not None:
            self.coalesced += 1
        self._pending = (message, until)
        if self._timer is None:
            delay = max(0.0, self._last_sent + self._period - now)
            self._timer = asyncio.get_running_loop().call_later(delay, self._flush)
        return True

    def cancel(self) -> None:
        """Forget a waiting message (the robot is told to stop, or its link is gone)."""
        self._pending = None
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _flush(self) -> None:
        """Timer callback: send the newest waiting message with the ttl it has left."""
        self._timer = None
        pending, self._pending = self._pending, None
        if pending is None:
            return
        message, until = pending
        now = self._clock()
        left = until - now
        if left < MIN_TTL_S:
            return  # it ran out while waiting; the robot stops on its own ttl
        self._last_sent = now
        self._send({**message, "ttl_s": round(left, 3)})
