"""Typed in-process publish/subscribe with "latest value per key" state for poses and links."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from arena.model.types import CameraPose, DriveCommand, JpegFrame, OdometrySample, RobotPose
from arena.robots.state import LinkState

if TYPE_CHECKING:  # the pipeline module pulls in OpenCV; the bus must stay light
    from arena.store.models import GameResult
    from arena.vision.pipeline import CameraStats

T = TypeVar("T")
_LOGGER = logging.getLogger(__name__)

Unsubscribe = Callable[[], None]


@dataclass(frozen=True)
class Topic(Generic[T]):
    """A named channel carrying values of one type; `key` picks the "latest value" slot."""

    name: str
    key: Callable[[Any], Hashable] = lambda value: None


class Bus:
    """Synchronous fan-out on the event loop; every topic keeps its latest value per key."""

    def __init__(self) -> None:
        """Create an empty bus."""
        self._subscribers: dict[str, list[Callable[[Any], None]]] = {}
        self._latest: dict[str, dict[Hashable, Any]] = {}
        self.errors = 0

    def publish(self, topic: Topic[T], value: T) -> None:
        """Store `value` as the latest of its key and hand it to every subscriber."""
        self._latest.setdefault(topic.name, {})[topic.key(value)] = value
        for callback in tuple(self._subscribers.get(topic.name, ())):
            try:
                callback(value)
            except Exception:
                # One broken subscriber must not starve the others or the publisher.
                self.errors += 1
                _LOGGER.exception("subscriber of %s failed", topic.name)

    def subscribe(self, topic: Topic[T], callback: Callable[[T], None]) -> Unsubscribe:
        """Call `callback(value)` for each new value; returns the function that unsubscribes."""
        callbacks = self._subscribers.setdefault(topic.name, [])
        callbacks.append(callback)

        def unsubscribe() -> None:
            """Remove this callback from its topic; a second call does nothing."""
            if callback in callbacks:
                callbacks.remove(callback)

        return unsubscribe

    def latest(self, topic: Topic[T]) -> dict[Hashable, T]:
        """A copy of the latest value of every key seen on `topic` (the snapshot for newcomers)."""
        return dict(self._latest.get(topic.name, {}))

    def forget(self, topic: Topic[T], key: Hashable) -> None:
        """Drop the latest value stored for `key` (e.g. a robot that was removed)."""
        self._latest.get(topic.name, {}).pop(key, None)

    def watch(self, topic: Topic[T]) -> tuple[LatestQueue[T], Unsubscribe]:
        """A coalescing async queue of `topic`: a slow reader sees only the newest per key."""
        queue: LatestQueue[T] = LatestQueue(topic.key)
        return queue, self.subscribe(topic, queue.put)


class LatestQueue(Generic[T]):
    """Holds at most one pending value per key; `get` waits for the next batch."""

    def __init__(self, key: Callable[[Any], Hashable]) -> None:
        """Create an empty queue keyed by `key`."""
        self._key = key
        self._pending: dict[Hashable, T] = {}
        self._event = asyncio.Event()
        self.replaced = 0

    def put(self, value: T) -> None:
        """Add `value`, replacing a pending value of the same key."""
        k = self._key(value)
        if k in self._pending:
            self.replaced += 1
        self._pending[k] = value
        self._event.set()

    async def get(self) -> list[T]:
        """Wait until something is pending, then take all of it."""
        await self._event.wait()
        self._event.clear()
        batch, self._pending = list(self._pending.values()), {}
        return batch


@dataclass(frozen=True, slots=True)
class GameFrame:
    """One game tick as plain Python types: what `/game`, `/operator` and `GET /api/game` show."""

    tick: int
    snapshot: Mapping[str, Any]  # arena.game.snapshot(state)
    summary: Mapping[str, Any]  # GET /api/game
    events: tuple[Mapping[str, Any], ...] = ()  # this tick's events, event.to_wire() each


class GameAction(StrEnum):
    """What a GameCommand asks of the loop: a player's (fire, ready), the operator's, or the
    server's own (bounds)."""

    FIRE = "fire"
    READY = "ready"
    START = "start"
    STOP = "stop"
    RESET = "reset"
    KICK = "kick"
    COUNTDOWN = "countdown"
    DIFFICULTY = "difficulty"
    BOUNDS = (
        "bounds"  # from the server: the `camera` frame's footprint (x_min, y_min, x_max, y_max)
    )


@dataclass(frozen=True, slots=True)
class GameCommand:
    """Something for the game loop from a browser or the operator, applied at the next tick.

    `player` is set for a player's action; `value` is checked by the sender.
    """

    action: GameAction
    player: str | None = None
    value: Any = None


# The topics peers meet on. Payloads are the frozen value objects of arena.model.
CAMERA_POSES: Topic[CameraPose] = Topic("camera_poses", key=lambda p: p.robot)
ODOMETRY: Topic[OdometrySample] = Topic("odometry", key=lambda o: o.robot)
DRIVE_COMMANDS: Topic[DriveCommand] = Topic("drive_commands", key=lambda d: d.robot)  # as sent
POSES: Topic[RobotPose] = Topic("poses", key=lambda p: p.robot)
# The track at each accepted camera pose's capture time (its `t`), from the measurements up to
# then: what the video relay stamps a robot's own camera frames with.
FRAME_POSES: Topic[RobotPose] = Topic("frame_poses", key=lambda p: p.robot)
LINK_STATE: Topic[LinkState] = Topic("link_state", key=lambda s: s.robot)
CAMERA_STATS: Topic[CameraStats] = Topic("camera_stats", key=lambda s: s.camera)
GAME: Topic[GameFrame] = Topic("game")  # every tick of the game loop
GAME_WORLD: Topic[Mapping[str, Any]] = Topic("game_world")  # the static world, once per game
GAME_COMMANDS: Topic[GameCommand] = Topic("game_commands", key=lambda c: (c.action, c.player))
GAME_RESULTS: Topic[GameResult] = Topic("game_results")  # a game stored (or in the outbox)
BOARDS_CHANGED: Topic[str] = Topic("boards_changed")  # the operator hid a name, reset a board
KIOSK_SCORES: Topic[Mapping[str, Any]] = Topic("kiosk_scores")  # the boards the kiosk was sent
# JPEG frames for the recording ([recording] camera_fps): the overhead cameras' processed ones,
# and the robots' own as the video relay receives them (only while someone watches a robot).
CAMERA_FRAMES: Topic[JpegFrame] = Topic("camera_frames", key=lambda f: f.source)
ROBOT_FRAMES: Topic[JpegFrame] = Topic("robot_frames", key=lambda f: f.source)
