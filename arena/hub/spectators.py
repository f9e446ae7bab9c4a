"""Spectators in other processes: the arena's public pushes through Redis to `arena spectate`.

The arena's Socket.IO server gets python-socketio's Redis manager (`ArenaRedisManager`), so every
emit goes through it as usual and is delivered to this process's clients at once. What is also
published to Redis is only what a spectator may see: the broadcasts of `/state` and `/kiosk` (never
a message to one client, never `/game` or `/operator`). Publishing never holds up an emit: messages
wait in a bounded queue for a task of their own, and while Redis is away they are dropped (counted)
and it is tried again with a backoff. A Redis that goes away costs the spectators a gap, never the
arena its game.

Every `REFRESH_S` the arena also publishes the whole `/state` snapshot and the last kiosk boards
to the room `SPECTATOR_ROOM`, which no browser joins: a spectator process keeps them
(`SpectatorCache`) for the browsers that connect to it, then follows the diffs.
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Awaitable, Callable
from typing import Any

import redis.asyncio as aioredis
import socketio
from redis.exceptions import RedisError
from socketio.packet import Packet

from arena.hub.kiosk import ListenOnlyNamespace
from arena.tasks import stop_tasks

_LOGGER = logging.getLogger(__name__)

CHANNEL = "arena"
SPECTATOR_ROOM = "arena-spectators"
PUBLIC_NAMESPACES = ("/state", "/kiosk")
QUEUE_SIZE = 1024
REDIS_TIMEOUT_S = 1.0
RETRY_S = (0.5, 1.0, 2.0, 5.0)
REFRESH_S = 2.0
# The /state topics and the field that keys each (arena.bus's topics as the broadcaster sends them).
STATE_KEYS = {
    "poses": "robot",
    "camera_poses": "robot",
    "camera_stats": "camera",
    "link_state": "robot",
}


def is_public(message: dict[str, Any]) -> bool:
    """Whether a manager message is a broadcast a spectator may see."""
    room = message.get("room")
    return (
        message.get("method") == "emit"
        and message.get("namespace") in PUBLIC_NAMESPACES
        and (room is None or room == SPECTATOR_ROOM)
        and not message.get("binary")
    )


class ArenaRedisManager(socketio.AsyncRedisManager):
    """The arena's manager: write-only, public broadcasts only, never waiting on Redis."""

    def __init__(self, url: str, channel: str = CHANNEL) -> None:
        super().__init__(url, channel=channel, write_only=True)
        self._url = url
        self._queue: asyncio.Queue[str] = asyncio.Queue(QUEUE_SIZE)
        self._task: asyncio.Task[None] | None = None
        self.published = 0
        self.dropped = 0
        self.up = False
        self.last_scores: Any = None  # the kiosk's last boards, for the spectators' cache

    async def forward(self, event: str, data: Any, namespace: str, room: str | None) -> None:
        """A push the arena's emitter delivered itself (arena.hub.engineio_compat.emit_now), in
        the message form python-socketio's managers exchange, for the other processes."""
        args = list(data) if isinstance(data, tuple) else [data]
        if Packet.data_is_binary(args):
            return
        await self._publish(
            {"method": "emit", "event": event, "data": args, "binary": False,
             "namespace": namespace, "room": room, "skip_sid": None, "callback": None,
             "host_id": self.host_id}
        )  # fmt: skip

    async def _publish(self, data: dict[str, Any]) -> None:
        if not is_public(data):
            return
        if data.get("namespace") == "/kiosk" and data.get("event") == "scores":
            self.last_scores = data.get("data")
        if self._task is None:
            self._task = asyncio.get_running_loop().create_task(self._run(), name="redis-publish")
        try:
            self._queue.put_nowait(json.dumps(data, separators=(",", ":")))
        except asyncio.QueueFull:
            self.dropped += 1

    async def _run(self) -> None:
        attempt = 0
        client: aioredis.Redis | None = None
        while True:
            message = await self._queue.get()
            try:
                if client is None:
                    client = aioredis.Redis.from_url(
                        self._url,
                        socket_timeout=REDIS_TIMEOUT_S,
                        socket_connect_timeout=REDIS_TIMEOUT_S,
                    )
                await client.publish(self.channel, message)
                self.published += 1
                if not self.up:
                    _LOGGER.info("publishing to the spectators' Redis")
                self.up, attempt = True, 0
            except (RedisError, OSError) as err:
                self.dropped += 1 + self._queue.qsize()
                self._clear()
                if self.up or attempt == 0:
                    _LOGGER.warning(
                        "spectators' Redis unavailable (%s): spectators miss updates", err
                    )
                self.up = False
                if client is not None:
                    await client.aclose()
                    client = None
                await asyncio.sleep(RETRY_S[min(attempt, len(RETRY_S) - 1)])
                attempt += 1
                self._clear()  # what came while waiting is stale; the next refresh catches up

    def _clear(self) -> None:
        while not self._queue.empty():
            self._queue.get_nowait()

    async def close(self) -> None:
        """Stop publishing (what is still queued is dropped)."""
        await stop_tasks(self._task)
        self._task = None


