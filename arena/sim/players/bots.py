"""Bot players: each plays one robot through the same `/game` input a browser sends.

A bot presses Start (`POST /api/start`, keeping the signed session cookie), connects to `/game`
with that cookie, says it is ready, and then, from every snapshot: turns toward the nearest
zombie and fires when it is lined up, backs away from one that is close, and drives to a health
pickup when it has lost a life and no zombie is near. `decide` is the pure policy.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import aiohttp
import socketio

from arena.model.types import wrap_angle
from arena.tasks import start_task, stop_tasks

_LOGGER = logging.getLogger(__name__)

DYING = 3  # ZombieState.DYING in a snapshot's zombies.state
TURN_GAIN = 6.0  # wheel rad/s per radian of heading error
MAX_WHEEL = 8.0
BACK_OFF_M = 0.3  # a zombie this close: reverse away from it
AIM_RAD = 0.12  # fire when the nearest zombie is within this of the heading
PICKUP_SAFE_M = 0.6  # go for health only when no zombie is this close
DRIVE_HZ = 10.0
CONNECT_WAIT_S = 10.0  # for `/game` to answer the connect (python-socketio waits 1 s by default)


@dataclass(frozen=True, slots=True)
class Decision:
    """Wheel speeds (rad/s) and whether to hold the trigger."""

    left: float = 0.0
    right: float = 0.0
    fire: bool = False


def _clip(value: float) -> float:
    """Within the bot's wheel limit."""
    return max(-MAX_WHEEL, min(MAX_WHEEL, value))


def _toward(yaw: float, dx: float, dy: float, forward: float) -> tuple[float, float, float]:
    """Wheel speeds that turn toward (dx, dy) while driving `forward`; and the heading error."""
    error = wrap_angle(math.atan2(dy, dx) - yaw)
    turn = TURN_GAIN * error
    return _clip(forward - turn), _clip(forward + turn), error


def decide(snapshot: dict[str, Any], player: str, lives: int = 3) -> Decision:
    """What the bot of `player` does given one `/game` snapshot."""
    me = next((p for p in snapshot.get("players", ()) if p.get("id") == player), None)
    if me is None or me.get("pose") is None or not me.get("alive") or me.get("frozen"):
        return Decision()
    x, y, yaw = me["pose"]
    z = snapshot.get("zombies") or {}
    near: tuple[float, float, float] | None = None
    for zx, zy, state in zip(z.get("x", ()), z.get("y", ()), z.get("state", ()), strict=False):
        if state == DYING:
            continue
        d = math.hypot(zx - x, zy - y)
        if near is None or d < near[0]:
            near = (d, zx - x, zy - y)
    if near is not None and near[0] < BACK_OFF_M:
        left, right, error = _toward(yaw, near[1], near[2], 0.0)
        back = -MAX_WHEEL / 2
        return Decision(_clip(left + back), _clip(right + back), abs(error) < AIM_RAD * 2)
    if near is not None and (near[0] < PICKUP_SAFE_M or me.get("lives", lives) >= lives):
        left, right, error = _toward(yaw, near[1], near[2], 0.0)
        return Decision(left, right, abs(error) < AIM_RAD)
    health = [p for p in snapshot.get("pickups", ()) if p.get("kind") == "health"]
    if health and me.get("lives", lives) < lives:
        target = min(health, key=lambda p: math.hypot(p["x"] - x, p["y"] - y))
        left, right, _ = _toward(yaw, target["x"] - x, target["y"] - y, MAX_WHEEL / 2)
        return Decision(left, right, False)
    if near is not None:
        left, right, error = _toward(yaw, near[1], near[2], 0.0)
        return Decision(left, right, abs(error) < AIM_RAD)
    return Decision()


class GameClient(socketio.AsyncClient):
    """python-socketio's client, quiet about a binary attachment that comes without its event.

    The relay sends each video frame as an event and then its JPEG as a second engine.io
    message. A connection that closes between the two (the bot leaving after a game over, a
    connect that timed out) forgets the event, and the library then fails to decode the JPEG as
    a packet in a task nobody awaits: asyncio logs "Task exception was never retrieved". There
    is nothing to decode in it, so it is dropped.
    """

    async def _handle_eio_message(self, data: Any) -> None:
        """Drop bytes that no pending binary event expects; dispatch everything else."""
        if isinstance(data, bytes) and self._binary_packet is None:
            _LOGGER.debug("dropped a binary attachment of %d bytes without its event", len(data))
            return
        await super()._handle_eio_message(data)


@dataclass
class BotStats:
    """What a bot saw, for tests and the demo's log."""

    snapshots: int = 0
    events: list[dict[str, Any]] = field(default_factory=list)
    game_over: dict[str, Any] | None = None
    refused: list[str] = field(default_factory=list)


