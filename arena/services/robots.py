"""Wires the robot service into the app: bus topics in and out, and the `/control` namespace."""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from aiohttp import web

from arena.bus import LINK_STATE, ODOMETRY, POSES
from arena.hub.control import ControlNamespace
from arena.keys import BUS, CONFIG, SIO
from arena.robots.service import RobotService

ROBOTS = web.AppKey("robots", RobotService)
CONTROL = web.AppKey("control", ControlNamespace)


def setup_robots(app: web.Application) -> RobotService:
    """Create the robot service and `/control` on `app` (with CONFIG, BUS and SIO set)."""
    bus = app[BUS]
    service = RobotService(
        app[CONFIG],
        on_odometry=lambda sample: bus.publish(ODOMETRY, sample),
        on_link_state=lambda state: bus.publish(LINK_STATE, state),
    )
    control = ControlNamespace()
    app[SIO].register_namespace(control)
    app[ROBOTS] = service
    app[CONTROL] = control
    app.cleanup_ctx.append(_robots_context)
    return service


async def _robots_context(app: web.Application) -> AsyncIterator[None]:
    """Gateway up before the app serves; on shutdown stop robots, then close their sockets."""
    service, control = app[ROBOTS], app[CONTROL]
    await service.start()
    unsubscribe: Callable[[], None] = app[BUS].subscribe(POSES, service.on_pose)
    control.gateway = service.gateway
    try:
        yield
    finally:
        unsubscribe()
        control.close()
        control.gateway = None
        await service.stop()