async def refresh_spectators(
    sio: socketio.AsyncServer,
    manager: ArenaRedisManager,
    state_snapshot: Callable[[], dict[str, Any]],
    boards: Callable[[], Awaitable[dict[str, Any]]] | None,
) -> None:
    """Publish the whole state (and the kiosk's boards) for the spectators' caches, forever."""
    while True:
        await sio.emit("snapshot", state_snapshot(), namespace="/state", room=SPECTATOR_ROOM)
        if boards is not None:
            if manager.last_scores is None:
                manager.last_scores = await boards()
            await sio.emit("scores", manager.last_scores, namespace="/kiosk", room=SPECTATOR_ROOM)
        await asyncio.sleep(REFRESH_S)


class SpectatorCache:
    """What a spectator process knows: the newest of every /state key, the kiosk's boards."""

    def __init__(self) -> None:
        self.state: dict[str, dict[str, Any]] = {topic: {} for topic in STATE_KEYS}
        self.scores: Any = None
        self.messages = 0

    def apply(self, message: dict[str, Any]) -> bool:
        """Take one published manager message (anything malformed is ignored); True when it is
        the arena's refresh of the boards and they changed (the kiosks here have not seen them:
        a refresh goes to no browser)."""
        if not isinstance(message, dict) or not is_public(message):
            return False
        data = message.get("data")
        value = data[0] if isinstance(data, list) and len(data) == 1 else None
        if not isinstance(value, dict):
            return False
        self.messages += 1
        event, namespace = message.get("event"), message.get("namespace")
        if namespace == "/kiosk" and event == "scores":
            changed = value != self.scores and message.get("room") == SPECTATOR_ROOM
            self.scores = value
            return changed
        elif namespace == "/state" and event in ("snapshot", "diff"):
            for topic, key in STATE_KEYS.items():
                values = value.get(topic)
                if not isinstance(values, list):
                    continue
                latest = self.state[topic]
                if event == "snapshot":
                    latest.clear()
                for item in values:
                    if isinstance(item, dict) and isinstance(item.get(key), str):
                        latest[item[key]] = item
        return False

    def snapshot(self) -> dict[str, list[Any]]:
        """The `/state` snapshot a newly connected spectator gets."""
        return {topic: list(values.values()) for topic, values in self.state.items()}


MAX_MESSAGE_BYTES = 4 * 2**20  # no push of ours comes near it; larger is not the arena's


async def follow_arena(
    url: str,
    cache: SpectatorCache,
    boards_changed: Callable[[Any], Awaitable[None]],
    channel: str = CHANNEL,
) -> None:
    """Keep `cache` up to date from the arena's messages on Redis, reconnecting with a backoff;
    `boards_changed(scores)` when a refresh brings boards the kiosks here have not seen."""
    attempt = 0
    while True:
        client = aioredis.Redis.from_url(url, socket_connect_timeout=REDIS_TIMEOUT_S)
        try:
            async with client.pubsub(ignore_subscribe_messages=True) as pubsub:
                await pubsub.subscribe(channel)
                if attempt:
                    _LOGGER.info("following the arena on Redis again")
                attempt = 0
                async for message in pubsub.listen():
                    data = message.get("data")
                    if not isinstance(data, bytes) or len(data) > MAX_MESSAGE_BYTES:
                        continue
                    try:
                        decoded = json.loads(data)
                    except (UnicodeDecodeError, ValueError, RecursionError):
                        continue
                    if isinstance(decoded, dict) and cache.apply(decoded):
                        await boards_changed(cache.scores)
        except (RedisError, OSError) as err:
            if attempt == 0:
                _LOGGER.warning("the arena's Redis is unavailable (%s): retrying", err)
        finally:
            await client.aclose()
        await asyncio.sleep(RETRY_S[min(attempt, len(RETRY_S) - 1)])
        attempt += 1


class SpectatorState(ListenOnlyNamespace):
    """`/state` for spectators: the cached snapshot on connect, then the arena's diffs."""

    def __init__(self, cache: SpectatorCache) -> None:
        super().__init__("/state")
        self._cache = cache

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """The state as this process knows it now (only to this client, not through Redis)."""
        await self.server.emit(
            "snapshot", self._cache.snapshot(), to=sid, namespace="/state", ignore_queue=True
        )


class SpectatorKiosk(ListenOnlyNamespace):
    """`/kiosk` for spectators: the cached boards on connect, then the arena's pushes."""

    def __init__(self, cache: SpectatorCache) -> None:
        super().__init__("/kiosk")
        self._cache = cache

    async def on_connect(self, sid: str, environ: dict, auth: Any = None) -> None:
        """The boards as this process knows them (an error line until the arena's first)."""
        scores = self._cache.scores or {"error": "waiting for the arena's scores"}
        await self.server.emit("scores", scores, to=sid, namespace="/kiosk", ignore_queue=True)
