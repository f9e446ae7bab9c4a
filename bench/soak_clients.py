"""The soak's browser-like clients: players on `/game`, watchers of a namespace, a slow reader.

A `BrowserPlayer` is the bot policy (arena.sim.players.bots) with what the player page adds: it acks every
video frame the relay sends, and its page can be reloaded (its `/game` socket closed and opened
again with the same cookie). A `Watcher` is a page's socket on one namespace (the console's
`/operator` and `/state`, the kiosk's `/kiosk`) that counts what arrives and keeps the game's events
and camera changes with their arrival times. The `SlowReader` is a phone on a bad link: a websocket
to `/state` by hand, with a 4 KB receive buffer, read at a few kilobytes a second.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections import Counter
from typing import Any

import aiohttp
import socketio

from arena.sim.players.bots import CONNECT_WAIT_S, Bot
from tests.raw_ws import frame as ws_frame
from tests.raw_ws import raw_socketio, read_frame

_LOGGER = logging.getLogger("bench.soak")

RETRY_S = 2.0
CONNECT_ATTEMPTS = 3
BETWEEN_GAMES_S = 1.0
# The game events a watcher keeps (shots, hits and spawns are only counted).
KEPT_EVENTS = frozenset(
    {"game_started", "game_over", "player_frozen", "player_resumed", "player_away", "player_back",
     "player_out", "player_left"}
)  # fmt: skip


class BrowserPlayer(Bot):
    """A bot that acks its robot's video like the player page and can reload its page."""

    def __init__(self, base_url: str, name: str) -> None:
        """Not connected until `start`."""
        super().__init__(base_url, name)
        self.frames = 0
        self.reloading = False
        self.sio.on("frame", self._on_frame, namespace="/game")

    async def _on_frame(self, header: Any, data: Any = None) -> bool:
        """Count the frame; returning a value acks it (the page's `ack()`)."""
        self.frames += 1
        return True

    async def register(self) -> bool:
        """After game over the page offers /register: give a nickname as a person would."""
        assert self._http is not None
        body = {"nickname": self.name}
        async with self._http.post(f"{self.base_url}/api/register", json=body) as response:
            return response.status == 200

    async def reload(self, away_s: float = 0.5) -> dict[str, Any]:
        """Close the page's socket, wait `away_s`, connect again with the same cookie."""
        if self._http is None:
            raise RuntimeError(f"{self.name} has left")
        self.reloading = True
        try:
            return await self._reload(away_s)
        finally:
            self.reloading = False

    async def _reload(self, away_s: float) -> dict[str, Any]:
        before = self.welcome or {}
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        await self.sio.disconnect()
        self.welcome, self._snapshot = None, None
        gone = time.monotonic()
        await asyncio.sleep(away_s)
        await self.start()  # the player is known: no new Start, the same session cookie
        async with asyncio.timeout(10):
            while self.welcome is None:  # noqa: ASYNC110 (set by the welcome handler)
                await asyncio.sleep(0.02)
        after = self.welcome
        summary = after.get("summary") or {}
        return {
            "player": self.player,
            "robot": self.robot,
            "same_player": after.get("player") == before.get("player"),
            "same_robot": after.get("robot") == before.get("robot"),
            "state_after": summary.get("state"),
            "game_id_after": summary.get("game_id"),
            "back_after_s": round(time.monotonic() - gone, 3),
        }


class Players:
    """Browser players that press Start and play game after game, each in its own slot."""

    def __init__(self, base_url: str, count: int) -> None:
        """Nothing runs until `run`."""
        self.base_url = base_url
        self.count = count
        self.now: dict[int, BrowserPlayer] = {}
        self.games_over = 0
        self.frames = 0
        self.snapshots = 0
        self.refused = 0
        self.registered = 0

    def counts(self) -> dict[str, int]:
        """Frames and snapshots received so far by every player, past and present."""
        live = list(self.now.values())
        return {
            "frames": self.frames + sum(p.frames for p in live),
            "snapshots": self.snapshots + sum(p.stats.snapshots for p in live),
        }

    async def run(self) -> None:
        """Play until cancelled."""
        async with asyncio.TaskGroup() as group:
            for slot in range(self.count):
                group.create_task(self._keep_playing(slot), name=f"soak-player-{slot + 1}")

    async def _keep_playing(self, slot: int) -> None:
        """Start, play until game over, leave; again."""
        while True:
            player = BrowserPlayer(self.base_url, f"browser{slot + 1}")
            pause = RETRY_S
            try:
                await player.start()
                self.now[slot] = player
                while player.reloading or (  # noqa: ASYNC110
                    player.stats.game_over is None and player.sio.connected
                ):
                    await asyncio.sleep(0.2)
                if player.stats.game_over is not None:
                    self.games_over += 1
                    pause = BETWEEN_GAMES_S
                    self.registered += await player.register()
            except RuntimeError:  # Start refused: a game runs or no robot is free
                self.refused += 1
            except (aiohttp.ClientError, OSError, ValueError, socketio.exceptions.SocketIOError):
                _LOGGER.info("soak: browser%d lost its connection", slot + 1)
            finally:
                self.now.pop(slot, None)
                self.frames += player.frames
                self.snapshots += player.stats.snapshots
                await player.close()
            await asyncio.sleep(pause)


