"""The robot fleet and the `/control` namespace that drives it, as one cleanup context."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.app.keys import BUS, CONFIG, CONTROL, OPERATOR, ROBOTS, SEATS
from arena.app.services import Service
from arena.bus import DRIVE_COMMANDS, LINK_STATE, ODOMETRY, POSES
from arena.hub.control import ControlNamespace
from arena.robots.fleet import RobotFleet


async def robots_context(app: web.Application) -> AsyncIterator[None]:
    """Gateway up before the app serves; on shutdown stop robots, then close their sockets."""
    bus = app[BUS]
    fleet = app[ROBOTS] = RobotFleet(
        app[CONFIG],
        on_odometry=lambda sample: bus.publish(ODOMETRY, sample),
        on_link_state=lambda state: bus.publish(LINK_STATE, state),
        on_drive_sent=lambda command: bus.publish(DRIVE_COMMANDS, command),
    )
    await fleet.start()
    control = app[CONTROL] = ControlNamespace(fleet.gateway, app[SEATS], app[OPERATOR])
    unsubscribe = bus.subscribe(POSES, fleet.on_pose)
    try:
        yield
    finally:
        unsubscribe()
        control.close()
        await fleet.stop()


ROBOTS_SERVICE = Service(
    "robots",
    robots_context,
    needs=(CONFIG, BUS, SEATS, OPERATOR),
    provides=(ROBOTS, CONTROL),
)