class Bot:
    """One bot player against the server at `base_url` (e.g. http://127.0.0.1:8080)."""

    def __init__(self, base_url: str, name: str = "bot") -> None:
        """Nothing happens until `start`."""
        self.base_url = base_url.rstrip("/")
        self.name = name
        self.player: str | None = None
        self.robot: str | None = None
        self.welcome: dict[str, Any] | None = None
        self.stats = BotStats()
        self._snapshot: dict[str, Any] | None = None
        self._lives = 3
        self._http: aiohttp.ClientSession | None = None
        self.sio = GameClient(reconnection=False)
        self._task: asyncio.Task[None] | None = None
        self._closing = False
        self._fresh = asyncio.Event()
        self.sio.on("welcome", self._on_welcome, namespace="/game")
        self.sio.on("snapshot", self._on_snapshot, namespace="/game")
        self.sio.on("events", self._on_events, namespace="/game")
        self.sio.on("game_over", self._on_game_over, namespace="/game")

    async def claim(self) -> dict[str, Any]:
        """Press Start: `POST /api/start`; raises RuntimeError with the server's reason."""
        if self._http is None:
            # Cookies for 127.0.0.1 (an IP address) are kept only by an "unsafe" jar.
            self._http = aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True))
        async with self._http.post(f"{self.base_url}/api/start", json={}) as response:
            body = await response.json(content_type=None)
            if response.status != 200:
                raise RuntimeError(f"{self.name}: start refused: {body.get('error')}")
        self.player, self.robot = body["player"], body["robot"]
        return body

    @property
    def cookie(self) -> str:
        """The session cookie header a browser would send."""
        assert self._http is not None
        return "; ".join(f"{c.key}={c.value}" for c in self._http.cookie_jar)

    async def start(self) -> None:
        """Claim a robot, connect to `/game` and play until `close`."""
        if self.player is None:
            await self.claim()
        await self.sio.connect(
            self.base_url,
            headers={"Cookie": self.cookie},
            namespaces=["/game"],
            transports=["websocket"],
            wait_timeout=CONNECT_WAIT_S,
            auth={"video": False},  # a bot plays from the snapshots; its camera need not run
        )
        self._task = start_task(self._play(), f"bot-{self.name}")

    async def close(self) -> None:
        """Stop playing and disconnect.

        The play loop also stops by `_closing`: on Python 3.11 a cancel that lands as a
        `sio.call`'s ack arrives is lost inside asyncio.wait_for, and the loop would go on.
        """
        self._closing = True
        await stop_tasks(self._task)
        self._task = None
        if self.sio.connected:
            await self.sio.disconnect()
        if self._http is not None:
            await self._http.close()
            self._http = None

    async def _on_welcome(self, data: dict[str, Any]) -> None:
        """Keep who we are and the starting lives."""
        self.welcome = data
        world = data.get("world") or {}
        self._lives = int(world.get("lives", 3))

    async def _on_snapshot(self, data: dict[str, Any]) -> None:
        """Keep the newest snapshot for the next decision."""
        self._snapshot = data
        self.stats.snapshots += 1
        self._fresh.set()

    async def _on_events(self, data: list[dict[str, Any]]) -> None:
        """Keep the events (tests read them)."""
        self.stats.events += data

    async def _on_game_over(self, data: dict[str, Any]) -> None:
        self.stats.game_over = data

    async def _send(self, event: str, data: Any = None) -> None:
        """Emit one input and note a refusal (the ack's reason)."""
        answer = await self.sio.call(event, data, namespace="/game", timeout=2.0)
        if isinstance(answer, dict) and not answer.get("ok"):
            self.stats.refused.append(f"{event}: {answer.get('error')}")

    async def _play(self) -> None:
        """Ready in the lobby; while running, act on the newest snapshot at DRIVE_HZ."""
        firing = False
        while self.sio.connected and not self._closing:
            await asyncio.sleep(1.0 / DRIVE_HZ)
            snapshot = self._snapshot
            if snapshot is None or self.player is None:
                continue
            try:
                if snapshot.get("state") in ("lobby", "countdown"):
                    me = [p for p in snapshot["players"] if p["id"] == self.player]
                    if me and not me[0]["ready"]:
                        await self._send("ready")
                    continue
                if snapshot.get("state") != "running":
                    continue
                decision = decide(snapshot, self.player, self._lives)
                await self._send("drive", {"left": decision.left, "right": decision.right})
                if decision.fire != firing:
                    firing = decision.fire
                    await self._send("fire", {"held": firing})
                elif firing:
                    await self._send("fire", {"held": True})  # renew the held trigger
            except (socketio.exceptions.SocketIOError, TimeoutError) as err:
                _LOGGER.debug("bot %s: %s", self.name, err)
