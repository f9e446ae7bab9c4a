"""A real server part for mission tests: bus, tracker, robot gateway, missions, micro API, with
simulated TCP robots (robot_clients/sim) seen by a stand-in camera."""

from __future__ import annotations

import math
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Any

import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.access.auth import setup_operator_sessions
from arena.access.seats import Seats
from arena.app import body_caps
from arena.app.bus import bus_context
from arena.app.cameras import cameras_context
from arena.app.keys import (
    BODY_CAPS,
    BUS,
    CONFIG,
    CONTROL,
    MISSION,
    MISSIONS,
    OPERATOR,
    SEATS,
    SIO,
    STATE,
)
from arena.app.missions import missions_context
from arena.app.namespaces import namespaces_service
from arena.app.robots import robots_context
from arena.bus import Bus
from arena.http.micro import MicroApi, mission_of, setup_micro_api
from arena.missions.service import MissionService
from arena.model.types import Pose2D
from arena.sim.overhead.feed import CameraFeed
from arena_robot_clients.sim import DriveModel, SimRobot
from tests.polling import eventually
from tests.robots_kit import make_config

AREA = [0.0, 0.0, 2.0, 1.5]


@dataclass
class Arena:
    """The running pieces a test drives."""

    app: web.Application
    server: TestServer
    robots: dict[str, SimRobot]
    camera: CameraFeed

    @property
    def missions(self) -> MissionService:
        """The missions service."""
        return self.app[MISSIONS]


def path_error(points: list[tuple[float, float]], trace: list[Pose2D]) -> float:
    """Largest distance of the trace from the polyline."""
    from arena.model.paths import polyline

    line = polyline(points)
    return max(line.distance(p.x, p.y) for p in trace)


@asynccontextmanager
async def arena(
    starts: dict[str, Pose2D],
    missions: dict[str, Any] | None = None,
    extra_routes: Any = None,
    micro: tuple[str, ...] = (),
    password: str | None = None,
    robot_extra: dict[str, dict[str, Any]] | None = None,
) -> AsyncIterator[Arena]:
    """Serve the mission part of the app on loopback with one sim robot per start pose (and
    configured robots `micro` that only use the microcontroller API); `password` is the
    operator's."""
    names = [*starts, *micro]
    # The sim robot applies a command at its next 20 Hz tick: about 30 ms after it is sent.
    # A generous lost-marker time: a busy test machine can stall the stand-in camera.
    settings = {"area_m": AREA, "command_latency_s": 0.03, "lost_after_s": 1.0, **(missions or {})}
    config = make_config(
        names, pool_size=len(names) + 1, missions=settings, robot_extra=robot_extra
    )
    app = web.Application()
    app[CONFIG] = config
    app[BODY_CAPS] = body_caps(config)
    app[SEATS] = Seats()
    app[OPERATOR] = setup_operator_sessions(app, password)
    app[SIO] = socketio.AsyncServer(async_mode="aiohttp", logger=False)
    app[SIO].attach(app)
    app[BUS] = Bus()
    namespaces = namespaces_service(STATE, CONTROL).context
    app.cleanup_ctx.extend(
        [bus_context, cameras_context, robots_context, missions_context(), namespaces]
    )
    app[MISSION] = mission_of(app[CONFIG])
    setup_micro_api(app, MicroApi(app[CONFIG], app[BUS], app[MISSION], app[OPERATOR]))
    if extra_routes is not None:
        extra_routes(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    model = DriveModel(slip=0.02)
    robots = {
        name: SimRobot(
            name, "127.0.0.1", config.gateway.main_port, model=model, start_pose=pose, seed=i
        )
        for i, (name, pose) in enumerate(starts.items())
    }
    markers = {r.name: r.marker_id for r in config.robots}
    camera = CameraFeed(app[BUS], lambda: {n: (markers[n], r.pose) for n, r in robots.items()})
    try:
        for robot in robots.values():
            robot.start()
        await eventually(lambda: all(r.connected.is_set() for r in robots.values()), 5.0)
        camera.start()
        await eventually(lambda: len(app[MISSIONS].runner.connected()) == len(robots), 5.0)
        yield Arena(app, server, robots, camera)
    finally:
        await camera.close()
        for robot in robots.values():
            await robot.close()
        await server.close()


def facing(x: float, y: float, toward: tuple[float, float]) -> Pose2D:
    """A pose at (x, y) facing the point `toward`."""
    return Pose2D(x, y, math.atan2(toward[1] - y, toward[0] - x))
