"""Bus topics -> Socket.IO `/state`: a full snapshot on connect, then diffs (a sender of the emitter).

Pacing never holds back a fresh value: an update is sent at once, and only what arrives while a
send is in flight (or while a flood has used up the send budget) is coalesced, newest per key.
The budget is a token bucket: `rate_hz` diffs a second sustained, bursts of `burst` at once.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Hashable, Iterable
from typing import Any

from arena.bus import Bus, Topic, Unsubscribe
from arena.hub.emitter import Emitter
from arena.hub.engineio_compat import backlog
from arena.hub.kiosk import ListenOnlyNamespace
from arena.model.jsonable import to_jsonable
from arena.model.rate import TokenBucket

_LOGGER = logging.getLogger(__name__)

NAMESPACE = "/state"


def state_snapshot(bus: Bus, topics: Iterable[Topic[Any]]) -> dict[str, list[Any]]:
    """The newest value of every key of `topics`, as `/state` sends them."""
    return {topic.name: [to_jsonable(v) for v in bus.latest(topic).values()] for topic in topics}


class Broadcaster:
    """Sends bus updates at once; coalesces per key what comes while a send is under way."""

    def __init__(
        self,
        bus: Bus,
        emitter: Emitter,
        rate_hz: float = 60.0,
        burst: int = 4,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Bind to a bus and the emitter; call `add_topic`, register `on_connect` as `/state`'s
        connect handler, then `emitter.add(broadcaster)`.

        `rate_hz` caps the diffs a second under a flood; it sits above the 30 fps of a camera
        plus its statistics so that a camera's poses never wait for the budget.
        """
        self._bus = bus
        self._emitter = emitter
        self._sio = emitter.sio
        self._clock = clock
        self._budget = TokenBucket(rate_hz, burst, clock())
        self._topics: dict[str, Topic[Any]] = {}
        self._pending: dict[str, dict[Hashable, Any]] = {}
        self._unsubscribes: list[Unsubscribe] = []
        self.emitted = 0
        # A client further behind than this (about 3 s of diffs) has stopped reading.
        self.max_backlog = max(8, int(3 * rate_hz))
        self.dropped_clients = 0

    def add_topic(self, topic: Topic[Any]) -> None:
        """Broadcast `topic` under its name."""
        self._topics[topic.name] = topic
        self._unsubscribes.append(self._bus.subscribe(topic, self._collector(topic)))

    def _collector(self, topic: Topic[Any]) -> Callable[[Any], None]:
        """Make the bus callback that queues a topic's values for the next diff, newest per key."""
        pending = self._pending.setdefault(topic.name, {})
        wake = self._emitter.wake

        def collect(value: Any) -> None:
            """Keep the value as its key's pending update and wake the emitter."""
            pending[topic.key(value)] = value
            wake()

        return collect

    def snapshot(self) -> dict[str, list[Any]]:
        """Everything known now, per topic: what a newly connected browser receives first."""
        return state_snapshot(self._bus, self._topics.values())

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """Send a newly connected client the full current state."""
        await self._emitter.emit("snapshot", self.snapshot(), NAMESPACE, sid)

    def close(self) -> None:
        """Unsubscribe from the bus."""
        for unsubscribe in self._unsubscribes:
            unsubscribe()
        self._unsubscribes.clear()

    def backlog(self, sid: str) -> int:
        """Messages queued on the server for one `/state` client and not yet written to it."""
        return backlog(self._sio, sid, NAMESPACE)

    async def _drop_laggards(self) -> None:
        """Disconnect clients that stopped reading; on reconnect they get a fresh snapshot."""
        for sid, _ in list(self._sio.manager.get_participants(NAMESPACE, None)):
            backlog = self.backlog(sid)
            if backlog > self.max_backlog:
                self.dropped_clients += 1
                _LOGGER.warning(
                    "/state client %s is %d messages behind: disconnected", sid, backlog
                )
                await self._sio.disconnect(sid, namespace=NAMESPACE)

    async def flush(self) -> float | None:
        """Emit the pending updates as one diff, unless the budget is spent (then: when it is not)."""
        if not any(self._pending.values()):
            return None
        wait = self._budget.take(self._clock())
        if wait > 0:  # a flood: let more coalesce until the budget allows the next send
            return wait
        diff = {}
        for name, pending in self._pending.items():
            if pending:
                diff[name] = [to_jsonable(v) for v in pending.values()]
                pending.clear()
        await self._drop_laggards()
        await self._emitter.emit("diff", diff, NAMESPACE)
        self.emitted += 1
        return None


class StateNamespace(ListenOnlyNamespace):
    """`/state` (public, read-only): each connection starts from the broadcaster's snapshot."""

    def __init__(self, broadcaster: Broadcaster) -> None:
        super().__init__(NAMESPACE)
        self._broadcaster = broadcaster

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        await self._broadcaster.on_connect(sid, environ, auth)
