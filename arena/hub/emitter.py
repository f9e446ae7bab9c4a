"""The one emitter: every `/state`, `/game`, `/operator` and `/kiosk` push leaves from its task.

Senders (the `/state` broadcaster, the game's push) keep what the bus hands their synchronous
callbacks and call `wake`; the task then runs every sender's `flush`. A flush queues its messages
with `emit` (arena.hub.engineio_compat.emit_now: encoded once, put on every socket without
yielding), so no client and no namespace waits behind another. A flush may return the seconds after
which it wants to run again (a send budget); anything that waits for something else (a database
query) runs as a task of the emitter's (`spawn`), never inside a flush.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable, Collection, Coroutine
from typing import Any, Protocol

import socketio

from arena.bus import Unsubscribe
from arena.hub.engineio_compat import emit_now
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)


class Sender(Protocol):
    """What the emitter runs: `flush` sends what is pending; `close` drops its subscriptions."""

    async def flush(self) -> float | None:
        """Send everything pending; None, or the seconds until it wants to flush again."""
        ...

    def close(self) -> None:
        """Stop collecting (unsubscribe from the bus)."""
        ...


# forward(event, data, namespace, room): a push for another process as well (it must not block).
Forward = Callable[[str, Any, str, "str | None"], Awaitable[None]]


class Emitter:
    """One task that flushes every sender whenever one of them has something new."""

    def __init__(self, sio: socketio.AsyncServer, forward: Forward | None = None) -> None:
        """Idle until `start`; `forward` also gets every push (spectators in other processes)."""
        self.sio = sio
        self._forward = forward
        self._senders: list[Sender] = []
        self._wake = asyncio.Event()
        self._timer: asyncio.TimerHandle | None = None
        self._task: asyncio.Task[None] | None = None
        self._background: set[asyncio.Task[Any]] = set()
        self._cycle_done = asyncio.Event()  # set (and replaced) after every flush of all senders
        self.flushes = 0
        self.errors = 0

    async def emit(
        self,
        event: str,
        data: Any,
        namespace: str,
        room: str | None = None,
        skip: Collection[str] = (),
    ) -> int:
        """One message to `room` (a room, one sid, None: everyone) but `skip`, queued at once;
        returns the clients it was queued for."""
        sent = await emit_now(self.sio, event, data, namespace, room, skip)
        if self._forward is not None and not skip:
            await self._forward(event, data, namespace, room)
        return sent

    def add(self, sender: Sender) -> Unsubscribe:
        """Flush `sender` from now on; the returned function removes (and closes) it."""
        self._senders.append(sender)
        self.wake()

        def remove() -> None:
            """Stop flushing `sender` and let it unsubscribe."""
            if sender in self._senders:
                self._senders.remove(sender)
                sender.close()

        return remove

    def wake(self) -> None:
        """Something is pending: flush soon (from a bus callback; never blocks)."""
        self._wake.set()

    def spawn(self, work: Coroutine[Any, Any, Any], name: str) -> None:
        """Run `work` beside the flushes (held until done; cancelled by `stop`)."""
        task = asyncio.get_running_loop().create_task(self._guard(work, name), name=name)
        self._background.add(task)
        task.add_done_callback(self._background.discard)

    async def drain(self, timeout_s: float = 2.0) -> None:
        """Wait until everything pending now has been sent (a whole flush begun after this
        call), at most `timeout_s`: at shutdown, before the connections close."""
        if self._task is None or self._task.done():
            return
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(timeout_s):
                for _ in range(2):  # a flush under way may have missed what is pending
                    done = self._cycle_done
                    self.wake()
                    await done.wait()

    async def start(self) -> None:
        """Start the flushing task."""
        self._task = start_task(self._run(), "emitter")

    async def stop(self) -> None:
        """Stop flushing; close every sender still added; cancel the spawned work."""
        for sender in list(self._senders):
            sender.close()
        self._senders.clear()
        if self._timer is not None:
            self._timer.cancel()
        tasks = [t for t in (self._task, *self._background) if t is not None]
        await stop_tasks(*tasks)
        self._task = None

    async def _run(self) -> None:
        """Flush every sender whenever woken, or when one asked to be flushed again."""
        loop = asyncio.get_running_loop()
        while True:
            await self._wake.wait()
            self._wake.clear()
            again: float | None = None
            for sender in list(self._senders):
                try:
                    delay = await sender.flush()
                except Exception:
                    self.errors += 1
                    _LOGGER.exception("%s failed to send", type(sender).__name__)
                    continue
                if delay is not None:
                    again = delay if again is None else min(again, delay)
            self.flushes += 1
            done, self._cycle_done = self._cycle_done, asyncio.Event()
            done.set()
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            if again is not None:
                self._timer = loop.call_later(again, self._wake.set)

    async def _guard(self, work: Coroutine[Any, Any, Any], name: str) -> None:
        """Log what a spawned task raised (nobody awaits it)."""
        try:
            await work
        except Exception:
            self.errors += 1
            _LOGGER.exception("%s failed", name)
