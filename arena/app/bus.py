"""The bus and its one broadcaster to browsers (Socket.IO `/state`) as one cleanup context."""

from __future__ import annotations

from collections.abc import AsyncIterator

from aiohttp import web

from arena.bus import CAMERA_POSES, CAMERA_STATS, LINK_STATE, POSES, Bus
from arena.hub.broadcaster import Broadcaster
from arena.keys import BUS, SIO

BROADCAST_TOPICS = (POSES, CAMERA_POSES, CAMERA_STATS, LINK_STATE)


async def bus_context(app: web.Application) -> AsyncIterator[None]:
    """The bus every later context publishes on; its topics are pushed to `/state`."""
    bus = app[BUS] = Bus()
    broadcaster = Broadcaster(bus, app[SIO])
    for topic in BROADCAST_TOPICS:
        broadcaster.add_topic(topic)
    await broadcaster.start()
    yield
    await broadcaster.stop()