class Watcher:
    """One page's Socket.IO client on `namespace`: counts messages, keeps events and cameras."""

    def __init__(self, base_url: str, namespace: str, cookie: str | None = None) -> None:
        """Not connected until `connect`."""
        self.base_url = base_url
        self.namespace = namespace
        self.cookie = cookie
        self.counts: Counter[str] = Counter()
        self.events: list[tuple[float, dict[str, Any]]] = []  # (arrival, game event)
        self.cameras: list[tuple[float, dict[str, Any]]] = []  # (arrival, camera change)
        self.poses: list[tuple[float, str]] = []  # (arrival, robot) of /state camera poses
        self.disconnects: list[tuple[float, str]] = []  # (time, reason)
        self.sio = socketio.AsyncClient(reconnection=False)
        self.sio.on("*", self._any, namespace=namespace)
        self.sio.on("disconnect", self._gone, namespace=namespace)
        self._task: asyncio.Task[None] | None = None

    async def connect(self) -> None:
        """Connect; after a drop (by the server or the link) connect again, as the pages do."""
        await self._connect()
        self._task = asyncio.create_task(self._keep(), name=f"soak-watch-{self.namespace}")

    async def _connect(self) -> None:
        headers = {"Cookie": self.cookie} if self.cookie else {}
        for attempt in range(CONNECT_ATTEMPTS):  # a busy machine may miss the first handshake
            try:
                await self.sio.connect(
                    self.base_url,
                    headers=headers,
                    namespaces=[self.namespace],
                    transports=["websocket"],
                    wait_timeout=CONNECT_WAIT_S,
                )
                return
            except socketio.exceptions.ConnectionError as err:
                _LOGGER.info("soak: %s: %s (attempt %d)", self.namespace, err, attempt + 1)
                if attempt + 1 == CONNECT_ATTEMPTS:
                    raise
                await asyncio.sleep(1.0)

    async def _keep(self) -> None:
        while True:
            await asyncio.sleep(1.0)
            if not self.sio.connected:
                with contextlib.suppress(socketio.exceptions.ConnectionError):
                    await self._connect()

    async def close(self) -> None:
        """Disconnect."""
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        await self.sio.disconnect()

    async def _gone(self, *reason: Any) -> None:
        why = str(reason[0]) if reason else "?"
        self.disconnects.append((time.monotonic(), why))
        _LOGGER.warning("soak: %s disconnected: %s", self.namespace, why)

    async def _any(self, event: str, *data: Any) -> None:
        self.counts[event] += 1
        now = time.monotonic()
        body = data[0] if data else None
        if event == "events" and isinstance(body, list):
            self.events += [
                (now, e) for e in body if isinstance(e, dict) and e.get("type") in KEPT_EVENTS
            ]
        elif event == "camera" and isinstance(body, dict):
            self.cameras.append((now, body))
        elif event == "diff" and isinstance(body, dict):
            self.poses += [(now, str(p.get("robot"))) for p in body.get("camera_poses", ())]
            del self.poses[:-20_000]


class SlowReader:
    """A `/state` client on a slow link: 4 KB receive buffer, `rate` bytes a second read."""

    def __init__(self, port: int, rate: int = 4096) -> None:
        """Not connected until `run`."""
        self.port = port
        self.rate = rate
        self.connects = 0
        self.dropped = 0  # the server closed it
        self.bytes = 0
        self.messages = 0

    async def run(self) -> None:
        """Read slowly until cancelled; connect again a second after the server drops it."""
        while True:
            try:
                await self._session()
            except (OSError, asyncio.IncompleteReadError, AssertionError) as err:
                _LOGGER.debug("soak: slow reader: %s", err)
            self.dropped += 1
            await asyncio.sleep(1.0)

    async def _session(self) -> None:
        reader, writer = await raw_socketio(self.port, rcvbuf=4096)
        self.connects += 1
        try:
            writer.write(ws_frame("40/state,"))
            chunk = max(1, self.rate // 10)
            budget = 0.0
            while True:
                if budget < 0:
                    await asyncio.sleep(0.1)
                    budget += chunk
                    continue
                text = await read_frame(reader)
                if text.startswith("<opcode 8>"):  # close
                    return
                self.messages += 1
                self.bytes += len(text)
                budget -= len(text)
                if text == "2":  # engine.io ping
                    writer.write(ws_frame("3"))
        finally:
            writer.close()
