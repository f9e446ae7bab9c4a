"""The game as one cleanup context: the loop, its pushes, and the `/game`, `/operator`, `/kiosk`
namespaces (registered with the others by arena/app/namespaces.py).

It starts after the video relay's context: the players' and the operator's video come from it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import AsyncIterator, Callable
from typing import TYPE_CHECKING

from aiohttp import web

from arena.app.keys import (
    BUS,
    CAMERAS,
    CONFIG,
    CONSOLE,
    CONTROL,
    EMITTER,
    GAME,
    KIOSK,
    KIOSK_BOARDS,
    OPERATOR,
    PLAYERS,
    RELAY,
    ROBOTS,
    SEATS,
    STORE,
)
from arena.app.services import Service
from arena.bus import CAMERA_STATS, GAME_COMMANDS, Bus, GameAction, GameCommand
from arena.game.loop import GameLoop
from arena.game.settings import settings_from_config
from arena.hub.game import GameNamespace
from arena.hub.game_push import GamePush
from arena.hub.kiosk import KioskNamespace
from arena.hub.operator import OperatorNamespace

if TYPE_CHECKING:
    from arena.vision.pipeline import CameraStats

_LOGGER = logging.getLogger(__name__)

STREAM_SIZE = (640, 480)  # the robot cameras' stream (IP Webcam's default video size)


def _follow_footprint(bus: Bus) -> Callable[[], None]:
    """Play on the `camera` frame's footprint: each new one becomes the game's bounds."""
    last: list[tuple[float, float, float, float] | None] = [None]

    def on_stats(stats: CameraStats) -> None:
        """A changed footprint (a lock, a refresh) is sent to the game loop."""
        if stats.footprint_m is not None and stats.footprint_m != last[0]:
            last[0] = stats.footprint_m
            _LOGGER.info("game bounds: camera %s sees %s m", stats.camera, stats.footprint_m)
            bus.publish(GAME_COMMANDS, GameCommand(GameAction.BOUNDS, None, stats.footprint_m))

    return bus.subscribe(CAMERA_STATS, on_stats)


async def end_game_for_shutdown(app: web.Application) -> None:
    """On shutdown, before the browsers' connections close: a running game ends as ended by the
    shutdown (stored, its players told `game_over` with the reason and where to register)."""
    loop = app.get(GAME)
    if loop is not None and loop.end_for_shutdown():
        await app[EMITTER].drain()


async def game_context(app: web.Application) -> AsyncIterator[None]:
    """The namespaces and their pushes first, then (with a [game] table) the loop."""
    config, bus, seats = app[CONFIG], app[BUS], app[SEATS]
    control, gateway = app[CONTROL], app[ROBOTS].gateway
    unsubscribe = seats.on_release(lambda seat, why: control.stop_robot(seat.robot))
    relay = app[RELAY]
    robots = [robot.name for robot in config.robots]
    push = GamePush(
        bus,
        app[EMITTER],
        seats,
        robots,
        lambda robot: relay.camera_info(robot, *STREAM_SIZE),
        app[STORE],
    )
    players = app[PLAYERS] = GameNamespace(
        bus, seats, control, push.welcome, relay.watch, time.monotonic
    )
    cameras = app[CAMERAS]
    app[CONSOLE] = OperatorNamespace(
        bus, app[OPERATOR], gateway, cameras, relay.watch, robots, push.operator_snapshot
    )
    app[KIOSK] = KioskNamespace(push.boards)
    app[KIOSK_BOARDS] = push.boards
    remove_push = app[EMITTER].add(push)
    if config.recording is not None:
        app[EMITTER].spawn(push.publish_boards(), "boards for the recording")
    loop = None
    if config.game is not None:
        loop = app[GAME] = GameLoop(
            settings_from_config(config.game),
            bus,
            seats,
            {robot.name: robot for robot in config.robots},
            jolt=control.jolt,
            record=app[STORE].record_game,
        )
        await loop.start()
    follow = (
        _follow_footprint(bus)
        if config.game is not None and config.game.bounds_from_camera
        else lambda: None
    )
    try:
        yield
    finally:
        follow()
        if loop is not None:
            await loop.stop()
        remove_push()
        players.close()
        unsubscribe()


GAME_SERVICE = Service(
    "game",
    game_context,
    needs=(CONFIG, BUS, SEATS, OPERATOR, STORE, EMITTER, CAMERAS, ROBOTS, CONTROL, RELAY),
    provides=(PLAYERS, CONSOLE, KIOSK, KIOSK_BOARDS),
)
