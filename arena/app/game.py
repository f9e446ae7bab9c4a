"""The game as one cleanup context: the loop, its broadcaster, and `/game`, `/operator`, `/kiosk`."""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import AsyncIterator
from typing import Any

from aiohttp import web

from arena.config import ArenaConfig
from arena.game.loop import GameLoop
from arena.game.settings import settings_from_config
from arena.hub.game import GameNamespace
from arena.hub.game_push import GamePush
from arena.hub.kiosk import KioskNamespace
from arena.hub.operator import OperatorNamespace
from arena.keys import BUS, CAMERAS, CONFIG, CONTROL, GAME, OPERATOR, ROBOTS, SEATS, SIO, STORE
from arena.vision.camera_model import CalibrationError, CameraModel, FrameSizeError

_LOGGER = logging.getLogger(__name__)

STREAM_SIZE = (640, 480)  # the robot cameras' stream (IP Webcam's default video size)


def robot_cameras(config: ArenaConfig) -> dict[str, dict[str, Any]]:
    """Each robot's camera for its player: intrinsics scaled to the stream, and its mount offset."""
    cameras: dict[str, dict[str, Any]] = {}
    for robot in config.robots:
        intrinsics = None
        if robot.camera_calibration is not None:
            try:
                model = CameraModel.load(robot.camera_calibration)
                with contextlib.suppress(FrameSizeError):  # else streamed at its own size
                    model = model.for_size(*STREAM_SIZE)
                intrinsics = model.to_wire()
            except CalibrationError as err:
                _LOGGER.warning("robot %s: camera calibration not usable: %s", robot.name, err)
        offset, mount = robot.camera_offset_m, robot.camera_mount()
        cameras[robot.name] = {
            "url": robot.camera is not None,
            "intrinsics": intrinsics,
            "offset_m": {"forward": offset.forward, "right": offset.right, "up": offset.up},
            "mount": {
                "forward": mount.forward,
                "right": mount.right,
                "height": mount.height,
                "pitch": mount.pitch,
            },
            "latency_s": robot.camera_latency_s,
        }
    return cameras


async def game_context(app: web.Application) -> AsyncIterator[None]:
    """Namespaces first, then the broadcaster, then (with a [game] table) the loop."""
    config, bus, sio, seats = app[CONFIG], app[BUS], app[SIO], app[SEATS]
    control, gateway = app[CONTROL], app[ROBOTS].gateway
    unsubscribe = seats.on_release(lambda seat, why: control.stop_robot(seat.robot))
    push = GamePush(bus, sio, seats, robot_cameras(config), app[STORE])
    sio.register_namespace(GameNamespace(bus, seats, control, push.welcome, time.monotonic))
    cameras = app[CAMERAS]
    sio.register_namespace(
        OperatorNamespace(bus, app[OPERATOR], gateway, cameras, push.operator_snapshot)
    )
    sio.register_namespace(KioskNamespace(push.boards))
    await push.start()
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
    try:
        yield
    finally:
        if loop is not None:
            await loop.stop()
        await push.stop()
        unsubscribe()
